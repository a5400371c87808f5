"""The instructor of the adaptive communication protocol experiment (``socbots instructor``).

Each iteration it sends an input as an IR signal (``/instructor/ir``, through the simulator's
rate-limited IR channel, which only the leader receives), judges every member's action from its
motion in the simulator (``ground_truth``: the judge may look, the robots may not), and sends
+1 or -1 through the channel (``/instructor/reinforcement``) to every member. Inputs and the
convergence criterion are :mod:`learner_nodes.language`'s, the same as the headless runs.
When the troupe has converged (or after ``max_iterations``) it writes its summary and exits.
"""
from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np
from rclpy.node import Node
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Header, Int8, String, UInt8, UInt8MultiArray

from learner_nodes.language import Config, ConvergenceTracker, InputSource, Task
from msgs_json import codec, qos, radio, topics
from msgs_json.node_clock import now_s
from msgs_json.params import Param, declare_params
from msgs_json.publisher_gid import participant, want_publisher_gid
from msgs_json.throttle import PerCause
from msgs_json.voice import OneVoice
from msgs_json.rosutil import acknowledged
from robot_nodes.troupe import MOTIONS, InstructorCore, InstructorSchedule
from msgs_json.conversions import yaw_of
from msgs_json.seeding import master_seed


#: the instructor's parameters (read-only); ``socbots instructor``'s options are their defaults, so ``-p`` and a
#: params file win over them, as for every node (--bootstrap and --compose shape the run and stay options)
PARAMETERS = {
    "size": Param(2, "language size k (inputs = signals = actions)", min=2, max=6),
    "members": Param(2, "troupe size, the leader robot_1 included", min=2, max=4),
    "seed": Param(0, "master seed of the inputs", min=0),
    "max_iterations": Param(200, "stop after this many iterations", min=1),
    "summary": Param("", "write the result here as JSON: at the end, or what it has when stopped ('' = none)"),
    "lockstep": Param(False, "answer every tick on /instructor/tick, for a lockstep simulator with "
                      "lockstep_instructor"),
}

#: how far ahead of the node's clock a ground truth may be stamped, s (the clock comes at most 100 Hz wall and can
#: lag the ticks by a few at a high real-time factor)
FUTURE_MARGIN_S = 5.0
#: wall seconds the instructor waits, at the end of its run, for its last answer and event to be acknowledged: a
#: process that exits right after publishing can lose them (the lockstep simulator then waited at the last tick for
#: an answer that never came: 2 of 12 troupe runs, two at a time beside two CPU hogs)
FINAL_ACK_TIMEOUT_S = 2.0


