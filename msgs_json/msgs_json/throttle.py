"""Warnings at most once per period for each cause, so that a flood of one cause does not hide another. No ROS.

The simulator's world and node, and the instructor, say why they refused or counted something through one of
these; whatever was refused is still counted every time by the caller."""
from __future__ import annotations

import time


class PerCause:
    """``ready(cause)``: True at most once per ``period_s`` steady seconds for each cause (the first time at once)."""

    def __init__(self, period_s: float = 1.0, steady=time.monotonic):
        self.period_s, self.steady = float(period_s), steady
        self._last: dict[str, float] = {}

    def ready(self, cause: str) -> bool:
        now = self.steady()
        last = self._last.get(cause)
        if last is not None and now - last < self.period_s:
            return False
        self._last[cause] = now
        return True
