"""The foraging robot's nodes: this behaviour node and the learner node
(:mod:`learner_nodes.social_learner_node`), in one process per robot.

Thin wrappers. The algorithms are :class:`robot_nodes.foraging.ForagingController` and
:class:`learner_nodes.social.SocialLearner` (or the hand-written greedy / social policies),
the very objects the headless experiments step.

- behaviour node (``/robot_<id>/behaviour``): every sensor bundle, with the position fix and
  radio packets that arrived since the previous bundle, goes through ``controller.step``, once
  the deliveries the bundle names have come (``missing_deliveries``); the action goes out as
  gripper/command (on change) and radio/tx (at most 1 Hz), each acknowledged by the simulator,
  then behaviour/events and cmd_vel (always, so a lockstep simulator can go on).
- learner node (``/robot_<id>/learner``): owns the learner and serves the controller's policy
  calls (choose / reinforce / observe) in process; publishes learner/state (latched, 1 Hz
  simulated and on shutdown), learner/events, and checkpoints to ``checkpoint`` so that a
  restarted learner resumes where it stopped.
"""
from __future__ import annotations

import math

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseWithCovarianceStamped, Twist, TwistStamped
from std_msgs.msg import String, UInt32, UInt8MultiArray

from learner_nodes.social_learner_node import ForageLearnerNode
from msgs_json import codec, qos, topics
from msgs_json.clock_guard import ClockGuard
from msgs_json.node_clock import now_s, pin_use_sim_time
from msgs_json.codec import PayloadError
from msgs_json.drops import GapCounter
from msgs_json.epoch import JumpDetector
from msgs_json.params import declare_dataclass
from msgs_json.rosutil import acknowledged
from robot_nodes.foraging import ForagingController, ForagingParams
from robot_nodes.bundle_hold import HOLD_TIMEOUT_S, BundleHold
from robot_nodes.final_counters import FinalCounters
from robot_nodes.lockstep_answer import LockstepAnswer
from robot_nodes.sensor_silence import POLL_S, SensorSilence
from msgs_json.seeding import robot_seed_sequences
from msgs_json.conversions import diagnostics, pose_to_fix


