"""The foraging robot's learner node (``/robot_<id>/learner``): a thin wrapper of
:class:`learner_nodes.social.SocialLearner` (or of a hand-written greedy / social policy).

It owns the learner and serves the behaviour node's policy calls (choose / reinforce / observe)
in process: the two nodes share the robot's process and executor, and the controller asks on
every condition onset. It publishes learner/state (latched, every ``state_period_s`` simulated
and on shutdown) and learner/events, and checkpoints to ``checkpoint`` so that a restarted
learner resumes where it stopped. Every SocialLearnerParams field is a ROS parameter.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from learner_nodes import checkpoint
from learner_nodes.social import SocialLearner, SocialLearnerParams, greedy_policy, social_policy
from msgs_json import codec, qos, topics
from msgs_json.params import declare_dataclass


class ForageLearnerNode(Node):
    def __init__(self, robot_id: int, learner: str, rng: np.random.Generator | None = None, checkpoint: str = "",
                 **kwargs):
        super().__init__("learner", namespace=topics.robot_ns(robot_id), **kwargs)
        self.robot_id, self.kind = robot_id, learner
        self.checkpoint = self.declare_parameter("checkpoint", checkpoint).value
        self.state_period = float(self.declare_parameter("state_period_s", 1.0).value)
        self.state_pub = self.create_publisher(String, topics.LEARNER_STATE, qos.LATCHED)
        self.event_pub = self.create_publisher(String, topics.LEARNER_EVENTS, qos.EVENT)
        rng = rng if rng is not None else np.random.default_rng(robot_id)
        if learner in ("greedy", "social"):
            self.learner = None
            self.policy = greedy_policy() if learner == "greedy" else social_policy()
        else:
            params = declare_dataclass(self, SocialLearnerParams, SocialLearnerParams(reinforcement=learner))
            self.learner = self._resume(params) or SocialLearner(robot_id, params, rng)
            self.policy = self.learner
        self.t = 0.0
        self._watch_clock()
        self.create_timer(self.state_period, self.publish_state)  # simulated seconds (use_sim_time)
        self.publish_state()

    def _resume(self, params) -> SocialLearner | None:
        state, problem = checkpoint.load(self.checkpoint)
        if problem:
            self.get_logger().error(problem + "; starting fresh")
        if state is None:
            return None
        try:
            lrn = SocialLearner.from_state(state, params)
        except (ValueError, KeyError) as exc:
            self.get_logger().error(f"checkpoint {self.checkpoint} is not this learner's ({exc}); starting fresh")
            return None
        self.get_logger().info(f"resumed from {self.checkpoint} (learner time {lrn.stamp:.1f} s)")
        return lrn

    def _watch_clock(self) -> None:
        from msgs_json.clock_guard import ClockGuard
        self.clock_guard = ClockGuard(self, on_jump=self.new_epoch)

    def new_epoch(self, kind: str, old: float | None, t: float) -> None:
        """The clock jumped (a restarted simulator, a forged /clock): the learner's time base restarts at ``t``;
        its matrix is kept."""
        self.t = t
        if self.learner is not None:
            self.learner.stamp = t
        self.get_logger().warn(f"clock jumped {kind} from {old:.2f} s to {t:.2f} s: new epoch, learner time "
                               "restarts, matrix kept")
        ev = {"stamp": max(0.0, t), "robot": self.robot_id, "event": "new_epoch",
              "detail": {"cause": f"clock jumped {kind}", "from": old, "to": t}}
        self.event_pub.publish(String(data=codec.encode("experiment_event", ev)))

    def state(self) -> dict:
        if self.learner is None:
            return {"robot": self.robot_id, "stamp": self.t, "algorithm": self.kind, "matrix": [],
                    "detail": {"policy": getattr(self.policy, "mapping", {})}}
        return self.learner.state_dict(max(self.t, self.learner.stamp))

    def publish_state(self):
        now = self.get_clock().now().nanoseconds * 1e-9
        self.t = max(self.t, now)
        if self.learner is not None:
            for ev in self.learner.drain_events():
                self.event_pub.publish(String(data=codec.encode("experiment_event", ev)))
        s = self.state()
        self.state_pub.publish(String(data=codec.encode("learner_state", s)))
        if self.checkpoint and self.learner is not None:
            checkpoint.save(self.checkpoint, s)

    def destroy_node(self):
        try:
            self.publish_state()
        except Exception:  # shutting down: the context may be gone
            pass
        return super().destroy_node()