class InstructorNode(Node):
    def __init__(self, size: int = 2, members: int = 2, seed: int = 0, max_iterations: int = 200,
                 summary: str = "", bootstrap=None, compose: tuple[int, int] | None = None, lockstep: bool = False,
                 **kwargs):
        super().__init__("instructor", **kwargs)
        given = {"size": size, "members": members, "seed": seed, "max_iterations": max_iterations,
                 "summary": summary, "lockstep": bool(lockstep)}
        p = declare_params(self, {k: dataclasses.replace(spec, default=given[k]) for k, spec in PARAMETERS.items()})
        size, members, seed, max_iterations = p["size"], p["members"], p["seed"], p["max_iterations"]
        summary, lockstep = p["summary"], p["lockstep"]
        cfg = Config()
        self.compose = compose  # (D, S): inputs and actions are the D*S (direction, speed band) combinations
        self.names = [m[0] for m in MOTIONS]
        if compose is not None:
            from robot_nodes.troupe_compose import motions
            size, self.names = compose[0] * compose[1], [m[0] for m in motions(*compose)]
        self.k, self.max_iterations, self.summary_path = size, max_iterations, summary
        self.member_ids = list(range(1, members + 1))  # robot_1 leads
        self.plan = bootstrap  # a troupe_bootstrap.BootstrapPlan: members join in phases (None: all from the start)
        self.phase_start = 0
        self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x1A,)))
        self.core = InstructorCore(size, self.member_ids, InputSource(size, cfg.inputs, cfg.max_run),
                                   ConvergenceTracker(size, cfg.criterion, cfg.rounds, cfg.count_verification),
                                   Task.identity(size, members), InstructorSchedule())
        if compose is not None:
            from robot_nodes.troupe_compose import judge_compose
            self.core.judge_fn = lambda samples: judge_compose(samples, *compose)
        self.ir_pub = self.create_publisher(UInt8, topics.INSTRUCTOR_IR, qos.COMMAND)
        self.reinf_pub = self.create_publisher(Int8, topics.INSTRUCTOR_REINFORCEMENT, qos.COMMAND)
        self.event_pub = self.create_publisher(String, topics.INSTRUCTOR_EVENTS, qos.EVENT)
        if self.plan is not None:
            self._bootstrap_start()
        # lockstep (a simulator with lockstep_instructor): every member's ground truth, reliably, and an answer on
        # /instructor/tick once all of a tick's have come, after what was decided there has been acknowledged
        self.lockstep = bool(lockstep)
        self.latest: dict[int, tuple[int, int]] = {}  # member -> (sec, nanosec) of its last ground truth
        self.sent_unacked = False  # an IR code or reinforcement published since the last answer
        self.unacked = 0  # ... that the simulator did not acknowledge in time (counted and logged)
        if self.lockstep:
            self.tick_pub = self.create_publisher(Header, topics.INSTRUCTOR_TICK, qos.COMMAND)
        for m in self.member_ids:
            self.create_subscription(Odometry, topics.robot_topic(m, topics.GROUND_TRUTH),
                                     lambda msg, m=m: self.on_truth(m, msg), qos.COMMAND if lockstep else qos.SENSOR)
        # the leader's radio, from its voice only, by the simulator's rule (the first process to speak for robot_1
        # owns it until silent for a second; its cmd_vel, every tick, keeps it the owner between its sparse
        # packets): a second process's packets are refused. GidExecutor gives these two-argument callbacks the
        # publisher's GID. The radio is subscribed to before cmd_vel: DDS announces this node's readers in that
        # order, reliably and in order, so once a cmd_vel from the leader has come its radio publisher has matched
        # this node's reader too, and the first IR waits for that (leader_heard; in lockstep no tick is answered
        # before it): a signal sent before the match would be lost, and the run's record with it.
        self.leader_heard = False
        self.held = None  # the stamp of a tick left unanswered until the leader is heard
        self.voice = OneVoice()
        self.rejected_radio = {"malformed": 0, "foreign": 0}
        self._radio_noted = PerCause(5.0)  # the refusals' warnings: at most every 5 s per cause
        want_publisher_gid(self.create_subscription(UInt8MultiArray, topics.robot_topic(1, topics.RADIO_TX),
                                                    self.on_leader_radio, qos.COMMAND))
        want_publisher_gid(self.create_subscription(TwistStamped, topics.robot_topic(1, topics.CMD_VEL),
                                                    self.on_leader_cmd, qos.COMMAND))
        self.signal: int | None = None
        self.tick = None  # the stamp of the ground truth being handled
        self.next_ir = 1.0  # sim s: let every member settle first
        self.reinforced = False
        self.done = False
        self.rejected_truth = 0  # ground truths refused (_plausible)

    def on_leader_cmd(self, msg, info=None):
        """robot_1's cmd_vel: only who sent it matters here (it keeps the leader's voice; the simulator reports a
        second sender)."""
        if self.voice.admit(1, participant(info), now_s(self)) != "foreign" and not self.leader_heard:
            self.leader_heard = True
            if self.held is not None:  # the tick held for it is answered now, not at the handshake's next repeat
                self._answer(self.held)

    def on_leader_radio(self, msg, info=None):
        """The leader's packet: its signal (or words) for this iteration. A packet from a second process speaking
        for robot_1, or one that is not a radio packet, is refused, counted and logged (throttled)."""
        sender = participant(info)
        if self.voice.admit(1, sender, now_s(self)) == "foreign":
            self._refuse_radio("foreign", f"a second process (participant {sender.hex()}) speaking for robot_1")
            return
        try:
            name, _, f = radio.unpack(bytes(msg.data))
        except radio.RadioPacketError as exc:
            self._refuse_radio("malformed", str(exc))
            return
        if name == "signal":
            self.signal = int(f["signal"])
        elif name == "words":  # the compositional troupe's utterance: [direction word, speed word]
            self.signal = [int(f["direction"]), int(f["speed"])]

    def _refuse_radio(self, cause: str, detail: str) -> None:
        """Counted; logged at most every 5 s per cause (one flood does not hide the other cause)."""
        self.rejected_radio[cause] += 1
        if self._radio_noted.ready(cause):
            self.get_logger().warn(f"/robot_1/radio/tx: {detail}: refused ({self.rejected_radio[cause]} {cause} so "
                                   "far)")

    def on_truth(self, member: int, msg: Odometry):
        if not self._plausible(member, msg):
            return
        self.tick = msg.header.stamp
        self._decide(member, msg)
        if self.lockstep and not self.done:
            st = msg.header.stamp
            self.latest[member] = (st.sec, st.nanosec)
            if all(self.latest.get(m) == self.latest[member] for m in self.member_ids):
                self._answer(msg.header.stamp)

    def _plausible(self, member: int, msg: Odometry) -> bool:
        """A ground truth stamped more than :data:`FUTURE_MARGIN_S` ahead of this node's clock (/clock) is refused,
        counted and logged (throttled): its stamp would become the iteration's time, and one forged message stamped
        far ahead would hold the next IR and reinforcement back until the simulation got there."""
        now = now_s(self)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if now > 0.0 and t > now + FUTURE_MARGIN_S:  # (before the first /clock there is nothing to compare with)
            self.rejected_truth += 1
            self.get_logger().warn(f"robot_{member}'s ground truth stamped {t:.3f} s, {t - now:.1f} s ahead of the "
                                   f"clock: refused ({self.rejected_truth} so far)", throttle_duration_sec=5.0)
            return False
        return True

    def _answer(self, stamp, frame_id: str = "instructor") -> None:
        """This tick is handled: what went out in it first reaches the simulator (DDS orders no messages across
        topics), then the answer. A repeat of the tick (the lockstep start-up handshake) is answered again.
        ``instructor/done``: the run is over, do not wait for me again. Nothing is answered before the leader has
        been heard (see ``leader_heard``): the simulator's handshake repeats the first tick until then."""
        if not self.leader_heard:
            self.held = stamp
            return
        self.held = None
        self._ack_sent(0.5)
        self.tick_pub.publish(Header(stamp=stamp, frame_id=frame_id))

    def _ack_sent(self, timeout_s: float) -> None:
        """Wait until what was sent since the last wait (IR code, reinforcement, membership) is acknowledged; count
        each publisher that was not within ``timeout_s`` (wall)."""
        if self.sent_unacked:
            self.sent_unacked = False
            pubs = [self.ir_pub, self.reinf_pub] + ([self.members_pub] if self.plan is not None else [])
            self.unacked += sum(not acknowledged(pub, timeout_s, self.get_logger()) for pub in pubs)

    def _decide(self, member: int, msg: Odometry):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        p = msg.pose.pose
        if member in self.core.members:  # robots that have not joined yet are not judged
            self.core.observe(member, t, p.position.x, p.position.y, yaw_of(p.orientation))
        if member != self.member_ids[0] or self.done:
            return
        c, s = self.core, self.core.schedule
        if c.t_ir is None and t >= self.next_ir:
            if not self.leader_heard:
                self.get_logger().warn("no cmd_vel from robot_1 yet: the first IR waits until the leader is heard",
                                       throttle_duration_sec=5.0)
                return
            inp = c.next_input(float(self.rng.random()))
            c.start(inp, t)
            self.signal = None
            self.reinforced = False
            self.ir_pub.publish(UInt8(data=inp))
            self.sent_unacked = True
            self.next_ir = t + s.period
        elif c.t_ir is not None and t >= c.t_ir + s.reinforce_at and not self.reinforced:
            self.reinforced = True
            rec = c.finish(self.signal)
            self.reinf_pub.publish(Int8(data=1 if rec["reward"] else -1))
            self.sent_unacked = True
            rec["judged"] = [None if a is None else self.names[a] for a in rec["judged"]]
            rec["want"] = [self.names[a] for a in rec["want"]]
            ev = {"stamp": t, "robot": 0, "event": "iteration", "reinforcement": 1 if rec["reward"] else -1,
                  "source": "instructor", "detail": rec}
            self.event_pub.publish(String(data=codec.encode("experiment_event", ev)))
            self.get_logger().info(f"iteration {rec['iteration']}: input {rec['input']} want {rec['want']} "
                                   f"judged {rec['judged']} -> {'+' if rec['reward'] else '-'}")
            if c.tracker.converged and self.plan is not None and not self.plan.done:
                self._bootstrap_join(t)
            elif c.tracker.converged or c.iteration >= self.max_iterations:
                self.finish_run(t)

    def result(self) -> dict:
        c = self.core
        res = {"size": self.k, "members": len(self.member_ids), "converged": c.tracker.converged,
               "iterations": c.tracker.iterations, "executed": c.iteration, "unacknowledged": self.unacked,
               "rejected_ground_truth": self.rejected_truth, "rejected_leader_radio": dict(self.rejected_radio),
               "dialect": {str(i): c.dialect.get(i) for i in range(self.k)}, "history": c.history}
        if self.compose is not None:
            res["compose"] = list(self.compose)
        if self.plan is not None:
            return {**res, **self._bootstrap_result()}
        return res

    # ---- bootstrapping (troupe_bootstrap): the troupe grows in phases, each with its own tracker
    def _bootstrap_start(self):
        self.members_pub = self.create_publisher(UInt8MultiArray, topics.INSTRUCTOR_MEMBERS, qos.LATCHED)
        self._bootstrap_phase()

    def _bootstrap_phase(self):
        c, present = self.core, self.plan.present
        c.members, c.task = list(present), Task.identity(self.k, len(present))
        c.tracker = ConvergenceTracker(self.k, c.tracker.criterion, c.tracker.rounds, c.tracker.count_verification)
        self.phase_start = c.iteration
        self.members_pub.publish(UInt8MultiArray(data=list(present)))
        self.sent_unacked = True
        self.get_logger().info(f"troupe now {present}")

    def _bootstrap_join(self, t: float):
        c = self.core
        self.plan.end_phase(c.tracker.iterations, c.iteration - self.phase_start, t)
        self.plan.join()
        self._bootstrap_phase()

    def _bootstrap_result(self) -> dict:
        """Counted like the headless bootstrap: every executed iteration but the last phase's verification."""
        c, plan = self.core, self.plan
        phases = plan.phases + [{"present": list(plan.present), "iterations": c.tracker.iterations,
                                 "executed": c.iteration - self.phase_start, "t_end": None}]
        done = plan.done and c.tracker.converged
        its = c.iteration - (0 if c.tracker.count_verification else self.k) if done else None
        return {"converged": done, "iterations": its,
                "bootstrap": {"pairs_first": plan.pairs_first, "schedule": plan.schedule, "phases": phases}}

    def write_result(self, res: dict) -> None:
        if self.summary_path:
            with open(self.summary_path, "w") as f:
                json.dump(res, f, indent=1)

    def destroy_node(self):
        """Stopped before the end (Ctrl-C, SIGTERM, the launcher stopping a troupe whose member failed): the
        iterations so far are kept, as a result that did not converge and says it was stopped."""
        if not self.done and self.summary_path:
            try:
                self.write_result({**self.result(), "converged": False, "stopped_early": True})
            except OSError as exc:
                print(f"instructor: could not write {self.summary_path}: {exc}", file=sys.stderr)
        super().destroy_node()

    def finish_run(self, t: float):
        self.done = True
        if self.lockstep and self.tick is not None:  # the last reinforcement reaches the simulator, which stops waiting
            self._answer(self.tick, "instructor/done")
            self.unacked += not acknowledged(self.tick_pub, FINAL_ACK_TIMEOUT_S, self.get_logger())
        # free-running, the last reinforcement, and in both the last iteration's event, reach their subscribers
        # before the process exits and takes what is still in flight with it
        self._ack_sent(FINAL_ACK_TIMEOUT_S)
        acknowledged(self.event_pub, FINAL_ACK_TIMEOUT_S, self.get_logger())
        res = self.result()
        self.write_result(res)
        self.get_logger().info(f"{'converged' if res['converged'] else 'stopped'} after {res['executed']} "
                               f"iterations (counted {res['iterations']}); dialect {res['dialect']}")
        self.context.try_shutdown()  # the run is over: the executor's spin returns, main() cleans up


