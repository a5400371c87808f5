"""The troupe member's behaviour node: performs the learner's chosen action through cmd_vel.

It answers every sensor bundle once with a cmd_vel (so a lockstep simulator can go on; see
:mod:`robot_nodes.lockstep_answer`) from a
:class:`robot_nodes.troupe.MotionPlan`, which a ``troupe/action`` message (from the learner
node in the same process) starts at the time of the sensor bundle it answers next.

With its learner node beside it (``learner``), a bundle is answered only once the learner has handled what
the bundle's ``deliveries`` manifest says came with its tick (the leader's IR code, a follower's radio packets,
the reinforcement) and the action it chose has come: the action then starts at that tick, the leader's signal
(acknowledged by the simulator first) goes out in it, and in lockstep the whole IR -> leader -> radio -> follower
chain is tick-exact. The deliveries of a tick are the ones handled since the robot answered the last tick (the
simulator publishes them only after every answer to the last tick has come), so nothing carries over from one tick
to the next. The hold is :class:`robot_nodes.bundle_hold.BundleHold`, as the foraging robot's: after
``HOLD_TIMEOUT_S`` of wall time it answers without them (counted as ``deliveries_missing`` on ``/diagnostics``,
with the learner's unacknowledged radio packets).
"""
from __future__ import annotations

import dataclasses

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from std_msgs.msg import String, UInt8

from learner_nodes.troupe_learner_node import TroupeLearnerNode, parse_compose
from msgs_json import codec, qos, topics
from msgs_json.clock_guard import ClockGuard
from msgs_json.node_clock import pin_use_sim_time
from msgs_json.conversions import diagnostics
from msgs_json.epoch import JumpDetector
from msgs_json.codec import PayloadError
from msgs_json.params import Param, declare_params
from robot_nodes.bundle_hold import HOLD_TIMEOUT_S, BundleHold
from robot_nodes.final_counters import FinalCounters
from robot_nodes.lockstep_answer import LockstepAnswer
from robot_nodes.sensor_silence import POLL_S, SensorSilence
from robot_nodes.troupe import MotionPlan

PARAMETERS = {
    "act_s": Param(2.0, "simulated seconds an action is performed (then undone for as long)", min=0.1, max=60.0),
    "compose": Param("", "compositional troupe 'D,S': the D x S (direction, speed band) motions of troupe_compose; "
                     "'' = the flat motions"),
}


# the deliveries each role's learner handles (TroupeLearnerNode subscribes to these)
LEARNER_DELIVERIES = {"leader": ("ir", "reinforcement"), "follower": ("radio", "reinforcement")}


