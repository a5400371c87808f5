"""The simulator node: the hardware drivers of N simulated R2 robots, the radio, the IR instructor channel and /clock.

A thin wrapper: all physics, sensing and channels live in :mod:`sim_bridge.world`
(no ROS there); this node converts messages (:mod:`sim_bridge.conversions`) and
paces the world against wall time or runs it in lockstep with the robots.

Loop (one control tick = ``world.control_dt`` of simulated time, 0.1 s by default):
1. handle at most a bounded number of queued callbacks (commands, gripper, radio,
   instructor), so a flood can never stall the physics (DDS keeps the newest, KEEP_LAST);
2. in lockstep, wait until every present robot has answered the previous tick's
   sensors with a cmd_vel (a TwistStamped stamped with that tick: other stamps are stale,
   second answers duplicates, both counted and dropped), or ``lockstep_timeout_s`` of wall
   time (counted; that robot is then not waited for until it answers the current tick or, late,
   the one before: any other stale stamp, however many, is only counted);
3. step the world one tick; publish sensors, fixes, radio/IR deliveries, ground truth;
   /clock at most ``clock_rate_hz`` per wall second; /sim/world, /sim/day_phase and
   /diagnostics at their rates;
4. free-running: sleep (spinning) until the wall time that ``rtf`` gives the next tick.
A run with a duration ends with the tick that reaches it; in lockstep, once that tick has been answered too.
"""
from __future__ import annotations

import json
import logging
import math
import os
import sys
import time
from collections import defaultdict


import rclpy
from rclpy.node import Node
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import BatteryState, LaserScan
from std_msgs.msg import Float32, Float32MultiArray, Header, Int8, String, UInt8, UInt32, UInt8MultiArray
from visualization_msgs.msg import MarkerArray

from msgs_json import codec, qos, topics
from msgs_json.codec import PayloadError
from msgs_json.conversions import base_frame
from msgs_json.drops import GapCounter
from msgs_json.params import Param, ParameterError, declare_params
from msgs_json.paths import file_problem
from msgs_json.publisher_gid import participant, want_publisher_gid
from msgs_json.rosutil import quiet_events
from msgs_json import conversions as shared_conv
from sim_bridge import conversions as conv
from msgs_json.throttle import PerCause
from msgs_json.voice import OneVoice

PARAMETERS = {
    # the README's parameter table is generated from this; live ones may change while the simulator runs
    # (`ros2 param set /sim rtf 5`), the others are read-only
    "robots": Param(4, "number of robots, ids 1..N", min=1, max=15),
    "config": Param("", "arena config JSON file ('' = the default arena)"),
    "seed": Param(0, "master seed of every random stream", min=0),
    "rtf": Param(1.0, "real-time factor to pace at (in lockstep: at most); 0 = as fast as possible", min=0.0,
                 max=1000.0, live=True),
    "lockstep": Param(False, "advance a tick only when every robot answered the previous sensors"),
    "lockstep_instructor": Param(False, "in lockstep, also wait at every tick that publishes ground truth for the "
                                 "instructor's answer on /instructor/tick, so its IR and reinforcement are taken at "
                                 "a fixed tick"),
    "lockstep_timeout_s": Param(1.0, "wall seconds to wait for a robot's answer before going on without it",
                                min=0.01, max=600.0, live=True),
    "lockstep_resend_s": Param(0.25, "in lockstep, wall seconds between repeats of a tick's sensor bundle and "
                               "position fix to a robot that has not answered it yet (best-effort, so lost on the way "
                               "under load; a robot answers a repeat once and takes a fix once); 0 = never", min=0.0,
                               max=600.0, live=True),
    "startup_timeout_s": Param(30.0, "wall seconds to wait for every robot's cmd_vel publisher before starting",
                               min=0.0, max=3600.0),
    "startup_subscribers": Param("", "comma-separated topics that must have a subscriber before the first tick "
                                 "(e.g. a monitor's /sim/world), within startup_timeout_s"),
    "watchdog_timeout_s": Param(0.5, "simulated seconds without cmd_vel after which a robot is stopped",
                                min=0.05, max=3600.0, live=True),
    "clock_rate_hz": Param(100.0, "maximum /clock publish rate, per wall second (at most 100, as ROS asks of /clock)",
                           min=0.1, max=100.0, live=True),
    "world_rate_hz": Param(2.0, "/sim/world snapshot (and arena marker) rate, per simulated second", min=0.01,
                           max=100.0, live=True),
    "mirror_rate_hz": Param(10.0, "rate of the standard sensor mirrors (ir/scan, battery, motor_current, "
                            "gripper/force), per simulated second; each only while it has a subscriber",
                            min=0.01, max=100.0, live=True),
    "ground_truth_rate_hz": Param(10.0, "ground_truth and /tf rate, per simulated second", min=0.01, max=100.0,
                                  live=True),
    "answer_timeout_s": Param(5.0, "simulated seconds without cmd_vel after which /diagnostics reports a robot as "
                              "not answering (ERROR)", min=0.1, max=3600.0, live=True),
    "diagnostics_period_s": Param(1.0, "/diagnostics period, wall seconds", min=0.05, max=3600.0, live=True),
    "max_callbacks_per_tick": Param(0, "callbacks handled per tick before stepping (0 = 4 per robot + 8)",
                                    min=0, max=100000),
    "duration_s": Param(0.0, "stop after this much simulated time (0 = run until stopped)", min=0.0),
    "summary_file": Param("", "write a JSON summary (sim/wall seconds, rtf, counters) here on exit ('' = none)",
                          live=True),
}


# per robot input, the /diagnostics key counting messages its subscription queue dropped (sequence gaps)
_QUEUE_DROPS = {"cmd_vel": "cmd_vel_queue_drops", "gripper command": "gripper_queue_drops",
                "radio packet": "radio_tx_queue_drops"}

