"""A guard in front of a node's /clock subscription (rclpy's TimeSource, with use_sim_time).

- refuses a /clock stamp rclpy cannot represent (negative seconds would raise inside rclpy's own callback
  and stop the process), counting it;
- detects a jump (:mod:`msgs_json.epoch`) and calls ``on_jump(kind, old, new)``;
- warns (throttled, counted) while /clock has more than one publisher: only the simulator may publish it.

rclpy 7.1.6 keeps the TimeSource's subscription in ``node._time_source._clock_sub``; the guard wraps its
callback, so the node's clock sees only the stamps the guard lets through.
"""
from __future__ import annotations

import time

from msgs_json import topics
from msgs_json.epoch import JumpDetector

PUBLISHER_CHECK_S = 2.0  # wall seconds between two looks at /clock's publishers


class ClockGuard:
    def __init__(self, node, on_jump=None, max_forward_s: float | None = None):
        self.node = node
        self.on_jump = on_jump
        self.detector = JumpDetector() if max_forward_s is None else JumpDetector(max_forward_s)
        self.counts = {"clock_rejected": 0, "clock_jumps": 0, "clock_extra_publishers": 0}
        self._next_check = 0.0
        ts = getattr(node, "_time_source", None)
        self.sub = getattr(ts, "_clock_sub", None)
        if self.sub is not None:
            self.inner = self.sub.callback
            self.sub.callback = self.on_clock

    def on_clock(self, msg) -> None:
        sec, nsec = int(msg.clock.sec), int(msg.clock.nanosec)
        if sec < 0 or not 0 <= nsec < 1_000_000_000:
            self.counts["clock_rejected"] += 1
            self.node.get_logger().warn(f"/clock stamp ({sec} s, {nsec} ns) is not a time; ignored",
                                        throttle_duration_sec=1.0)
            return
        self._check_publishers()
        t = sec + nsec * 1e-9
        old = self.detector.last
        kind = self.detector.check(t)
        self.inner(msg)
        if kind:
            self.counts["clock_jumps"] += 1
            if self.on_jump:
                self.on_jump(kind, old, t)

    def _check_publishers(self) -> None:
        now = time.monotonic()
        if now < self._next_check:
            return
        self._next_check = now + PUBLISHER_CHECK_S
        n = self.node.count_publishers(topics.CLOCK)
        if n > 1:
            self.counts["clock_extra_publishers"] += 1
            names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                            for i in self.node.get_publishers_info_by_topic(topics.CLOCK)})
            self.node.get_logger().warn(f"/clock has {n} publishers ({', '.join(names)}); only the simulator "
                                        "should publish it", throttle_duration_sec=10.0)
