"""The instructor of the adaptive communication protocol experiment (``socbots instructor``).

Each iteration it sends an input as an IR signal (``/instructor/ir``, through the simulator's
rate-limited IR channel, which only the leader receives), judges every member's action from its
motion in the simulator (``ground_truth``: the judge may look, the robots may not), and sends
+1 or -1 through the channel (``/instructor/reinforcement``) to every member. Inputs and the
convergence criterion are :mod:`learner_nodes.language`'s, the same as the headless runs.
When the troupe has converged (or after ``max_iterations``) it writes its summary and exits.
"""
from __future__ import annotations

import json
import sys

import numpy as np
from rclpy.node import Node
from nav_msgs.msg import Odometry
from std_msgs.msg import Int8, String, UInt8, UInt8MultiArray

from learner_nodes.language import Config, ConvergenceTracker, InputSource, Task
from msgs_json import codec, qos, radio, topics
from robot_nodes.troupe import InstructorCore, InstructorSchedule, motion_name
from msgs_json.conversions import yaw_of



class InstructorNode(Node):
    def __init__(self, size: int = 2, members: int = 2, seed: int = 0, max_iterations: int = 200,
                 summary: str = "", **kwargs):
        super().__init__("instructor", **kwargs)
        cfg = Config()
        self.k, self.max_iterations, self.summary_path = size, max_iterations, summary
        self.member_ids = list(range(1, members + 1))  # robot_1 leads
        self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x1A,)))
        self.core = InstructorCore(size, self.member_ids, InputSource(size, cfg.inputs, cfg.max_run),
                                   ConvergenceTracker(size, cfg.criterion, cfg.rounds, cfg.count_verification),
                                   Task.identity(size, members), InstructorSchedule())
        self.ir_pub = self.create_publisher(UInt8, topics.INSTRUCTOR_IR, qos.COMMAND)
        self.reinf_pub = self.create_publisher(Int8, topics.INSTRUCTOR_REINFORCEMENT, qos.COMMAND)
        self.event_pub = self.create_publisher(String, topics.INSTRUCTOR_EVENTS, qos.EVENT)
        for m in self.member_ids:
            self.create_subscription(Odometry, topics.robot_topic(m, topics.GROUND_TRUTH),
                                     lambda msg, m=m: self.on_truth(m, msg), qos.SENSOR)
        self.create_subscription(UInt8MultiArray, topics.robot_topic(1, topics.RADIO_TX), self.on_leader_radio,
                                 qos.COMMAND)
        self.signal: int | None = None
        self.next_ir = 1.0  # sim s: let every member settle first
        self.reinforced = False
        self.done = False

    def on_leader_radio(self, msg):
        try:
            name, _, f = radio.unpack(bytes(msg.data))
        except radio.RadioPacketError:
            return
        if name == "signal":
            self.signal = int(f["signal"])

    def on_truth(self, member: int, msg: Odometry):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        p = msg.pose.pose
        self.core.observe(member, t, p.position.x, p.position.y, yaw_of(p.orientation))
        if member != self.member_ids[0] or self.done:
            return
        c, s = self.core, self.core.schedule
        if c.t_ir is None and t >= self.next_ir:
            inp = c.next_input(float(self.rng.random()))
            c.start(inp, t)
            self.signal = None
            self.reinforced = False
            self.ir_pub.publish(UInt8(data=inp))
            self.next_ir = t + s.period
        elif c.t_ir is not None and t >= c.t_ir + s.reinforce_at and not self.reinforced:
            self.reinforced = True
            rec = c.finish(self.signal)
            self.reinf_pub.publish(Int8(data=1 if rec["reward"] else -1))
            rec["judged"] = [None if a is None else motion_name(a) for a in rec["judged"]]
            rec["want"] = [motion_name(a) for a in rec["want"]]
            ev = {"stamp": t, "robot": 0, "event": "iteration", "reinforcement": 1 if rec["reward"] else -1,
                  "source": "instructor", "detail": rec}
            self.event_pub.publish(String(data=codec.encode("experiment_event", ev)))
            self.get_logger().info(f"iteration {rec['iteration']}: input {rec['input']} want {rec['want']} "
                                   f"judged {rec['judged']} -> {'+' if rec['reward'] else '-'}")
            if c.tracker.converged or c.iteration >= self.max_iterations:
                self.finish_run(t)

    def result(self) -> dict:
        c = self.core
        return {"size": self.k, "members": len(self.member_ids), "converged": c.tracker.converged,
                "iterations": c.tracker.iterations, "executed": c.iteration,
                "dialect": {str(i): c.dialect.get(i) for i in range(self.k)}, "history": c.history}

    def finish_run(self, t: float):
        self.done = True
        res = self.result()
        if self.summary_path:
            with open(self.summary_path, "w") as f:
                json.dump(res, f, indent=1)
        self.get_logger().info(f"{'converged' if res['converged'] else 'stopped'} after {res['executed']} "
                               f"iterations (counted {res['iterations']}); dialect {res['dialect']}")
        self.context.try_shutdown()  # the run is over: the executor's spin returns, main() cleans up


def run(args, ros_args) -> int:
    from msgs_json.rosutil import spin_node
    if not 2 <= args.size <= 6:
        print("socbots instructor: the embodied troupe supports language sizes 2..6", file=sys.stderr)
        return 2
    return spin_node(lambda: InstructorNode(args.size, args.members, args.seed, args.max_iterations, args.summary),
                     ros_args, defaults={"use_sim_time": True}, prog="socbots instructor")


def main(argv=None) -> int:
    import argparse
    from msgs_json.rosenv import split_ros_args
    argv, ros_args = split_ros_args(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="instructor")
    p.add_argument("--size", type=int, default=2)
    p.add_argument("--members", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-iterations", type=int, default=200)
    p.add_argument("--summary", default="")
    return run(p.parse_args(argv), ros_args)


if __name__ == "__main__":
    raise SystemExit(main())
