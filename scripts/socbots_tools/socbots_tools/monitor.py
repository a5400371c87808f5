"""A monitor node for orchestrating processes: follows /clock, /sim/world and every learner/state.

A learner state is kept only if it is usable (:func:`learner_state_problem`): the robot it names is the one whose
topic it came on, its algorithm is the one the robots run (``algorithm``, if the monitor is told; else one that a
robot can run), and it has the fields its consumers read (``forage learn --ros`` reads ``learned`` and the
learning curve's ``detail``). Anything else is rejected, counted (``rejected``, and per robot in
``rejected_learner_states``) and logged at most once a second; the last usable state is kept.
"""
from __future__ import annotations

import math
import time

from msgs_json import codec
from msgs_json.topics import robot_order
from msgs_json.codec import PayloadError

POLICY_KINDS = ("greedy", "social")  # hand-written policies: their state is the mapping (detail.policy), no matrix


def expected_algorithm(mode: str) -> str:
    """The ``algorithm`` a robot started with ``--learner mode`` publishes in its learner state."""
    from learner_nodes.social import ALGORITHM
    return mode if mode in POLICY_KINDS else ALGORITHM


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def learner_state_problem(state: dict, rid: int, algorithm: str | None = None) -> str | None:
    """Why a (schema-valid) learner state on robot ``rid``'s topic is unusable, or None. ``algorithm``: the one
    the robot runs, if known; else any that a robot runs is taken."""
    from learner_nodes.social import ALGORITHM, BEHAVIOURS, CONDITIONS
    if not isinstance(state, dict):
        return "not a learner state"
    if state.get("robot") != rid:
        return f"it names robot {state.get('robot')!r}, on robot {rid}'s topic"
    alg = state.get("algorithm")
    if algorithm is not None and alg != algorithm:
        return f"algorithm {alg!r}, robot {rid} runs {algorithm!r}"
    detail = state.get("detail")
    if alg in POLICY_KINDS:
        return None if isinstance(detail, dict) and isinstance(detail.get("policy"), dict) else \
            f"a {alg!r} policy state without detail.policy"
    if alg != ALGORITHM:
        return f"algorithm {alg!r} is not one a robot runs ({ALGORITHM!r}, {', '.join(map(repr, POLICY_KINDS))})"
    matrix = state.get("matrix")
    if not (isinstance(matrix, list) and len(matrix) == len(CONDITIONS)
            and all(isinstance(r, list) and len(r) == len(BEHAVIOURS) for r in matrix)):
        return f"its matrix is not {len(CONDITIONS)} x {len(BEHAVIOURS)}"
    learned = state.get("learned")
    if not isinstance(learned, dict) or any(c not in learned for c in CONDITIONS):
        return "no 'learned' time (or null) for every condition"
    if any(v is not None and not _number(v) for v in learned.values()):
        return "a 'learned' time that is not a number or null"
    if not isinstance(detail, dict):
        return "no 'detail'"
    if not _number(detail.get("policy_fraction")) or not 0.0 <= detail["policy_fraction"] <= 1.0:
        return "no detail.policy_fraction in 0..1"
    since = detail.get("correct_since")
    if not isinstance(since, dict) or any(v is not None and not _number(v) for v in since.values()):
        return "no detail.correct_since (condition -> time or null)"
    intervals = detail.get("correct_intervals") or {}
    if not isinstance(intervals, dict) or not all(
            isinstance(v, list) and all(isinstance(ab, list) and len(ab) == 2 and all(map(_number, ab)) for ab in v)
            for v in intervals.values()):
        return "detail.correct_intervals is not condition -> [[from, to], ...]"
    params = detail.get("params")
    if not isinstance(params, dict) or not _number(params.get("stability_window_s")):
        return "no detail.params.stability_window_s"
    return None


class Monitor:
    def __init__(self, robots: int, algorithm: str | None = None):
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
        self.algorithm = algorithm  # what every robot's learner publishes, if known (expected_algorithm)
        self.rejected = 0  # payloads refused: undecodable, or a learner state that is not usable
        self.rejected_learner_states = {f"robot_{rid}": 0 for rid in range(1, robots + 1)}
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
        if state is None:
            return
        why = learner_state_problem(state, rid, self.algorithm)
        if why is not None:
            key = f"robot_{rid}"
            self.rejected += 1
            self.rejected_learner_states[key] += 1
            self.node.get_logger().warn(f"learner state on robot {rid}'s topic rejected: {why} "
                                        f"({self.rejected_learner_states[key]} rejected so far)",
                                        throttle_duration_sec=1.0)
            return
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
                for rid, s in self.learner_states().items()}

    def learner_states(self) -> dict:
        """The last usable state of each robot's learner, in robot order (not the order they came in)."""
        return {rid: self.learners[rid] for rid in sorted(self.learners, key=robot_order)}

    def close(self):
        self.session.close()
