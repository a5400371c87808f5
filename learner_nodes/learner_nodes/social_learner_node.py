"""The foraging robot's learner node (``/robot_<id>/learner``): a thin wrapper of
:class:`learner_nodes.social.SocialLearner` (or of a hand-written greedy / social policy).

It owns the learner and serves the behaviour node's policy calls (choose / reinforce / observe)
in process: the two nodes share the robot's process and executor, and the controller asks on
every condition onset. It publishes learner/state (latched, every ``state_period_s`` simulated
and on shutdown) and learner/events, and checkpoints to ``checkpoint`` so that a restarted
learner resumes where it stopped. Every SocialLearnerParams field is a ROS parameter.

Every stop saves: ``destroy_node`` (reached on Ctrl-C, SIGTERM and the launcher's stop) writes the final
checkpoint before it touches anything that needs a live ROS context. A checkpoint of another robot,
algorithm or shape is refused and kept aside (:mod:`learner_nodes.checkpoint`); ``force_fresh`` starts over.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from learner_nodes import checkpoint
from learner_nodes.checkpoint import Writer, params_hash
from learner_nodes.social import SocialLearner, SocialLearnerParams, greedy_policy, social_policy
from msgs_json import codec, qos, topics
from msgs_json.params import Param, declare_dataclass, declare_params

PARAMETERS = {
    "checkpoint": Param("", "learner state file, resumed from at start and rewritten every checkpoint_period_s "
                        "and on every stop"),
    "state_period_s": Param(1.0, "learner/state period, simulated s", min=0.01, max=3600.0),
    "checkpoint_period_s": Param(1.0, "simulated seconds between checkpoint saves, at learner/state publications "
                                 "(default: state_period_s; 0 = only on stop); the final save happens on every stop",
                                 min=0.0, max=86400.0),
    "force_fresh": Param(False, "start over even if the checkpoint holds this robot's learner (the old file is kept "
                         "aside)"),
}


class ForageLearnerNode(Node):
    def __init__(self, robot_id: int, learner: str, rng: np.random.Generator | None = None, checkpoint: str = "",
                 force_fresh: bool = False, **kwargs):
        super().__init__("learner", namespace=topics.robot_ns(robot_id), **kwargs)
        self.robot_id, self.kind = robot_id, learner
        # the checkpoint and force_fresh given here are defaults: -p checkpoint:=... or a params file wins
        specs = dict(PARAMETERS, checkpoint=dataclasses.replace(PARAMETERS["checkpoint"], default=checkpoint),
                     force_fresh=dataclasses.replace(PARAMETERS["force_fresh"], default=bool(force_fresh)))
        period = specs.pop("checkpoint_period_s")
        p = declare_params(self, specs)
        self.checkpoint = p["checkpoint"]
        self.state_period = float(p["state_period_s"])
        # its default is state_period_s: declared once that is known
        self.checkpoint_period = float(declare_params(self, {
            "checkpoint_period_s": dataclasses.replace(period, default=self.state_period)})["checkpoint_period_s"])
        self.force_fresh = bool(p["force_fresh"])
        self.writer = Writer(self.checkpoint, self.get_logger())
        self._saved_t = 0.0
        self._final_saved = False
        self.state_pub = self.create_publisher(String, topics.LEARNER_STATE, qos.LATCHED)
        self.event_pub = self.create_publisher(String, topics.LEARNER_EVENTS, qos.EVENT)
        rng = rng if rng is not None else np.random.default_rng(robot_id)
        if learner in ("greedy", "social"):
            self.learner = None
            self.policy = greedy_policy() if learner == "greedy" else social_policy()
        else:
            params = declare_dataclass(self, SocialLearnerParams, SocialLearnerParams(reinforcement=learner))
            self.params_hash = params_hash(params)
            self.learner = self._resume(params) or SocialLearner(robot_id, params, rng)
            self.policy = self.learner
        self.t = 0.0
        self._watch_clock()
        self.create_timer(self.state_period, self.publish_state)  # simulated seconds (use_sim_time)
        self.publish_state()

    def _resume(self, params) -> SocialLearner | None:
        state, note = checkpoint.load(self.checkpoint, self.robot_id, self.kind, self.params_hash, self.force_fresh)
        if state is None:
            if note:
                self.get_logger().error(note + "; starting fresh")
            return None
        if note:
            self.get_logger().warn(note)
        try:
            lrn = SocialLearner.from_state(state, params)
        except (ValueError, KeyError, TypeError, IndexError) as exc:
            kept = checkpoint.keep_aside(self.checkpoint, "refused")
            self.get_logger().error(f"checkpoint {self.checkpoint} refused: not this learner's shape ({exc}); "
                                    f"kept as {kept}; starting fresh")
            return None
        self.get_logger().info(f"resumed from {self.checkpoint} (learner time {lrn.stamp:.1f} s)")
        return lrn

    def _watch_clock(self) -> None:
        from msgs_json.clock_guard import ClockGuard
        self.clock_guard = ClockGuard(self, on_jump=self.new_epoch)

    def new_epoch(self, kind: str, old: float | None, t: float) -> None:
        """The clock jumped (a restarted simulator, a forged /clock): the learner's time base restarts at ``t``;
        its matrix is kept."""
        self.t = self._saved_t = t  # the periodic checkpoint restarts on the new clock too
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
        if self.checkpoint_period > 0 and self.t - self._saved_t >= self.checkpoint_period - 1e-9:
            self.save_checkpoint(s)

    def save_checkpoint(self, s: dict | None = None) -> bool:
        """Write the checkpoint now (never raises; see checkpoint.Writer)."""
        if not self.checkpoint or self.learner is None:
            return False
        s = s or self.state()
        if self.writer.save(checkpoint.stamped(s, self.robot_id, self.kind, self.params_hash)):
            self._saved_t = self.t
            return True
        return False

    def final_save(self) -> None:
        """The last checkpoint, stamped with the last known time; needs no live ROS context."""
        if self._final_saved:
            return
        self._final_saved = True
        try:
            self.t = max(self.t, self.get_clock().now().nanoseconds * 1e-9)
        except Exception:  # noqa: BLE001 - a clock on a dead context: keep the last time seen
            pass
        self.save_checkpoint()

    def destroy_node(self):
        self.final_save()  # first: everything below may fail once the context is shut down
        try:
            self.publish_state()
        except Exception:  # noqa: BLE001 - shutting down: the context may be gone; the checkpoint is written
            pass
        return super().destroy_node()
