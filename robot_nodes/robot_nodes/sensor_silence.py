"""A robot that hears no sensor bundle says so. No ROS in this module.

A robot acts only on its simulator's ``/robot_<id>/sensors``: with no simulator, with an ``--id`` the simulator
does not simulate, or after the simulator stopped or died, it would wait without a word. Every robot kind tells
a :class:`SensorSilence` of each bundle (:meth:`~SensorSilence.heard`) and polls it from a steady-clock (wall)
timer every ``POLL_S``: after ``SILENCE_WARN_S`` of wall time without a bundle it warns, again every
``SILENCE_REPEAT_S`` while the silence lasts, and says so once bundles come again. Each silence is counted
(``silences``: ``sensor_silences`` on the robot's ``/diagnostics``). It only logs: nothing the robot does changes.
"""
from __future__ import annotations

import time
from collections.abc import Callable

SILENCE_WARN_S = 5.0  # wall seconds without a bundle before the first warning
SILENCE_REPEAT_S = 30.0  # wall seconds between two warnings of one silence
POLL_S = 1.0  # the node's steady-clock timer period


class SensorSilence:
    def __init__(self, robot_id: int, logger, warn_s: float = SILENCE_WARN_S, repeat_s: float = SILENCE_REPEAT_S,
                 clock: Callable[[], float] = time.monotonic):
        self.robot_id = int(robot_id)
        self.topic = f"/robot_{self.robot_id}/sensors"
        self.logger = logger
        self.warn_s = float(warn_s)
        self.repeat_s = float(repeat_s)
        self.clock = clock
        self.since = clock()  # wall time of the last bundle (or of the start)
        self.heard_any = False
        self.warned_at: float | None = None  # wall time of the last warning of the silence under way
        self.silences = 0  # silences of warn_s or more

    def heard(self) -> None:
        """A bundle came."""
        now = self.clock()
        if self.warned_at is not None:
            self.logger.info(f"sensor bundles on {self.topic} {'again' if self.heard_any else 'at last'}, after "
                             f"{now - self.since:.0f} s without")
        self.since, self.heard_any, self.warned_at = now, True, None

    def poll(self) -> None:
        """Warn if the silence has lasted ``warn_s`` (then every ``repeat_s``)."""
        now = self.clock()
        silent = now - self.since
        if silent < self.warn_s:
            return
        if self.warned_at is None:
            self.silences += 1
        elif now - self.warned_at < self.repeat_s:
            return
        self.warned_at = now
        self.logger.warn(self.message(silent))

    def message(self, silent_s: float) -> str:
        n = self.robot_id
        if self.heard_any:
            return (f"no bundle on {self.topic} for {silent_s:.0f} s: has the simulator stopped? (still waiting "
                    "for it; Ctrl-C to stop)")
        return (f"no bundle on {self.topic} for {silent_s:.0f} s: is the simulator running, with at least {n} "
                f"robot{'s' if n > 1 else ''} (socbots sim --robots {n} or more), and are all its robots up (it "
                "waits for every one before its first tick)?")