def run(args, ros_args) -> int:
    from msgs_json.publisher_gid import GidExecutor
    from msgs_json.rosutil import spin_node
    if not 2 <= args.size <= 6:
        print("socbots instructor: the embodied troupe supports language sizes 2..6", file=sys.stderr)
        return 2
    try:
        compose = None
        if getattr(args, "compose", ""):
            from learner_nodes.troupe_learner_node import parse_compose
            from robot_nodes.troupe_compose import check
            compose = parse_compose(args.compose)
            check(*compose)
        plan = None
        if getattr(args, "bootstrap", False):
            from robot_nodes.troupe_bootstrap import BootstrapPlan
            plan = BootstrapPlan(list(range(1, args.members + 1)), args.pairs_first, args.schedule)
    except ValueError as exc:
        print(f"socbots instructor: {exc}", file=sys.stderr)
        return 2
    return spin_node(lambda: InstructorNode(args.size, args.members, args.seed, args.max_iterations, args.summary,
                                            plan, compose, lockstep=bool(getattr(args, "lockstep", False))),
                     ros_args, defaults={"use_sim_time": True}, executor=GidExecutor,
                     prog="socbots instructor")


def main(argv=None) -> int:
    import argparse
    from msgs_json.rosenv import split_ros_args
    argv, ros_args = split_ros_args(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="instructor", description="The instructor of the embodied troupe (Yanco & "
                                "Stein): IR inputs to the leader, every member's action judged from its motion, "
                                "+1/-1 to all. `socbots troupe` starts it with the rest of the graph.")
    add_arguments(p)
    return run(p.parse_args(argv), ros_args)


