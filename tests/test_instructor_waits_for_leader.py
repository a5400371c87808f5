"""The instructor sends its first IR, and in lockstep answers its first tick, only once it has heard robot_1's
cmd_vel: the leader's radio publisher has then matched the instructor's reader (subscribed to first), so the
leader's first signal is not lost to discovery and the run's record of it does not depend on timing."""
import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from graph import spin_until
from msgs_json import qos, topics
from msgs_json.conversions import stamp


class Recorder:
    """Wraps a publisher's publish: what the node sent, in order, as it sent it."""

    def __init__(self, pub):
        self.sent, self._publish = [], pub.publish
        pub.publish = self

    def __call__(self, msg):
        self.sent.append(msg)
        self._publish(msg)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("lockstep", [True, False])
def test_the_instructor_waits_for_the_leaders_cmd_vel_before_its_first_ir_and_answer(context, lockstep):
    from msgs_json.publisher_gid import GidExecutor
    from robot_nodes.instructor_node import InstructorNode
    inst = InstructorNode(size=2, members=2, lockstep=lockstep, context=context)
    peer = Node("robots", context=context)
    truths = {m: peer.create_publisher(Odometry, topics.robot_topic(m, topics.GROUND_TRUTH), qos.COMMAND)
              for m in (1, 2)}
    cmd = peer.create_publisher(TwistStamped, topics.robot_topic(1, topics.CMD_VEL), qos.COMMAND)
    ir = Recorder(inst.ir_pub)
    answers = Recorder(inst.tick_pub) if lockstep else None
    ex = GidExecutor(context=context)
    for n in (inst, peer):
        ex.add_node(n)
    handled = []  # the ground truths the instructor has handled (its subscriptions look on_truth up per message)
    on_truth = inst.on_truth
    inst.on_truth = lambda m, msg: (on_truth(m, msg), handled.append(m))
    try:
        spin_until(ex, "match of the test's publishers with the instructor",
                    lambda: all(p.get_subscription_count() for p in (*truths.values(), cmd)))

        def tick(t):
            n = len(handled)
            for m, pub in truths.items():
                msg = Odometry()
                msg.header.stamp = stamp(t)
                msg.pose.pose.orientation.w = 1.0
                pub.publish(msg)
            spin_until(ex, f"the instructor's handling of both ground truths at {t} s", lambda: len(handled) >= n + 2)
        for t in (0.0, 0.0, 1.0, 1.1):  # the first tick and a handshake repeat, then past the first IR's time
            tick(t)
        assert not ir.sent, f"an IR went out before robot_1 was heard: {ir.sent}"
        assert answers is None or not answers.sent, f"a tick was answered before robot_1 was heard: {answers.sent}"
        m = TwistStamped()
        m.header.stamp = stamp(1.1)
        cmd.publish(m)
        spin_until(ex, "the instructor's hearing of robot_1's cmd_vel", lambda: inst.leader_heard)
        if answers is not None:  # the tick it held is answered at once, not at the handshake's next repeat
            got = [(h.stamp.sec, h.stamp.nanosec) for h in answers.sent]
            assert got == [(1, 100_000_000)], f"answers on hearing robot_1: {got} (the tick held was 1.1 s)"
        tick(1.2)
        assert len(ir.sent) == 1, f"one IR after robot_1 was heard: {ir.sent}"
        if answers is not None:
            got = [(h.stamp.sec, h.stamp.nanosec) for h in answers.sent]
            assert got == [(1, 100_000_000), (1, 200_000_000)], f"answers once robot_1 was heard: {got}"
    finally:
        ex.shutdown()
        for n in (peer, inst):
            n.destroy_node()