def robot_streams(seed: int, robot_id: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The controller's and the learner's random streams (as in the headless runner)."""
    c, lr = robot_seed_sequences(seed, robot_id)
    return np.random.default_rng(c), np.random.default_rng(lr)


def missing_deliveries(bundle: dict, have_fix: bool, n_packets: int) -> list[str]:
    """What the bundle's ``deliveries`` manifest names that has not come yet (the position fix and the radio
    packets: what the controller takes with the bundle). A bundle without a manifest misses nothing."""
    d = bundle.get("deliveries") or {}
    miss = []
    if d.get("position") and not have_fix:
        miss.append("its position fix")
    if n_packets < d.get("radio", 0):
        miss.append(f"{d['radio'] - n_packets} radio packet(s)")
    return miss


# the controller's timing fields and their fresh values (as ForagingController.__init__ sets them); a field
# holding a time of the old clock would hold back a rate limit, a timer or a window on the new one
_FAR_PAST = -1e9


def restart_controller(controller, t: float) -> None:
    """Restart a ForagingController's timers, rate limits and windows at time ``t`` (its policy is kept).

    Uses ``controller.new_epoch(t)`` when the controller has one; otherwise resets the timing fields it knows.
    """
    if callable(getattr(controller, "new_epoch", None)):
        controller.new_epoch(t)
        return
    t = float(t)
    fresh = {"t_prev": None, "t_state": t, "t_wander": _FAR_PAST, "t_tx": _FAR_PAST, "t_progress": t,
             "no_approach_until": _FAR_PAST, "backoff_until": _FAR_PAST, "stuck_ref": None, "local_search": None,
             "food_seen": None, "episode": None, "t": t}
    for name, value in fresh.items():
        if hasattr(controller, name):
            setattr(controller, name, value)
    for name in ("last_msg", "last_fired", "peers", "recent_eps"):
        v = getattr(controller, name, None)
        if hasattr(v, "clear"):
            v.clear()


class ForageBehaviourNode(FinalCounters, Node):
    def __init__(self, robot_id: int, policy, seed: int = 0, arena: dict | None = None, **kwargs):
        super().__init__("behaviour", namespace=topics.robot_ns(robot_id), **kwargs)
        self.robot_id = robot_id
        params = declare_dataclass(self, ForagingParams, ForagingParams.from_arena_config(arena or {}))
        rng, _ = robot_streams(seed, robot_id)
        self.controller = ForagingController(robot_id, params, rng, policy)
        self.fix: dict | None = None
        # the stamp of the last fix taken: a lockstep simulator sends an unanswered tick's fix again with its bundle
        # (lockstep_resend_s), and a copy that comes after the first must not be taken for a later tick's
        self.fix_stamp: tuple[int, int] | None = None
        self.fix_repeats = 0  # copies of a fix already taken, ignored
        self.rx: list[tuple[int, bytes]] = []
        self.rejected = 0
        self.cmd = self.create_publisher(TwistStamped, topics.CMD_VEL, qos.COMMAND)
        self.grip = self.create_publisher(String, topics.GRIPPER_COMMAND, qos.COMMAND)
        self.tx = self.create_publisher(UInt8MultiArray, topics.RADIO_TX, qos.COMMAND)
        self.events = self.create_publisher(String, topics.BEHAVIOUR_EVENTS, qos.EVENT)
        # sensors last: when a tick's fix or packets are ready together with its bundle, the executor
        # (which serves ready subscriptions in creation order) hands them over first
        self.create_subscription(PoseWithCovarianceStamped, topics.POSITION, self.on_position, qos.SENSOR)
        self.create_subscription(UInt8MultiArray, topics.RADIO_RX, self.on_radio, qos.EVENT)
        self.create_subscription(String, topics.SENSORS, self.on_sensors, qos.SENSOR)
        self.answer = LockstepAnswer(self.cmd, robot_id)  # each cmd_vel stamped with the tick it answers
        # a bundle whose deliveries (its manifest) have not all come yet; hold.released: stepped without them
        self.hold = BundleHold(lambda b: missing_deliveries(b, self.fix is not None, len(self.rx)), self._step,
                               self.get_logger())
        self.unacked = 0  # side commands not acknowledged in time (HOLD_TIMEOUT_S each)
        self.create_timer(HOLD_TIMEOUT_S / 4, self.hold.expire, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.silence = SensorSilence(robot_id, self.get_logger())  # says so when no bundle comes (wall clock)
        self.create_timer(POLL_S, self.silence.poll, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._watch_epochs()
        self._watch_drops()

    def _bad(self, what: str) -> None:
        self.rejected += 1
        self.get_logger().warn(what, throttle_duration_sec=1.0)

    def on_position(self, msg):
        fix = pose_to_fix(msg)
        if not all(math.isfinite(v) for v in (fix["x"], fix["y"], fix["theta"], *fix["cov"])):
            return self._bad(f"position fix with non-finite values {fix} ignored")
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if key == self.fix_stamp:
            self.fix_repeats += 1
            return
        self.fix, self.fix_stamp = fix, key
        self.hold.poll()

    def on_radio(self, msg):
        data = bytes(msg.data)
        if len(data) != 6:
            return self._bad(f"radio packet of {len(data)} bytes ignored")
        self.rx.append((data[0] & 0x0F, data))
        self.hold.poll()

    # ---- drops: what the inputs' queues lost, counted and published in /diagnostics ---------------------
    def _watch_drops(self) -> None:
        """Count gaps in the sensor bundles' seq and in the fixes' and packets' publication sequence numbers."""
        self.gaps = GapCounter()
        for sub in self.subscriptions:
            stream = {self.resolve_topic_name(topics.POSITION): "position",
                      self.resolve_topic_name(topics.RADIO_RX): "radio_rx"}.get(sub.topic_name)
            if stream:
                def counted(msg, info, inner=sub.callback, stream=stream):
                    self.gaps.see(stream, info.get("publication_sequence_number"))
                    inner(msg)
                sub.callback = counted  # rclpy now passes the MessageInfo too
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.EVENT)
        self.create_timer(1.0, self.publish_diagnostics)  # simulated seconds

    def counters(self) -> dict:
        return {"rejected": self.rejected, "epochs": self.epochs, "deliveries_missing": self.hold.released,
                "side_commands_unacknowledged": self.unacked, "unstampable_stamps": self.answer.unstampable,
                "position_repeats": self.fix_repeats, "sensor_silences": self.silence.silences,
                **self.clock_guard.counts,
                **{f"{s}_dropped": self.gaps.dropped[s] for s in ("sensors", "position", "radio_rx")}}

    def publish_diagnostics(self) -> None:
        vals = self.counters()
        t = now_s(self)
        self.diag_pub.publish(diagnostics(t, [(f"robot_{self.robot_id}: behaviour", DiagnosticStatus.OK, "ok", vals,
                                                f"robot_{self.robot_id}")]))

    # ---- epochs: a restarted simulator or a clock that jumped ------------------------------------------
    def _watch_epochs(self) -> None:
        self.clock_guard = ClockGuard(self)
        pin_use_sim_time(self)  # fixed while it runs: a change would also drop the /clock guard
        self.stamp_jumps = JumpDetector()
        self.sim_epoch: int | None = None
        self.epoch_pending: str | None = None
        self.epochs = 0
        self.create_subscription(UInt32, topics.SIM_EPOCH, self.on_sim_epoch, qos.LATCHED)

    def on_sim_epoch(self, msg: UInt32) -> None:
        e = int(msg.data)
        if self.sim_epoch is not None and e != self.sim_epoch:
            self.epoch_pending = f"simulator epoch {self.sim_epoch} -> {e}"
            self.answer.forget()  # the new simulator's first bundle is new, even if it looks like the old one's last
            self.fix_stamp = None  # and so is its first fix
        self.sim_epoch = e

    def new_epoch(self, t: float, cause: str) -> None:
        """Restart the controller's timers, rate limits and windows on the new clock; the learning is kept.
        Counted (``epochs``) and published as an event each time; logged at most once a second (a flood of forged
        bundles would otherwise log every one)."""
        self.epochs += 1
        restart_controller(self.controller, t)
        self.get_logger().warn(f"new epoch at t={t:.2f} s ({cause}): timers and rate limits restart, learning kept "
                               f"({self.epochs} epochs so far)", throttle_duration_sec=1.0)
        ev = {"stamp": max(0.0, t), "robot": self.robot_id, "event": "new_epoch", "detail": {"cause": cause}}
        self.events.publish(String(data=codec.encode("experiment_event", ev)))

    def on_sensors(self, msg: String):
        try:
            bundle = codec.decode("sensors", msg.data, topic=self.resolve_topic_name(topics.SENSORS))
        except PayloadError as exc:
            self._bad(f"{exc}; stopping (answered with the last stamp: the simulator drops it)")
            self.answer.send(Twist())
            return
        self.silence.heard()
        # a new /sim/epoch made the answer forget the old simulator's last bundle (on_sim_epoch), so the new one's
        # first bundle is never taken for a repeat, and its own repeats are
        self.hold.receive(bundle, self.answer)

    def _publish_side(self, pub, msg) -> None:
        """A command beside cmd_vel, acknowledged by the simulator before cmd_vel goes out: a lockstep simulator
        steps on cmd_vel."""
        pub.publish(msg)
        if not acknowledged(pub, HOLD_TIMEOUT_S, self.get_logger()):
            self.unacked += 1

    def _step(self, bundle: dict) -> None:
        self.gaps.see("sensors", bundle["seq"])
        jump = self.stamp_jumps.check(bundle["stamp"])
        if jump or self.epoch_pending:
            self.new_epoch(bundle["stamp"], self.epoch_pending or f"sensor time jumped {jump}")
            self.epoch_pending = None
        fix, rx = self.fix, self.rx
        self.fix, self.rx = None, []
        try:
            act = self.controller.step(bundle["stamp"], bundle, fix, rx)
        except (ArithmeticError, ValueError, TypeError, KeyError, IndexError) as exc:
            # a schema-valid bundle the controller cannot use (e.g. extreme values): this tick is lost, not the robot
            self._bad(f"sensor bundle seq {bundle['seq']} not usable ({type(exc).__name__}: {exc}); stopping for this tick")
            self.answer.send(Twist(), bundle["stamp"])
            return
        # cmd_vel last: it is this tick's answer, and a lockstep simulator steps once every robot answered
        if act.gripper:
            self._publish_side(self.grip, String(data=codec.encode("gripper_command", act.gripper)))
        if act.radio_tx is not None:
            m = UInt8MultiArray()
            m.data = bytes(act.radio_tx)
            self._publish_side(self.tx, m)
        for ev in act.events:
            self.events.publish(String(data=codec.encode("experiment_event", ev)))
        tw = Twist()
        tw.linear.x, tw.angular.z = float(act.v), float(act.w)
        self.answer.send(tw, bundle["stamp"])


def make_forage_nodes(args, **kw):
    from msgs_json.arena import load_config
    arena = load_config(getattr(args, "config", None) or None)
    _, learner_rng = robot_streams(args.seed, args.id)
    learner = ForageLearnerNode(args.id, args.learner, rng=learner_rng, checkpoint=args.checkpoint,
                                force_fresh=getattr(args, "force_fresh", False), **kw)
    behaviour = ForageBehaviourNode(args.id, learner.policy, seed=args.seed, arena=arena, **kw)
    return [behaviour, learner]