# (publisher key, type, per-robot topic) of the standard mirrors of the sensor bundle
MIRRORS = (("scan", LaserScan, topics.IR_SCAN), ("battery", BatteryState, topics.BATTERY),
           ("current", Float32MultiArray, topics.MOTOR_CURRENT), ("force", Float32MultiArray, topics.GRIPPER_FORCE))


def delivery_manifest(tick, r: int) -> dict[str, int]:
    """What ``publish_deliveries`` sends robot ``r`` with ``tick`` (the bundle's ``deliveries``): DDS orders no
    messages across topics, so a robot that answers a bundle before they have come would take them a tick late."""
    return {"position": int(r in tick.positions), "radio": len(tick.radio_rx.get(r, ())),
            "ir": len(tick.ir_rx.get(r, ())), "reinforcement": len(tick.reinforcement.get(r, ()))}


def robot_level(silent_s: float, answer_timeout_s: float, watchdog_stopped: bool, new_lockstep_timeouts: int,
                absent: bool) -> tuple[bytes, str]:
    """A robot's /diagnostics level and message: ERROR when it stopped answering (no cmd_vel for
    ``answer_timeout_s``), WARN while the watchdog holds it or after a lockstep timeout since the
    last report, else OK."""
    if silent_s > answer_timeout_s:
        return DiagnosticStatus.ERROR, f"not answering: no cmd_vel for {silent_s:.1f} s"
    if new_lockstep_timeouts or absent:
        return DiagnosticStatus.WARN, f"lockstep timeout ({new_lockstep_timeouts} since the last report)"
    if watchdog_stopped:
        return DiagnosticStatus.WARN, "stopped by the watchdog (no recent cmd_vel)"
    return DiagnosticStatus.OK, "ok"


LISTENERS_PERIOD_S = 0.5

# cmd_vel that is taken but not as a ROS user would mean it: counted (these /diagnostics keys) and warned about
FUTURE_STAMP_TOLERANCE_S = 1.0  # free-running: a stamp further ahead of the simulated time than this is counted
CMD_VEL_ODDITIES = ("cmd_vel_wrong_frame", "cmd_vel_future_stamp", "cmd_vel_ignored_axes")


def cmd_vel_oddities(r: int, msg, now: float, lockstep: bool) -> list[tuple[str, str]]:
    """(cause, detail) for each way a taken cmd_vel of robot ``r`` is not what it claims to be (no ROS).

    - ``header.frame_id`` other than the robot's body frame (``robot_<r>/base_link``, or ``base_link`` or ``''``
      as nav2 and teleop tools send it): it is still taken as a body-frame velocity;
    - free-running, a stamp more than FUTURE_STAMP_TOLERANCE_S ahead of the simulated time (a wall-clock stamp,
      from a publisher without use_sim_time); in lockstep a stamp other than the tick's is a stale answer anyway;
    - a non-zero ``linear.y``, ``linear.z``, ``angular.x`` or ``angular.y``: a differential-drive base cannot
      do them and ignores them (only ``linear.x`` and ``angular.z`` are used).
    """
    out = []
    frame = msg.header.frame_id
    if frame not in ("", "base_link", base_frame(r)):
        out.append(("cmd_vel_wrong_frame", f"cmd_vel frame_id {frame[:80]!r} is not {base_frame(r)!r} (nor "
                    "'base_link' or ''); taken as the robot's body frame anyway"))
    if not lockstep:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if t > now + FUTURE_STAMP_TOLERANCE_S:
            out.append(("cmd_vel_future_stamp", f"cmd_vel stamped {t:.3f} s, ahead of the simulated time {now:.3f} s "
                        "(a wall-clock stamp? is its publisher on use_sim_time?); taken anyway"))
    tw = msg.twist
    extra = {k: v for k, v in (("linear.y", tw.linear.y), ("linear.z", tw.linear.z), ("angular.x", tw.angular.x),
                               ("angular.y", tw.angular.y)) if v != 0.0}
    if extra:
        out.append(("cmd_vel_ignored_axes", f"cmd_vel with {', '.join(f'{k}={v:g}' for k, v in extra.items())}: a "
                    "differential-drive base ignores them (only linear.x and angular.z are used)"))
    return out


def write_summary(path: str, summary: dict, logger=None) -> bool:
    """Write the JSON summary to ``path``, making missing folders (as the checkpoints do). On an OSError: one
    line naming the file and the error, and the summary on stderr instead, so that it is not lost."""
    try:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "w") as f:
            json.dump(summary, f, indent=1)
        return True
    except OSError as exc:
        line = f"cannot write the summary to {path} ({exc}); here it is on stderr instead"
        if logger is not None:
            logger.error(line)
        else:  # after Ctrl-C the context is down: the logger would print an rcl error about /rosout as well
            print(f"[ERROR] [sim]: {line}", file=sys.stderr, flush=True)
        print(json.dumps(summary, indent=1), file=sys.stderr, flush=True)
        return False


SIM_TIME_REFUSED = "the simulator publishes /clock and runs on wall time; it cannot follow /clock itself"


class WorldLogBridge(logging.Handler):
    """The headless world's Python warnings (``sim_bridge.world``, throttled there) through the node's rclpy
    logger, so that they carry its name and reach /rosout and rqt_console like every other line of the node."""

    _open: list = []  # the bridges alive in this process; the logger's own propagate flag while none is

    def __init__(self, rcl_logger):
        super().__init__()
        self.rcl = rcl_logger
        self.log = logging.getLogger("sim_bridge.world")
        if not WorldLogBridge._open:
            WorldLogBridge._propagate = self.log.propagate
        WorldLogBridge._open.append(self)
        self.log.addHandler(self)
        self.log.propagate = False  # (else Python's last-resort handler prints them a second time)

    def emit(self, record) -> None:
        try:
            msg = record.getMessage()
        except Exception:  # noqa: BLE001 - a bad format string must not stop the simulator
            msg = str(record.msg)
        if record.levelno >= logging.ERROR:
            self.rcl.error(msg)
        elif record.levelno >= logging.WARNING:
            self.rcl.warn(msg)
        else:
            self.rcl.info(msg)

    def close(self) -> None:
        """Detach; the last bridge gives the logger back its propagate flag (other handlers, such as pytest's
        capture, may still be attached: they do not decide it)."""
        self.log.removeHandler(self)
        if self in WorldLogBridge._open:
            WorldLogBridge._open.remove(self)
            if not WorldLogBridge._open:
                self.log.propagate = WorldLogBridge._propagate
        super().close()


