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

Periodic checkpoints keep being written whatever the clock does (:mod:`learner_nodes.epoch_clock`): a clock jump
(the /clock guard's, or a reading that goes back) or a change of clock is a new epoch that saves at once (at most
every ``MIN_SAVE_GAP_S``), and a steady-clock timer saves at least every ``max(10 s, 2 checkpoint periods)``.
"clock jumped" warnings are throttled (one a second, with the count held back); ``use_sim_time`` cannot change
while the node runs (read-only: :func:`msgs_json.node_clock.pin_use_sim_time`). The counts are in the state's
``detail.clock``.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import String

from learner_nodes import checkpoint
from learner_nodes.checkpoint import Writer, params_hash
from learner_nodes.epoch_clock import LearnerClock, Throttle
from msgs_json.node_clock import clock_kind, now_s, pin_use_sim_time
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
STEADY_TICK_S = 0.25  # wall s between two looks at the checkpoint schedule on the steady clock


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
        self.time_base = LearnerClock(self.checkpoint_period)
        self._jump_warnings = Throttle()
        self.clock_counts = self.time_base.counts
        pin_use_sim_time(self)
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
        self._watch_clock()
        self.create_timer(self.state_period, self.publish_state)  # simulated seconds (use_sim_time)
        # the periodic save, also on a clock no /clock message moves
        self.create_timer(STEADY_TICK_S, self._steady_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.publish_state()

    @property
    def t(self) -> float:
        """The learner's time (s, this epoch's clock)."""
        return self.time_base.t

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
        """The clock jumped (a restarted simulator, a forged /clock; the /clock guard's callback): the learner's
        time base restarts at ``t``, its matrix is kept, and the checkpoint is written at once."""
        self.time_base.new_epoch(t)
        self._epoch_started(f"clock jumped {kind}", old, t)
        self._save_if_due()

    def _epoch_started(self, cause: str, old: float | None, t: float) -> None:
        if self.learner is not None:
            self.learner.stamp = t
        held = self._jump_warnings.ready()
        if held is not None:
            more = f"; {held} more since the last warning" if held else ""
            self.get_logger().warn(f"{cause} from {old if old is not None else float('nan'):.2f} s to {t:.2f} s: "
                                   f"new epoch, learner time restarts, matrix kept ({self.time_base.counts['epochs']} "
                                   f"epochs in all{more})")
        ev = {"stamp": max(0.0, t), "robot": self.robot_id, "event": "new_epoch",
              "detail": {"cause": cause, "from": old, "to": t}}
        self.event_pub.publish(String(data=codec.encode("experiment_event", ev)))

    def _observe_clock(self) -> None:
        """Read the node's clock; a reading that goes back, or from another kind of clock, is a new epoch."""
        now = now_s(self)
        jump = self.time_base.observe(now, clock_kind(self))
        if jump is not None:
            self._epoch_started(jump[0], jump[1], now)

    def _save_if_due(self, s: dict | None = None) -> None:
        why = self.time_base.due()
        if why is not None:
            self.save_checkpoint(s, why)

    def _steady_tick(self) -> None:
        self._observe_clock()
        self._save_if_due()

    def state(self) -> dict:
        clock = dict(self.clock_counts, epoch_warnings_held=self._jump_warnings.held_total)
        if self.learner is None:
            return {"robot": self.robot_id, "stamp": self.t, "algorithm": self.kind, "matrix": [],
                    "detail": {"policy": getattr(self.policy, "mapping", {}), "clock": clock}}
        s = self.learner.state_dict(max(self.t, self.learner.stamp))
        s["detail"]["clock"] = clock
        return s

    def publish_state(self):
        self._observe_clock()
        if self.learner is not None:
            for ev in self.learner.drain_events():
                self.event_pub.publish(String(data=codec.encode("experiment_event", ev)))
        s = self.state()
        self.state_pub.publish(String(data=codec.encode("learner_state", s)))
        self._save_if_due(s)

    def save_checkpoint(self, s: dict | None = None, why: str | None = None) -> bool:
        """Write the checkpoint now (never raises; see checkpoint.Writer)."""
        if not self.checkpoint or self.learner is None:
            return False
        s = s or self.state()
        ok = self.writer.save(checkpoint.stamped(s, self.robot_id, self.kind, self.params_hash))
        self.time_base.saved(ok, why)
        return ok

    def final_save(self) -> None:
        """The last checkpoint, stamped with the last known time; needs no live ROS context."""
        if self._final_saved:
            return
        self._final_saved = True
        try:
            self.time_base.observe(now_s(self), clock_kind(self))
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
