"""A robot's behaviour node logs its counters once more when it stops. No ROS in this module.

A short run can end before ``/diagnostics`` (1 Hz simulated) has matched a late subscriber, so the last counts
(``deliveries_missing``, ``position_repeats``, the rejects, ...) also go to the process's log as one line,
``final counters {...}`` (JSON), which tests and users read back.
"""
from __future__ import annotations

import json
import sys


class FinalCounters:
    """Mixin before ``Node`` in a behaviour node's bases: ``destroy_node`` first prints ``self.counters()``
    (stderr, not the logger: the context may be down by now)."""

    robot_id: int

    def counters(self) -> dict:
        raise NotImplementedError

    def destroy_node(self):
        print(f"[INFO] [robot_{self.robot_id}.behaviour]: final counters {json.dumps(self.counters(), sort_keys=True)}",
              file=sys.stderr, flush=True)
        return super().destroy_node()