class SimNode(Node):
    def __init__(self, **kwargs):
        super().__init__("sim", **kwargs)
        p = declare_params(self, PARAMETERS, on_change=self.on_parameter_change)
        self.p = p
        problem = file_problem(p["summary_file"])
        if problem:
            raise ParameterError(f"parameter summary_file: {problem}")
        if self.get_parameter("use_sim_time").value:
            raise ParameterError(f"parameter use_sim_time: {SIM_TIME_REFUSED}")
        self.add_on_set_parameters_callback(self._check_set)
        self._pace_anchor = None  # (wall, sim) that pacing at rtf counts from; reset when rtf changes
        from sim_bridge.world import World
        from msgs_json.arena import ConfigError, graph_robot_count_problem
        problem = graph_robot_count_problem(int(p["robots"]), p["config"] or None)
        if problem:
            raise ConfigError(problem)
        world = World(config=p["config"] or None, n_robots=int(p["robots"]), seed=int(p["seed"]))
        self.world = world
        self.ids = list(world.robot_ids)
        self.counts: dict[int, dict[str, int]] = {r: defaultdict(int) for r in self.ids}
        self.last_cmd_t = {r: 0.0 for r in self.ids}
        self.answered = {r: False for r in self.ids}
        self.lockstep = bool(p["lockstep"])
        self.tick_stamp = None  # (sec, nanosec) of the last tick published: the stamp its answers carry
        self.prev_tick_stamp = None  # the tick before it: a late answer to it brings an absent robot back
        self.handshake_stamp = None  # the tick the start-up handshake repeats
        self.stale_since_answer = {r: 0 for r in self.ids}
        self._bundle_msg: dict[int, String] = {}  # each robot's last bundle as published (the lockstep resend)
        self._fix_msg: dict[int, PoseWithCovarianceStamped] = {}  # the last tick's fixes, for the resend and handshake
        self.resent_stamp: dict[int, tuple | None] = {r: None for r in self.ids}  # the tick last resent to a robot
        self.absent: set[int] = set()  # not answering in lockstep: not waited for until they answer
        # the lockstep instructor (lockstep_instructor): due at a tick that published ground truth, answered once
        self.instructor_lockstep = self.lockstep and bool(p["lockstep_instructor"])
        self.instructor_due = self.instructor_answered = self.instructor_absent = False
        self.instructor_done = False  # the lockstep instructor said its run is over (instructor/done)
        self._last_truths: list = []  # the last ground truth published: the handshake repeats it for the instructor
        self.watchdog_stopped: set[int] = set()
        self._noted = PerCause(1.0)  # _note's warnings: at most once a second per cause
        self._reported_timeouts = {r: 0 for r in self.ids}  # lockstep timeouts up to the last /diagnostics
        self.pub: dict[tuple[int, str], object] = {}
        self._events = quiet_events()
        self.voices = OneVoice()
        self.gaps = GapCounter()  # messages the robots' command queues dropped
        # each robot's cmd_vel is subscribed to after its other commands (and /instructor/tick after the IR and
        # reinforcement): DDS announces a participant's readers to the others in the order they were made, reliably
        # and in order, so an answer that reached this node (the start-up handshake waits for one from everyone)
        # proves the sender's gripper and radio publishers have matched this node's readers. A first side
        # command sent before that match would otherwise be lost, whatever the publisher waits for.
        for r in self.ids:
            ns = topics.robot_ns(r)
            self._robot_sub(UInt8MultiArray, f"{ns}/{topics.RADIO_TX}", lambda m, i, r=r: self.on_radio(r, m, i))
            self._robot_sub(String, f"{ns}/{topics.GRIPPER_COMMAND}", lambda m, i, r=r: self.on_gripper(r, m, i))
            self._robot_sub(TwistStamped, f"{ns}/{topics.CMD_VEL}", lambda m, i, r=r: self.on_cmd_vel(r, m, i))
            self.pub[r, "sensors"] = self._pub(String, f"{ns}/{topics.SENSORS}", qos.SENSOR_PUBLISH)
            self.pub[r, "position"] = self._pub(PoseWithCovarianceStamped, f"{ns}/{topics.POSITION}",
                                                qos.SENSOR_PUBLISH)
            self.pub[r, "truth"] = self._pub(Odometry, f"{ns}/{topics.GROUND_TRUTH}", qos.SENSOR_PUBLISH)
            for key, cls, name in MIRRORS:
                self.pub[r, key] = self._pub(cls, f"{ns}/{name}", qos.SENSOR_PUBLISH)
            self.pub[r, "radio"] = self._pub(UInt8MultiArray, f"{ns}/{topics.RADIO_RX}", qos.EVENT)
            self.pub[r, "ir"] = self._pub(UInt8, f"{ns}/{topics.IR_RX}", qos.EVENT)
            self.pub[r, "reinf"] = self._pub(Int8, f"{ns}/{topics.REINFORCEMENT}", qos.EVENT)
        self._sub(UInt8, topics.INSTRUCTOR_IR, self.on_instructor_ir, qos.COMMAND)
        self._sub(Int8, topics.INSTRUCTOR_REINFORCEMENT, self.on_instructor_reinf, qos.COMMAND)
        if self.instructor_lockstep:
            self._sub(Header, topics.INSTRUCTOR_TICK, self.on_instructor_tick, qos.COMMAND)
        self.clock_pub = self._pub(Clock, topics.CLOCK, qos.CLOCK)
        self.world_pub = self._pub(String, topics.WORLD, qos.LATCHED)
        self.markers_pub = self._pub(MarkerArray, topics.MARKERS, qos.LATCHED)
        self.tf_pub = self._tf_publisher()
        self.day_pub = self._pub(Float32, topics.DAY_PHASE, qos.LATCHED)
        self.diag_pub = self._pub(DiagnosticArray, topics.DIAGNOSTICS, qos.EVENT)
        self._publish_epoch()
        self.global_counts: dict[str, int] = defaultdict(int)
        self.handled = 0  # callbacks run: lets drain() stop as soon as nothing is ready
        self.ticks = 0
        self.wall0 = None
        self.sim0 = world.time
        self._last_clock_wall = -1.0
        self._last_tick = None
        self._last_diag_wall = 0.0
        self._next_world_t = world.time
        self._next_mirror_t = world.time
        self._listened: dict = {}  # publisher key -> has subscribers, refreshed every LISTENERS_PERIOD_S wall
        self._listened_wall = -1.0
        self._next_truth_t = world.time
        self._next_day_t = world.time
        self.clock_pub.publish(conv.clock(world.time))
        # last, so that a refused start (which never reaches destroy_node) leaves no bridge behind
        self._world_log = WorldLogBridge(self.get_logger())  # the world's warnings reach /rosout as the node's
        self.get_logger().info(
            f"simulating {len(self.ids)} robots, seed {p['seed']}, "
            + ("lockstep" if p["lockstep"] else ("rtf max" if p["rtf"] <= 0 else f"rtf {p['rtf']:g}")))

    def _publish_epoch(self) -> None:
        """A new id each time a simulator starts (latched): robots take a change as a new epoch, even when the
        new clock did not visibly jump. Random, not from the seed: it must differ between two runs of one seed
        (and it never reaches the physics)."""
        self.epoch = int.from_bytes(os.urandom(4), "big")
        self.epoch_pub = self._pub(UInt32, topics.SIM_EPOCH, qos.LATCHED)
        self.epoch_pub.publish(UInt32(data=self.epoch))

    def _tf_publisher(self):
        """/tf (map -> robot_<id>/base_link), if tf2_msgs is installed (scripts/build_tf2_msgs builds it)."""
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.get_logger().warn("tf2_msgs is not installed: no /tf (run scripts/build_tf2_msgs)")
            return None
        return self._pub(TFMessage, topics.TF, qos.TF)

    def _pub(self, cls, name, profile):
        return self.create_publisher(cls, name, profile, event_callbacks=self._events[0])

    def _sub(self, cls, name, cb, profile):
        return self.create_subscription(cls, name, cb, profile, event_callbacks=self._events[1])

    def _robot_sub(self, cls, name, cb):
        """A robot's command input: its callback gets the sender (see _one_voice)."""
        return want_publisher_gid(self._sub(cls, name, cb, qos.COMMAND))

    def _one_voice(self, r: int, what: str, info) -> bool:
        """Whether this message comes from robot r's voice (the first process to speak for it); else counted."""
        sender = participant(info)
        verdict = self.voices.admit(r, sender, self.world.time)
        if verdict == "foreign":
            self._reject(r, "foreign_publisher", f"{what} from a second process (participant {sender.hex()}) refused: "
                         f"robot_{r} already has a voice")
            return False
        if verdict == "takeover":
            self.get_logger().warn(f"robot_{r}: its voice fell silent; now taking its commands from participant "
                                   f"{sender.hex()}")
        gap = self.gaps.see((r, what), (info or {}).get("publication_sequence_number"), sender)
        if gap:
            self.counts[r][_QUEUE_DROPS[what]] += gap
        return True

    def _check_set(self, params):
        """Refuses, with the reason, a summary_file that could not be written (``ros2 param set /sim summary_file``)
        and use_sim_time true (the simulator owns /clock)."""
        from rcl_interfaces.msg import SetParametersResult
        for prm in params:
            if prm.name == "summary_file" and isinstance(prm.value, str):
                problem = file_problem(prm.value)
                if problem:
                    return SetParametersResult(successful=False, reason=f"parameter summary_file: {problem}")
            if prm.name == "use_sim_time" and prm.value is True:
                return SetParametersResult(successful=False, reason=f"parameter use_sim_time: {SIM_TIME_REFUSED}")
        return SetParametersResult(successful=True)

    def destroy_node(self):
        self._world_log.close()
        return super().destroy_node()

    def _note(self, r: int, cause: str, detail: str) -> None:
        """A taken command that is odd (CMD_VEL_ODDITIES): counted, and warned about at most once a second for
        each cause (one flood does not hide another cause)."""
        self.counts[r][cause] += 1
        if self._noted.ready(cause):
            self.get_logger().warn(f"robot_{r}: {cause}: {detail} ({self.counts[r][cause]} so far)")

    def _reject(self, r: int | None, cause: str, detail: str):
        if r is None:
            self.global_counts[cause] += 1
        else:
            self.counts[r][cause] += 1
        who = "instructor" if r is None else f"robot_{r}"
        self.get_logger().warn(f"{who}: {cause}: {detail}", throttle_duration_sec=1.0)

    def on_cmd_vel(self, r: int, msg: TwistStamped, info=None):
        self.handled += 1
        if not self._one_voice(r, "cmd_vel", info):
            return  # never a lockstep answer
        if self.lockstep:  # an answer counts for the tick its stamp names, once
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            # counted, not logged (a robot that is late is logged by its lockstep timeout); an answer to one more
            # of the handshake's repeats, or of a resend (lockstep_resend_s), than was needed is expected and not
            # counted
            repeat = key == self.handshake_stamp or key == self.resent_stamp[r]
            if key != self.tick_stamp:
                if key == self.prev_tick_stamp:
                    self.absent.discard(r)  # a late robot is waited for again from the next tick
                # any other stamp (a stale flood, stamped 0, for a robot with no process) never re-arms the wait:
                # each one would cost the world a lockstep_timeout_s
                if not repeat:
                    self.counts[r]["stale_answers"] += 1
                    self.stale_since_answer[r] += 1
                return
            if self.answered[r]:
                if not repeat:
                    self.counts[r]["duplicate_answers"] += 1
                return
        for cause, detail in cmd_vel_oddities(r, msg, self.world.time, self.lockstep):
            self._note(r, cause, detail)
        v, w = conv.twist_to_cmd(msg.twist)
        self.last_cmd_t[r] = self.world.time
        self.counts[r]["cmd_vel_received"] += 1
        self.stale_since_answer[r] = 0
        self.answered[r] = True
        self.absent.discard(r)
        if not (math.isfinite(v) and math.isfinite(w)):
            self.world.set_cmd_vel(r, 0.0, 0.0)
            self._reject(r, "rejected_cmd_vel", f"non-finite cmd_vel ({v}, {w}); robot stopped")
            return
        if not self.world.set_cmd_vel(r, v, w):
            self._reject(r, "rejected_cmd_vel", f"cmd_vel ({v}, {w}) rejected")

    def on_gripper(self, r: int, msg: String, info=None):
        self.handled += 1
        if not self._one_voice(r, "gripper command", info):
            return
        try:
            cmd = codec.decode("gripper_command", msg.data, topic=f"{topics.robot_ns(r)}/{topics.GRIPPER_COMMAND}")
        except PayloadError as exc:
            self._reject(r, "rejected_gripper", str(exc))
            return
        if not self.world.set_gripper(r, cmd):
            self._reject(r, "rejected_gripper", f"gripper command {cmd} rejected")

    def on_radio(self, r: int, msg: UInt8MultiArray, info=None):
        self.handled += 1
        if not self._one_voice(r, "radio packet", info):
            return
        data = shared_conv.packet_bytes(msg)
        # a packet can still land a control tick late (DDS orders no messages across topics, and a robot waits for
        # its acknowledgement only so long): tolerated, the rate is not
        if not self.world.radio_send(r, data, late_tolerance_s=self.world.control_dt):
            self._reject(r, "radio_dropped", f"{len(data)}-byte packet dropped (size, rate or range rules)")

    def on_instructor_ir(self, msg: UInt8):
        self.handled += 1
        if not self.world.instructor_ir(int(msg.data)):
            self._reject(None, "ir_rate_limited", f"IR code {msg.data} over the instructor channel's rate")

    def on_instructor_reinf(self, msg: Int8):
        self.handled += 1
        if not self.world.instructor_reinforcement(int(msg.data)):
            self._reject(None, "reinforcement_rate_limited", f"reinforcement {msg.data} over the channel's rate")

    def on_instructor_tick(self, msg: Header):
        """The lockstep instructor's answer: it has handled the ground truth of the tick its stamp names (and sent,
        acknowledged, whatever it decided there). An answer to another tick is counted; it brings an instructor that
        was given up on back."""
        self.handled += 1
        if msg.frame_id == "instructor/done":  # its run is over: not waited for again
            self.instructor_lockstep = self.instructor_due = False
            self.instructor_done = True
            self.get_logger().info("the instructor is done: no longer waited for")
            return
        self.instructor_absent = False
        key = (msg.stamp.sec, msg.stamp.nanosec)
        if key != self.tick_stamp or not self.instructor_due:
            if key != self.handshake_stamp:  # (an answer to one more of the handshake's repeats than it needed is
                self.global_counts["instructor_stale_answers"] += 1  # expected, not stale)
            return
        self.instructor_answered = True

    def instructor_pending(self) -> bool:
        """Whether the lockstep instructor owes an answer to this tick (it may have been given up on: absent)."""
        return self.instructor_due and not self.instructor_answered

    # ---- the loop ------------------------------------------------------------------------------------
    def wait_for_robots(self, executor) -> None:
        deadline = time.monotonic() + float(self.p["startup_timeout_s"])
        extra = [t.strip() for t in str(self.p["startup_subscribers"]).split(",") if t.strip()]
        missing = self.ids
        next_clock = 0.0
        self.get_logger().info(f"waiting up to {self.p['startup_timeout_s']:g} s for robots {list(self.ids)}"
                               + (f" and subscribers of {extra}" if extra else "")
                               + " (each robot: a cmd_vel publisher and a sensors subscriber)")
        while missing and time.monotonic() < deadline and rclpy.ok(context=self.context):
            if time.monotonic() >= next_clock:  # late joiners with use_sim_time get a time meanwhile
                self.clock_pub.publish(conv.clock(self.world.time))
                next_clock = time.monotonic() + 1.0
            executor.spin_once(timeout_sec=0.05)
            missing = [r for r in self.ids
                       if self.count_publishers(f"{topics.robot_ns(r)}/{topics.CMD_VEL}") == 0
                       or self.count_subscribers(f"{topics.robot_ns(r)}/{topics.SENSORS}") == 0]
            missing += [t for t in extra if self.count_subscribers(t) == 0]
        if missing:
            self.get_logger().warn(f"starting without {missing} (no cmd_vel publisher and sensors subscriber, or no "
                                   f"subscriber) after {self.p['startup_timeout_s']} s")
        else:
            self.get_logger().info("every robot is up: starting")

    def on_parameter_change(self, name: str, value) -> None:
        if name == "rtf":
            self._pace_anchor = (time.monotonic(), self.world.time)  # pace on from here at the new factor
        self.get_logger().info(f"parameter {name} set to {value!r}")

    def run(self, executor) -> None:
        lockstep = self.lockstep
        budget = int(self.p["max_callbacks_per_tick"]) or 4 * len(self.ids) + 8
        duration = float(self.p["duration_s"])
        if lockstep or float(self.p["startup_timeout_s"]) > 0:
            self.wait_for_robots(executor)
        sim_start = self.world.time
        if lockstep:
            self.step()
            self.handshake(executor)
        self.wall0 = time.monotonic()
        self._pace_anchor = (self.wall0, sim_start)
        while rclpy.ok(context=self.context):
            self.drain(executor, budget)
            if lockstep:
                self._wait_lockstep(executor, budget)
            self.step()
            if duration and self.world.time - sim_start >= duration - 1e-9:
                if lockstep:  # the last tick is answered too: every robot answers every tick, the counts say so
                    self._wait_lockstep(executor, budget)
                self.get_logger().info(f"duration {duration:g} s reached")
                break
            rtf = float(self.p["rtf"])  # live: `ros2 param set /sim rtf 5`
            if rtf > 0:  # paced; in lockstep too, as an upper bound
                wall_a, sim_a = self._pace_anchor
                due = wall_a + (self.world.time - sim_a) / rtf
                while rclpy.ok(context=self.context):
                    left = due - time.monotonic()
                    if left <= 0:
                        break
                    executor.spin_once(timeout_sec=min(left, 0.05))

    def drain(self, executor, budget: int) -> None:
        """Run ready callbacks until none is left, or ``budget`` of them (the rest wait for the next tick)."""
        for _ in range(budget):
            before = self.handled
            executor.spin_once(timeout_sec=0)
            if self.handled == before:
                return

    def _wait_lockstep(self, executor, budget: int) -> None:
        """Wait for every present robot's answer to the last tick, then take what the robots sent with it."""
        now = time.monotonic()
        deadline = now + float(self.p["lockstep_timeout_s"])
        every = float(self.p["lockstep_resend_s"])
        resend = now + every if every > 0 else math.inf
        while rclpy.ok(context=self.context):
            waiting, instructor = self._owed()
            if not waiting and not instructor:
                break
            if waiting and time.monotonic() >= resend:
                # a robot that has not answered may never have had its bundle (sensors are consumed best-effort):
                # the same bundle again, which it answers once (a repeat of one it holds or has answered is not
                # stepped again), and a second answer is not counted
                for r in waiting:
                    if r in self._bundle_msg:
                        self._republish_fix(r)  # the fix the bundle names is best-effort too
                        self.pub[r, "sensors"].publish(self._bundle_msg[r])
                        self.resent_stamp[r] = self.tick_stamp
                        self.counts[r]["sensors_resent"] += 1
                resend = time.monotonic() + every
            if time.monotonic() > deadline:
                # first take every answer that has come meanwhile (a simulator that was itself held off the CPU past
                # its deadline would otherwise count robots that answered in time)
                self.drain(executor, budget)
                waiting, instructor = self._owed()
                if instructor:
                    self.instructor_absent = True  # not waited for again until it answers
                    self._reject(None, "instructor_lockstep_timeouts", "no answer on /instructor/tick to the last "
                                 "ground truth; going on without it")
                for r in waiting:
                    self.absent.add(r)
                    stale = self.stale_since_answer[r]
                    self._reject(r, "lockstep_timeouts", "no answer to the previous sensors; going on without it"
                                 + (f" ({stale} stale answers since its last one: is its cmd_vel stamped with the "
                                    "sensor bundle's stamp?)" if stale > 1 else ""))
                break
            executor.spin_once(timeout_sec=0.01)
        self.drain(executor, budget)  # what the robots sent with their answers

    def _owed(self) -> tuple[list[int], bool]:
        """The present robots that have not answered the last tick, and whether the instructor owes its answer."""
        return ([r for r in self.ids if not self.answered[r] and r not in self.absent],
                self.instructor_pending() and not self.instructor_absent)

    def step(self) -> None:
        w = self.world
        # watchdog: a base driver stops a robot whose commands went silent
        for r in self.ids:
            if w.time - self.last_cmd_t[r] > float(self.p["watchdog_timeout_s"]):
                if r not in self.watchdog_stopped:
                    self.watchdog_stopped.add(r)
                    self.counts[r]["watchdog_stops"] += 1
                    self.get_logger().warn(f"robot_{r}: no cmd_vel for {self.p['watchdog_timeout_s']} s; stopped",
                                           throttle_duration_sec=1.0)
                w.set_cmd_vel(r, 0.0, 0.0)
            else:
                self.watchdog_stopped.discard(r)
        tick = w.step()
        self.ticks += 1
        self.publish_tick(tick)

    def publish_tick(self, tick, periodic: bool = True) -> None:
        """Publish one tick: deliveries, then sensors, then the rate-limited topics.

        Deliveries (fixes, radio, IR, reinforcement) go out before the sensor bundles, and the
        robots subscribe to their sensors last, so a robot takes this tick's deliveries with this
        tick's bundle (the lockstep graph then gives the same run for the same seed).
        ``periodic=False`` (the start-up handshake) republishes the sensors only.
        """
        t = tick.time
        st = conv.stamp(t)
        if (st.sec, st.nanosec) != self.tick_stamp:  # (the handshake republishes the same tick)
            self.prev_tick_stamp = self.tick_stamp
        self.tick_stamp = (st.sec, st.nanosec)
        wall = time.monotonic()
        if wall - self._last_clock_wall >= 1.0 / float(self.p["clock_rate_hz"]):
            self.clock_pub.publish(conv.clock(t))
            self._last_clock_wall = wall
        for r in self.ids:
            self.answered[r] = False
        if periodic:
            self.instructor_due = self.instructor_answered = False
            self.publish_deliveries(tick)
            for r, bundle in tick.sensors.items():  # the handshake's repeats keep the first tick's manifest
                bundle["deliveries"] = delivery_manifest(tick, r)
        for r, bundle in tick.sensors.items():
            msg = String(data=codec.encode("sensors", bundle, validate_payload=False))
            self._bundle_msg[r] = msg
            if not periodic:  # the handshake's repeat: the fix its manifest names may have been lost to discovery
                self._republish_fix(r)
            self.pub[r, "sensors"].publish(msg)
        if periodic:
            self.publish_mirrors(tick)
            self.publish_periodic(t, wall)
            self._last_tick = tick

    def _republish_fix(self, r: int) -> None:
        """The last tick's fix for robot ``r`` again, if it had one (a robot ignores a copy of the fix it took last,
        counted as ``position_repeats`` in its /diagnostics)."""
        if r in self._fix_msg:
            self.pub[r, "position"].publish(self._fix_msg[r])

    def publish_deliveries(self, tick) -> None:
        t = tick.time
        self._fix_msg = {}
        for r, fix in tick.positions.items():
            self._fix_msg[r] = shared_conv.fix_to_pose(fix, t)
            self.pub[r, "position"].publish(self._fix_msg[r])
        for r, packets in tick.radio_rx.items():
            for _sender, data in packets:
                self.pub[r, "radio"].publish(shared_conv.packet_msg(data))
        for r, codes in tick.ir_rx.items():
            for c in codes:
                self.pub[r, "ir"].publish(UInt8(data=int(c)))
        for r, values in tick.reinforcement.items():
            for v in values:
                self.pub[r, "reinf"].publish(Int8(data=int(v)))

    def publish_mirrors(self, tick) -> None:
        """The standard-type mirrors of each bundle, at mirror_rate_hz, each only while subscribed."""
        t = tick.time
        if t + 1e-9 < self._next_mirror_t:
            return
        self._next_mirror_t += 1.0 / float(self.p["mirror_rate_hz"])
        if self._next_mirror_t <= t:  # the rate was raised live: go on from now
            self._next_mirror_t = t + 1.0 / float(self.p["mirror_rate_hz"])
        cfg = self.world.config
        for r, bundle in tick.sensors.items():
            for key, _cls, _name in MIRRORS:
                pub = self.pub[r, key]
                if not self.listened((r, key), pub):
                    continue
                if key == "scan":
                    pub.publish(conv.ir_scan(bundle, t, r, float(cfg["ir"]["max_range"])))
                elif key == "battery":
                    b = cfg["battery"]
                    pub.publish(conv.battery_state(bundle, t, r, float(b["full_voltage"]), float(b["empty_voltage"])))
                elif key == "current":
                    pub.publish(conv.motor_current(bundle))
                else:
                    pub.publish(conv.gripper_force(bundle))

    def listened(self, key, pub) -> bool:
        """Whether ``pub`` has subscribers, asked of DDS at most every LISTENERS_PERIOD_S of wall time
        (the optional outputs, mirrors, markers and /tf, are built only for someone)."""
        wall = time.monotonic()
        if wall - self._listened_wall >= LISTENERS_PERIOD_S:
            self._listened.clear()
            self._listened_wall = wall
        if key not in self._listened:
            self._listened[key] = pub.get_subscription_count() > 0
        return self._listened[key]

    def publish_markers(self, snap: dict) -> None:
        if not self.listened("markers", self.markers_pub):  # latched: a late joiner gets the next one
            return
        c = self.world.config
        self.markers_pub.publish(conv.arena_markers(
            snap, robot_radius=float(c["robot"]["radius"]), puck_radius=float(c["pucks"]["radius"]),
            wall=float(c["arena"].get("wall_thickness", 0.02)), finger_length=float(c["gripper"]["finger_length"])))

    def publish_periodic(self, t: float, wall: float) -> None:
        w = self.world
        if t + 1e-9 >= self._next_truth_t:
            self._next_truth_t += 1.0 / float(self.p["ground_truth_rate_hz"])
            truths = {r: w.ground_truth(r) for r in self.ids}
            self._last_truths = [(r, conv.truth_to_odom(truths[r], t, r)) for r in self.ids]
            for r, msg in self._last_truths:
                self.pub[r, "truth"].publish(msg)
            self.instructor_due = self.instructor_lockstep
            if self.tf_pub is not None and self.listened("tf", self.tf_pub):
                self.tf_pub.publish(conv.tf_message(truths, t))
        if t + 1e-9 >= self._next_world_t:
            self._next_world_t += 1.0 / float(self.p["world_rate_hz"])
            snap = w.snapshot()
            self.world_pub.publish(String(data=codec.encode("world_snapshot", snap, validate_payload=False)))
            self.publish_markers(snap)
        if t + 1e-9 >= self._next_day_t:
            self._next_day_t += 1.0
            self.day_pub.publish(Float32(data=float(w.day_phase)))
        if wall - self._last_diag_wall >= float(self.p["diagnostics_period_s"]):
            self._last_diag_wall = wall
            self.diag_pub.publish(self.diagnostics_msg())

    def handshake(self, executor) -> None:
        """Lockstep start: repeat the first tick's sensors until every robot has answered once, and its ground
        truth until the lockstep instructor has (when there is one). While the instructor has not, the sensors
        are repeated too: it answers only once it has heard the leader's cmd_vel (see InstructorNode._answer),
        and the leader sends one per bundle (an answer to a repeat after the first is dropped, not counted).

        A subscription can be discovered before its data path is matched, so the first
        bundles may be lost; without this they would count as lockstep timeouts.
        """
        t0 = time.monotonic()
        deadline = t0 + float(self.p["startup_timeout_s"])
        warned = False
        self.handshake_stamp = self.tick_stamp
        while rclpy.ok(context=self.context) and time.monotonic() < deadline:
            waiting = [r for r in self.ids if not self.answered[r]]
            if not waiting and not self.instructor_pending():
                return
            if not waiting and not warned and time.monotonic() - t0 > 5.0:
                warned = True
                self.get_logger().warn("lockstep_instructor: no answer on /instructor/tick yet (is the instructor "
                                       "running with --lockstep? it answers once it has heard robot_1's cmd_vel); "
                                       "waiting up to startup_timeout_s")
            if waiting or self.instructor_pending():
                self.publish_tick(self._last_tick, periodic=False)
                for r in self.ids:
                    if r not in waiting:
                        self.answered[r] = True
            if self.instructor_pending():
                for r, msg in self._last_truths:
                    self.pub[r, "truth"].publish(msg)
            end = time.monotonic() + 0.1
            while time.monotonic() < end and (not all(self.answered.values()) or self.instructor_pending()):
                executor.spin_once(timeout_sec=0.02)

    def real_time_factor(self) -> float:
        if self.wall0 is None:
            return 0.0
        span = time.monotonic() - self.wall0
        return (self.world.time - self.sim0) / span if span > 0 else 0.0

    def summary(self) -> dict:
        wall = time.monotonic() - self.wall0 if self.wall0 is not None else 0.0
        return {
            "robots": len(self.ids), "sim_seconds": round(self.world.time - self.sim0, 3),
            "wall_seconds": round(wall, 3), "real_time_factor": round(self.real_time_factor(), 3),
            "ticks": self.ticks, "lockstep": bool(self.p["lockstep"]), "seed": int(self.p["seed"]),
            "pucks_at_home": self.world.pucks_at_home(),
            "counts": {f"robot_{r}": dict(self.counts[r]) for r in self.ids},
            "instructor_counts": dict(self.global_counts), "instructor_done": self.instructor_done,
            "world_stats": {str(k): dict(v) for k, v in (getattr(self.world, "stats", {}) or {}).items()},
        }

    def diagnostics_msg(self) -> DiagnosticArray:
        stats = getattr(self.world, "stats", {}) or {}
        statuses = []
        for r in self.ids:
            vals = dict(self.counts[r])
            for k, v in (stats.get(r) or {}).items():
                vals[f"world_{k}"] = v
            for k in ("rejected_cmd_vel", "rejected_gripper", "radio_dropped", "foreign_publisher", "lockstep_timeouts",
                      "stale_answers", "duplicate_answers", "sensors_resent", "watchdog_stops", *_QUEUE_DROPS.values(),
                      *CMD_VEL_ODDITIES):
                vals.setdefault(k, 0)
            timeouts = self.counts[r].get("lockstep_timeouts", 0)
            level, message = robot_level(self.world.time - self.last_cmd_t[r], float(self.p["answer_timeout_s"]),
                                         r in self.watchdog_stopped, timeouts - self._reported_timeouts[r],
                                         r in self.absent)
            self._reported_timeouts[r] = timeouts
            statuses.append((f"sim: robot_{r}", level, message, vals, f"robot_{r}"))
        statuses.append(("sim: world", DiagnosticStatus.OK, "ok", {
            "real_time_factor": f"{self.real_time_factor():.2f}", "sim_time_s": f"{self.world.time:.2f}",
            "ticks": self.ticks, "day_phase": f"{self.world.day_phase:.3f}", "epoch": self.epoch,
            **self.global_counts,
        }))
        return shared_conv.diagnostics(self.world.time, statuses)


