"""A learner's time base and periodic-checkpoint schedule on a clock that cannot be trusted. No ROS.

The clock a robot's learner reads (``/clock`` through rclpy, or the wall clock) can jump: a restarted simulator
starts again at 0, a forged ``/clock`` moves it anywhere, a ``use_sim_time`` change swaps simulated for wall-clock
seconds. :class:`LearnerClock` keeps the learner's time (``t``) and decides when the periodic checkpoint is due so
that checkpoints keep being written whatever the clock does:

- within an epoch ``t`` follows the clock and never goes back;
- a reading from another kind of clock (``"sim"`` / ``"wall"``), or one earlier than ``t``, starts a new epoch
  (a jump forwards is left to the /clock guard, which sees every message: between two readings here the clock
  may rightly move by a whole state period); so does :meth:`new_epoch` (the guard's jump);
- a new epoch saves at once: its save is due at the next look, but not sooner than ``MIN_SAVE_GAP_S`` steady
  seconds after the last attempt, so a /clock flood that starts an epoch every few milliseconds costs a bounded
  number of writes instead of preventing every one (the old schedule restarted on each jump and never came due);
- within an epoch a save is due every ``period_s`` of the learner's time;
- whatever the clock does, a save is due once ``steady_bound_s`` steady seconds passed since the last attempt
  (default ``max(STEADY_BOUND_MIN_S, 2 * period_s)``).

:class:`Throttle` holds back repeated warnings (at most one per ``every_s`` steady seconds) and counts those it held.
"""
from __future__ import annotations

import math
import time

from msgs_json.epoch import BACKWARD_TOLERANCE_S

MIN_SAVE_GAP_S = 0.2  # steady s: the fastest that new epochs make the checkpoint be rewritten
STEADY_BOUND_MIN_S = 10.0  # steady s: a periodic save is never further apart than this (or 2 periods)
WARN_EVERY_S = 1.0  # steady s between two "clock jumped" warnings


class Throttle:
    """``ready()`` -> the number of calls held back since the last one that passed, or None (held back, counted)."""

    def __init__(self, every_s: float = WARN_EVERY_S, steady=time.monotonic):
        self.every_s, self.steady = float(every_s), steady
        self.held = 0  # held back since the last one that passed
        self.held_total = 0
        self._last: float | None = None

    def ready(self) -> int | None:
        now = self.steady()
        if self._last is not None and now - self._last < self.every_s:
            self.held += 1
            self.held_total += 1
            return None
        self._last = now
        held, self.held = self.held, 0
        return held


class LearnerClock:
    """The learner's time ``t`` and when its periodic checkpoint is due (``period_s`` <= 0: only on stop)."""

    def __init__(self, period_s: float, steady=time.monotonic, steady_bound_s: float | None = None,
                 min_save_gap_s: float = MIN_SAVE_GAP_S):
        self.period = float(period_s)
        self.steady = steady
        self.steady_bound = (max(STEADY_BOUND_MIN_S, 2.0 * self.period) if steady_bound_s is None
                             else float(steady_bound_s))
        self.min_save_gap = float(min_save_gap_s)
        self.t = 0.0
        self.kind: str | None = None  # the kind of clock of the readings so far ("sim", "wall")
        self._seen = False
        self.saved_t = 0.0  # the learner time of the last save, or of the epoch's start
        self.tried_at = steady()  # steady time of the last save attempt (the start counts as one)
        self.pending = False  # a new epoch's save, not yet written
        self.counts = {"epochs": 0, "saves": 0, "saves_failed": 0, "epoch_saves": 0, "steady_saves": 0}

    # ---- time
    def observe(self, now: float, kind: str) -> tuple[str, float] | None:
        """Take a reading of the node's clock (``kind``: "sim" or "wall"). Returns (cause, old time) if it starts
        a new epoch, else None. A simulated 0 (no /clock yet) or a time that is not finite is no reading."""
        now = float(now)
        if not math.isfinite(now) or (kind == "sim" and now <= 0.0):
            return None
        old = self.t
        if self.kind is not None and kind != self.kind:
            cause = f"clock changed from {self.kind} to {kind} time"
        elif self._seen and now < self.t - BACKWARD_TOLERANCE_S:
            cause = "clock went backwards"
        else:
            self.kind, self._seen = kind, True
            self.t = max(self.t, now)
            return None
        self.kind = kind
        self.new_epoch(now)
        return cause, old

    def new_epoch(self, t: float) -> None:
        """The learner's time restarts at ``t``; the checkpoint is due at once (see the module's docstring)."""
        self.t, self._seen = float(t), True
        self.saved_t = self.t
        self.pending = True
        self.counts["epochs"] += 1

    # ---- the checkpoint schedule
    def due(self) -> str | None:
        """Why the periodic checkpoint is due now ("epoch", "period", "steady"), or None."""
        if self.period <= 0:
            return None
        since = self.steady() - self.tried_at
        if self.pending and since >= self.min_save_gap:
            return "epoch"
        if self.t - self.saved_t >= self.period - 1e-9:
            return "period"
        if since >= self.steady_bound:
            return "steady"
        return None

    def saved(self, ok: bool, why: str | None = None) -> None:
        """A save was attempted (``why``: what :meth:`due` said, if it was the periodic one)."""
        self.tried_at = self.steady()
        if not ok:
            self.counts["saves_failed"] += 1
            return
        self.counts["saves"] += 1
        if why in ("epoch", "steady"):
            self.counts[f"{why}_saves"] += 1
        self.saved_t = self.t
        self.pending = False
