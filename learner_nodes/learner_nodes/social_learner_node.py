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
from msgs_json.params import Param, declare_dataclass, declare_params

PARAMETERS = {
    "checkpoint": Param("", "learner state file, resumed from at start and rewritten every state_period_s"),
    "state_period_s": Param(1.0, "learner/state and checkpoint period, simulated s", min=0.01, max=3600.0),
}


class ForageLearnerNode(Node):
    def __init__(self, robot_id: int, learner: str, rng: np.random.Generator | None = None, checkpoint: str = "",
                 **kwargs):
        super().__init__("learner", namespace=topics.robot_ns(robot_id), **kwargs)
        self.robot_id, self.kind = robot_id, learner
        specs = dict(PARAMETERS, checkpoint=Param(checkpoint, PARAMETERS["checkpoint"].description))
        p = declare_params(self, specs)  # the checkpoint given here is a default: -p checkpoint:=... wins
        self.checkpoint = p["checkpoint"]
        self.state_period = float(p["state_period_s"])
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