class TroupeBehaviourNode(FinalCounters, Node):
    def __init__(self, robot_id: int, compose: str = "", **kwargs):
        super().__init__("behaviour", namespace=topics.robot_ns(robot_id), **kwargs)
        self.robot_id = robot_id
        specs = dict(PARAMETERS, compose=dataclasses.replace(PARAMETERS["compose"], default=compose))
        p = declare_params(self, specs)
        self.plan = MotionPlan(act_s=float(p["act_s"]))
        comps = parse_compose(p["compose"])
        if comps:
            from robot_nodes.troupe_compose import motions
            self.plan.motions = motions(*comps)
        self.t = 0.0
        self.rejected = 0
        self.clock_guard = ClockGuard(self)  # refuses /clock stamps rclpy cannot hold
        pin_use_sim_time(self)  # fixed while it runs: a change would also drop the /clock guard
        self.stamp_jumps = JumpDetector()  # a restarted simulator: the motion under way is dropped
        self.cmd = self.create_publisher(TwistStamped, topics.CMD_VEL, qos.COMMAND)
        self.answer = LockstepAnswer(self.cmd, robot_id)  # each cmd_vel stamped with the tick it answers
        self.answer.watch_epoch(self)
        self.events = self.create_publisher(String, topics.BEHAVIOUR_EVENTS, qos.EVENT)
        self.create_subscription(UInt8, topics.TROUPE_ACTION, self.on_action, qos.COMMAND)
        # the sensors last of the process's readers (make_troupe_nodes builds the learner before this node): DDS
        # announces a process's readers in the order it made them, so once the simulator's first bundle has been
        # answered its IR, radio and reinforcement writers have matched the learner's readers too, and the first IR
        # code is not lost to discovery (the forage robot subscribes to its sensors last for the same reason)
        self.create_subscription(String, topics.SENSORS, self.on_sensors, qos.SENSOR)
        self.learner = None  # the learner node of this process (make_troupe_nodes): bundles wait for its handling
        # the learner's counts (deliveries handled, actions sent) and the actions come, when the last tick was
        # answered: what a bundle waits for is counted from there
        self.base: dict[str, int] = {}
        self.sent_base = self.got_base = 0
        self.actions_got = 0
        self.pending: int | None = None  # an action that came: it starts at the next bundle answered
        # a bundle waiting for its learner; hold.released: answered before the learner had handled its deliveries
        self.hold = BundleHold(self._missing, self._step, self.get_logger())
        self.create_timer(HOLD_TIMEOUT_S / 4, self.hold.expire, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.silence = SensorSilence(robot_id, self.get_logger())  # says so when no bundle comes (wall clock)
        self.create_timer(POLL_S, self.silence.poll, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.EVENT)
        self.create_timer(1.0, self.publish_diagnostics)  # simulated seconds

    def counters(self) -> dict:
        vals = {"rejected": self.rejected, "deliveries_missing": self.hold.released,
                "unstampable_stamps": self.answer.unstampable, "sensor_silences": self.silence.silences,
                "epochs": self.stamp_jumps.epochs, **self.clock_guard.counts}
        if self.learner is not None:
            vals["radio_unacknowledged"] = self.learner.unacked
        return vals

    def publish_diagnostics(self) -> None:
        vals = self.counters()
        bad = self.hold.released or vals.get("radio_unacknowledged", 0)
        self.diag_pub.publish(diagnostics(self.t, [(
            f"robot_{self.robot_id}: behaviour", DiagnosticStatus.WARN if bad else DiagnosticStatus.OK,
            "answered ticks before their deliveries were handled" if bad else "ok", vals, f"robot_{self.robot_id}")]))

    def attach_learner(self, learner) -> None:
        self.learner = learner
        learner.on_handled = self.hold.poll
        self._rebase()

    def _rebase(self) -> None:
        ln = self.learner
        if ln is not None:
            self.base, self.sent_base, self.got_base = dict(ln.handled), ln.actions_sent, self.actions_got

    def _missing(self, bundle: dict) -> list[str]:
        """What the learner has not yet handled of what ``bundle``'s manifest names, and whether its action has not
        come (counted from the answer to the last tick: a manifest that named what never comes, from a foreign or
        broken bundle, costs one hold)."""
        ln = self.learner
        if ln is None:
            return []
        named = bundle.get("deliveries") or {}
        miss = [f"its learner's handling of {n} {k} deliveries" for k in LEARNER_DELIVERIES.get(ln.role, ())
                if (n := int(named.get(k, 0)) - (ln.handled[k] - self.base[k])) > 0]
        if ln.actions_sent - self.sent_base > self.actions_got - self.got_base:
            miss.append("its learner's action")
        return miss

    def on_sensors(self, msg: String):
        try:
            bundle = codec.decode("sensors", msg.data, topic=self.resolve_topic_name(topics.SENSORS))
        except PayloadError as exc:  # answered with the last time and stamp (the simulator drops it)
            self.rejected += 1
            self.get_logger().warn(f"{exc}; going on with the last time", throttle_duration_sec=1.0)
            self._answer(None)
            return
        self.silence.heard()
        self.hold.receive(bundle, self.answer)

    def _step(self, bundle: dict) -> None:
        self.t = float(bundle["stamp"])
        self._answer(self.t)

    def _answer(self, tick: float | None) -> None:
        if self.stamp_jumps.check(self.t):
            self.plan.action = None
            self.pending = None
            self.get_logger().warn(f"new epoch at t={self.t:.2f} s (sensor time jumped): the motion under way is "
                                   f"dropped ({self.stamp_jumps.epochs} epochs so far)", throttle_duration_sec=1.0)
        if self.pending is not None and tick is not None:
            self._begin(self.pending)
            self.pending = None
        v, w = self.plan.command(self.t)
        tw = Twist()
        tw.linear.x, tw.angular.z = v, w
        self.answer.send(tw, tick)
        if tick is not None:
            self._rebase()  # what the learner handles from now on belongs to the next tick

    def on_action(self, msg: UInt8):
        a = int(msg.data)
        self.actions_got += 1
        if not 0 <= a < len(self.plan.motions):
            self.rejected += 1
            self.get_logger().warn(f"action {a} unknown; ignored", throttle_duration_sec=1.0)
        else:
            self.pending = a
        self.hold.poll()

    def _begin(self, a: int) -> None:
        self.plan.begin(a, self.t)
        ev = {"stamp": self.t, "robot": self.robot_id, "event": "action", "behaviour": self.plan.motions[a][0]}
        self.events.publish(String(data=codec.encode("experiment_event", ev)))


def make_troupe_nodes(args, **kw):
    # --size, --checkpoint and --force-fresh are the learner's parameter defaults: -p size:=3 or a params file wins
    compose = getattr(args, "compose", "") or ""
    # the learner first: its readers of what a tick delivers are made before the behaviour's sensors reader
    learner = TroupeLearnerNode(args.id, args.role, seed=args.seed, size=args.size,
                                checkpoint_path=getattr(args, "checkpoint", "") or "",
                                force_fresh=bool(getattr(args, "force_fresh", False)),
                                join_on_announcement=bool(getattr(args, "join_on_announcement", False)),
                                compose=compose, **kw)
    behaviour = TroupeBehaviourNode(args.id, compose=compose, **kw)
    behaviour.attach_learner(learner)
    return [behaviour, learner]