def run_sim(ros_args=None) -> int:
    """Entry point shared by ``socbots sim`` and ``ros2 run sim_bridge sim``: the one lifecycle
    (:func:`msgs_json.rosutil.spin_node`) around the simulator's own loop (:meth:`SimNode.run`)."""
    from msgs_json.arena import ConfigError
    from msgs_json.publisher_gid import GidExecutor  # hands the robots' command callbacks their sender
    from msgs_json.rosutil import spin_node

    def spin(session) -> None:
        node = session.nodes[0]
        raised = True
        try:
            node.run(session.executor)
            raised = False
        finally:
            # the logger publishes to /rosout, and prints an rcl error when the context is down. It is down after
            # Ctrl-C, and may be going down whenever the loop ended by an exception (an external shutdown from
            # another thread): then the lines are printed instead
            live = not raised and node.context.ok()
            stopped = f"stopped at t={node.world.time:.1f} s sim, rtf {node.real_time_factor():.2f}"
            if live:
                node.get_logger().info(stopped)
            else:
                print(f"[INFO] [{node.get_name()}]: {stopped}", file=sys.stderr, flush=True)
            if node.p["summary_file"]:  # never raises: a summary that cannot be written goes to stderr
                write_summary(node.p["summary_file"], node.summary(), node.get_logger() if live else None)

    # a bad parameter, more robots than the arena parks: one line, exit 2
    return spin_node(SimNode, ros_args, prog="sim", executor=GidExecutor, spin=spin, errors=(ConfigError,))


def cmd_sim(args) -> int:
    """Run the simulator from parsed options (``socbots sim``, ``ros2 run sim_bridge sim``)."""
    from msgs_json.arena import graph_robot_count_problem
    # --robots left out: the count comes from a params file or the default, and the sim node checks it
    problem = None if args.robots is None else graph_robot_count_problem(args.robots, args.config or None)
    if problem:
        print(f"socbots sim: {problem}", file=sys.stderr)
        return 2
    from sim_bridge.sim_args import sim_ros_args
    return run_sim(sim_ros_args(args) + list(getattr(args, "ros_args", []) or []))


def main(argv=None) -> int:
    """``ros2 run sim_bridge sim [--robots 8 ...] [--ros-args ...]``: the options of ``socbots sim``."""
    import argparse
    from msgs_json.rosenv import split_ros_args
    from sim_bridge.sim_args import add_arguments
    argv, ros_args = split_ros_args(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="sim", description="The SocBots simulator node (the same as `socbots sim`).")
    add_arguments(p)
    args = p.parse_args(argv)
    args.ros_args = ros_args
    return cmd_sim(args)


if __name__ == "__main__":
    raise SystemExit(main())
