"""Time that can go backwards: detect a clock jump (a new epoch). No ROS.

A restarted simulator starts its clock at 0 again; a forged /clock message can move it anywhere.
A robot treats either as a new *epoch*: rate limits, timers and windows restart on the new clock,
what was learned (the matrix) is kept.

A jump is a time earlier than the last one by more than ``BACKWARD_TOLERANCE_S`` or later by more
than ``MAX_FORWARD_S`` (60 simulated seconds: the simulator publishes /clock at least a few times per
wall second and each sensor bundle 0.1 s after the previous one, so a healthy clock never skips a
minute; a faster-than-real-time run at rtf 100 still moves under 10 s between two /clock messages).
"""
from __future__ import annotations

import math

MAX_FORWARD_S = 60.0
BACKWARD_TOLERANCE_S = 1e-6


class JumpDetector:
    """``check(t)`` -> None, 'backwards' or 'forwards' (and the new time becomes the reference)."""

    def __init__(self, max_forward_s: float = MAX_FORWARD_S):
        self.max_forward_s = float(max_forward_s)
        self.last: float | None = None
        self.epochs = 0

    def check(self, t: float) -> str | None:
        t = float(t)
        last, self.last = self.last, t
        if last is None or not math.isfinite(t):
            return None
        if t < last - BACKWARD_TOLERANCE_S:
            kind = "backwards"
        elif t > last + self.max_forward_s:
            kind = "forwards"
        else:
            return None
        self.epochs += 1
        return kind

    def reset(self, t: float | None = None) -> None:
        self.last = None if t is None else float(t)