def add_arguments(p) -> None:
    """The instructor's options (``socbots instructor`` and this module's main)."""
    p.add_argument("--size", type=int, default=2, help="language size k, 2..6 (default 2)")
    p.add_argument("--members", type=int, default=2, help="troupe size, leader (robot_1) included (default 2)")
    p.add_argument("--seed", type=master_seed, default=0, help="master seed (default 0)")
    p.add_argument("--max-iterations", type=int, default=200, help="stop after this many iterations (default 200)")
    p.add_argument("--summary", default="", help="write the run's JSON summary (dialect, iterations) here: at the "
                   "end, or what it has when stopped (default: none)")
    add_lockstep_argument(p)
    add_bootstrap_arguments(p)


def add_lockstep_argument(p) -> None:
    p.add_argument("--lockstep", action="store_true",
                   help="answer every tick on /instructor/tick, for a lockstep simulator with lockstep_instructor "
                        "(its IR and reinforcement are then taken at a fixed tick)")


def add_bootstrap_arguments(p) -> None:
    """The instructor's bootstrapping options (``socbots instructor`` and this module's main)."""
    from learner_nodes.language_bootstrap import SCHEDULES
    p.add_argument("--bootstrap", action="store_true",
                   help="the first --pairs-first members learn first, the others join when the troupe has converged")
    p.add_argument("--pairs-first", type=int, default=2, dest="pairs_first",
                   help="with --bootstrap: members (leader included) that learn first (default 2)")
    p.add_argument("--schedule", choices=SCHEDULES, default="one-at-a-time",
                   help="with --bootstrap: the others join one at a time (default) or all at once")
    p.add_argument("--compose", default="", metavar="D,S",
                   help="compositional language: inputs and actions are the D x S (direction, speed band) "
                        "combinations of troupe_compose, utterances 'words' packets (default: flat, --size)")


if __name__ == "__main__":
    raise SystemExit(main())
