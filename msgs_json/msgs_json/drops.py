"""Messages lost before a node took them, counted from gaps in sequence numbers. No ROS.

A subscription's queue (KEEP_LAST) overflows silently, and a BEST_EFFORT stream loses samples; both show as
gaps in the sender's numbering: the DDS publication sequence number (``MessageInfo``) or a payload's own
counter (a sensor bundle's ``seq``). A number that goes back (a restarted sender) starts the count afresh.
"""
from __future__ import annotations

from collections import defaultdict


class GapCounter:
    def __init__(self):
        self.last: dict = {}
        self.dropped: dict = defaultdict(int)

    def see(self, stream, seq, sender=None) -> int:
        """Note message ``seq`` of ``stream`` (from ``sender``); returns how many were skipped before it."""
        if seq is None or isinstance(seq, bool):
            return 0
        seq = int(seq)
        last = self.last.get(stream)
        self.last[stream] = (sender, seq)
        if last is None or last[0] != sender or seq <= last[1] + 1:
            return 0
        gap = seq - last[1] - 1
        self.dropped[stream] += gap
        return gap
