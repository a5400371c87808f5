"""A robot's hold on a sensor bundle until what came with its tick is here. No ROS in this module.

The simulator publishes a tick's deliveries (position fix, radio packets, IR code, reinforcement) before the
tick's sensor bundle, and names them in the bundle's ``deliveries`` manifest; DDS orders no messages across
topics, so the bundle can come first. A robot that answered it at once would take them a tick late. Every
robot kind that takes deliveries holds its bundle here: it is stepped once nothing it waits for is missing, or,
after ``timeout_s`` of wall time, without it (counted in ``released`` and logged), and when a newer bundle comes
first. The node calls :meth:`poll` when something arrives and :meth:`expire` from a steady-clock timer.
"""
from __future__ import annotations

import time
from collections.abc import Callable

HOLD_TIMEOUT_S = 0.5  # wall seconds a bundle waits for what came with its tick


class BundleHold:
    def __init__(self, missing: Callable[[dict], list[str]], step: Callable[[dict], None], logger,
                 timeout_s: float = HOLD_TIMEOUT_S):
        self.missing = missing  # what has not come yet for this bundle (empty: step it)
        self.step = step
        self.logger = logger
        self.timeout_s = timeout_s
        self.held: tuple[dict, float] | None = None  # (bundle, wall time it came)
        self.overdue = False  # the held bundle was found past its timeout once (expire steps it at the next look)
        self.released = 0  # bundles stepped without all they waited for
        self.checks = 0  # polls that found a bundle held (what a test waits on to see a hold last)

    def receive(self, bundle: dict, answer) -> None:
        """A bundle as it arrives. The last one again (the lockstep start-up handshake's repeat, ``answer``'s
        :meth:`~robot_nodes.lockstep_answer.LockstepAnswer.is_repeat`) is answered again, unless it is the one held,
        whose answer is still to come; a new one is offered."""
        if answer.is_repeat(bundle["seq"], bundle["stamp"]):
            if self.held is None:
                answer.repeat()
            return
        self.offer(bundle)

    def offer(self, bundle: dict) -> None:
        """A new bundle: the one held before it is stepped without what it still misses, then this one is held
        if it misses something, else stepped."""
        if self.held is not None:
            self._release(f"bundle seq {bundle['seq']} came first")
        if self.missing(bundle):
            self.held, self.overdue = (bundle, time.monotonic()), False
            return
        self.step(bundle)

    def poll(self) -> None:
        """Step the held bundle if nothing it waits for is missing any more."""
        if self.held is None:
            return
        self.checks += 1
        if not self.missing(self.held[0]):
            bundle, self.held = self.held[0], None
            self.step(bundle)

    def expire(self) -> None:
        """From the node's steady-clock timer: :meth:`poll`, then step a bundle still missing something after the
        timeout without it, at the second look that finds it overdue. rclpy serves a ready timer before the
        subscriptions ready with it, so a robot held off the CPU past the timeout wakes to this timer first; what
        came for the bundle meanwhile is handed over before the timer's next call, and is taken."""
        self.poll()
        if self.held is None or time.monotonic() - self.held[1] <= self.timeout_s:
            return
        if self.overdue:
            self._release(f"not here after {self.timeout_s:g} s")
        else:
            self.overdue = True

    def _release(self, why: str) -> None:
        bundle, self.held = self.held[0], None
        self.released += 1
        self.logger.warn(f"sensor bundle seq {bundle['seq']} stepped without {', '.join(self.missing(bundle))} "
                         f"({why})", throttle_duration_sec=1.0)
        self.step(bundle)
