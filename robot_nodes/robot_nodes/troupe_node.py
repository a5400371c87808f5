"""The troupe member's behaviour node: performs the learner's chosen action through cmd_vel.

It answers every sensor bundle once with a cmd_vel (so a lockstep simulator can go on; see
:mod:`robot_nodes.lockstep_answer`) from a
:class:`robot_nodes.troupe.MotionPlan`, which a ``troupe/action`` message (from the learner
node in the same process) starts at the time of the latest sensor bundle.
"""
from __future__ import annotations

import dataclasses

from rclpy.node import Node
from geometry_msgs.msg import Twist, TwistStamped
from std_msgs.msg import String, UInt8

from learner_nodes.troupe_learner_node import TroupeLearnerNode, parse_compose
from msgs_json import codec, qos, topics
from msgs_json.clock_guard import ClockGuard
from msgs_json.epoch import JumpDetector
from msgs_json.codec import PayloadError
from msgs_json.params import Param, declare_params
from robot_nodes.lockstep_answer import LockstepAnswer
from robot_nodes.troupe import MotionPlan

PARAMETERS = {
    "act_s": Param(2.0, "simulated seconds an action is performed (then undone for as long)", min=0.1, max=60.0),
    "compose": Param("", "compositional troupe 'D,S': the D x S (direction, speed band) motions of troupe_compose; "
                     "'' = the flat motions"),
}


class TroupeBehaviourNode(Node):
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
        self.stamp_jumps = JumpDetector()  # a restarted simulator: the motion under way is dropped
        self.cmd = self.create_publisher(TwistStamped, topics.CMD_VEL, qos.COMMAND)
        self.answer = LockstepAnswer(self.cmd, robot_id)  # each cmd_vel stamped with the tick it answers
        self.answer.watch_epoch(self)
        self.events = self.create_publisher(String, topics.BEHAVIOUR_EVENTS, qos.EVENT)
        self.create_subscription(String, topics.SENSORS, self.on_sensors, qos.SENSOR)
        self.create_subscription(UInt8, topics.TROUPE_ACTION, self.on_action, qos.COMMAND)

    def on_sensors(self, msg: String):
        tick = None  # a bundle that did not decode is answered with the last stamp (the simulator drops it)
        try:
            bundle = codec.decode("sensors", msg.data, topic=self.resolve_topic_name(topics.SENSORS))
        except PayloadError as exc:
            self.rejected += 1
            self.get_logger().warn(f"{exc}; going on with the last time", throttle_duration_sec=1.0)
        else:
            if self.answer.is_repeat(bundle["seq"], bundle["stamp"]):  # the same tick again (lockstep start-up)
                self.answer.repeat()
                return
            self.t = float(bundle["stamp"])
            tick = self.t
        if self.stamp_jumps.check(self.t):
            self.plan.action = None
            self.get_logger().warn(f"new epoch at t={self.t:.2f} s (sensor time jumped): the motion under way is "
                                   "dropped")
        v, w = self.plan.command(self.t)
        tw = Twist()
        tw.linear.x, tw.angular.z = v, w
        self.answer.send(tw, tick)

    def on_action(self, msg: UInt8):
        a = int(msg.data)
        if not 0 <= a < len(self.plan.motions):
            self.rejected += 1
            self.get_logger().warn(f"action {a} unknown; ignored", throttle_duration_sec=1.0)
            return
        self.plan.begin(a, self.t)
        ev = {"stamp": self.t, "robot": self.robot_id, "event": "action", "behaviour": self.plan.motions[a][0]}
        self.events.publish(String(data=codec.encode("experiment_event", ev)))


def make_troupe_nodes(args, **kw):
    # --size, --checkpoint and --force-fresh are the learner's parameter defaults: -p size:=3 or a params file wins
    compose = getattr(args, "compose", "") or ""
    return [TroupeBehaviourNode(args.id, compose=compose, **kw),
            TroupeLearnerNode(args.id, args.role, seed=args.seed, size=args.size,
                              checkpoint_path=getattr(args, "checkpoint", "") or "",
                              force_fresh=bool(getattr(args, "force_fresh", False)),
                              join_on_announcement=bool(getattr(args, "join_on_announcement", False)),
                              compose=compose, **kw)]
