"""A monitor node for orchestrating processes: follows /clock, /sim/world and every learner/state."""
from __future__ import annotations

import time

from msgs_json import codec
from msgs_json.codec import PayloadError


class Monitor:
    def __init__(self, robots: int):
        import rclpy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String

        from msgs_json import qos, topics

        from msgs_json.rosutil import RosSession
        # no rclpy signal handler: Ctrl-C is the orchestrating process's KeyboardInterrupt, and the monitor
        # must keep working while that process stops its children
        self.session = RosSession(own_context=True, signals=False).open()
        self.context = self.session.context
        self.node = self.session.add(rclpy.create_node("socbots_monitor", context=self.context,
                                                       start_parameter_services=False))
        self.executor = self.session.executor
        self.sim_time = 0.0
        self.world: dict | None = None
        self.learners: dict[str, dict] = {}
        self.rejected = 0
        self.node.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.CLOCK)
        self.node.create_subscription(String, topics.WORLD, self._on_world, qos.LATCHED)
        for rid in range(1, robots + 1):
            self.node.create_subscription(String, topics.robot_topic(rid, topics.LEARNER_STATE),
                                          lambda m, rid=rid: self._on_learner(rid, m), qos.LATCHED)

    def _on_clock(self, msg):
        self.sim_time = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _decode(self, kind: str, msg):
        try:
            return codec.decode(kind, msg.data)
        except PayloadError as exc:
            self.rejected += 1
            self.node.get_logger().warn(str(exc), throttle_duration_sec=1.0)
            return None

    def _on_world(self, msg):
        self.world = self._decode("world_snapshot", msg) or self.world

    def _on_learner(self, rid, msg):
        state = self._decode("learner_state", msg)
        if state is not None:
            self.learners[f"robot_{rid}"] = state

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and self.context.ok():
            self.executor.spin_once(timeout_sec=max(0.0, min(0.02, end - time.monotonic())))

    def pucks_home(self) -> int:
        return sum(1 for p in (self.world or {}).get("pucks", []) if p.get("at_home"))

    def n_pucks(self) -> int:
        return len((self.world or {}).get("pucks", []))

    def learner_summary(self) -> dict:
        return {rid: {"algorithm": s.get("algorithm"), "learned": s.get("learned", {})}
                for rid, s in self.learners.items()}

    def close(self):
        self.session.close()
