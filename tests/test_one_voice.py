"""One voice per robot: the simulator takes a robot's commands from one process at a time, and the publisher's
GID that rclpy 7.1.6 does not hand to callbacks is recovered by GidExecutor."""
import threading

import pytest
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.context import Context
from rclpy.parameter import Parameter

from graph import wait_until
from msgs_json import publisher_gid, qos
from msgs_json.voice import OneVoice


def test_first_speaker_owns_a_robot_until_it_falls_silent():
    v = OneVoice(handover_s=1.0)
    a, b = b"A" * 12, b"B" * 12
    assert v.admit(1, a, 0.0) == "first"
    assert v.admit(1, b, 0.5) == "foreign"
    assert v.admit(1, a, 0.6) == "owner"
    assert v.admit(2, b, 0.6) == "first", "ownership is per robot"
    assert v.admit(1, b, 1.5) == "foreign", "a's last word at 0.6 s: not yet silent for 1 s"
    assert v.admit(1, b, 1.7) == "takeover"
    assert v.admit(1, a, 1.8) == "foreign", "the old voice is now the foreign one"
    assert v.admit(1, None, 1.8) == "unknown"


@pytest.fixture
def contexts():
    ctxs = [Context(), Context()]
    for c in ctxs:
        rclpy.init(context=c)
    yield ctxs
    for c in ctxs:
        rclpy.try_shutdown(context=c)


def test_gid_executor_tells_two_processes_apart_and_the_sim_refuses_the_second(contexts):
    assert publisher_gid.AVAILABLE, "librcl could not be loaded through ctypes"
    from sim_bridge.sim_node import SimNode
    sim_ctx, other_ctx = contexts
    sim = SimNode(context=sim_ctx, parameter_overrides=[Parameter("robots", value=1)])
    ex = publisher_gid.GidExecutor(context=sim_ctx)
    ex.add_node(sim)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.02)
    th = threading.Thread(target=spin, daemon=True)
    th.start()
    own = rclpy.create_node("own", context=sim_ctx)  # same participant as the sim: stands for robot 1's process
    foreign = rclpy.create_node("intruder", context=other_ctx)
    try:
        p_own = own.create_publisher(TwistStamped, "/robot_1/cmd_vel", qos.COMMAND)
        p_foreign = foreign.create_publisher(TwistStamped, "/robot_1/cmd_vel", qos.COMMAND)
        wait_until(lambda: sim.count_publishers("/robot_1/cmd_vel") == 2, 10, "both cmd_vel publishers discovered")
        wait_until(lambda: p_foreign.get_subscription_count() == 1 and p_own.get_subscription_count() == 1, 10,
                   "the simulator's cmd_vel subscription matched by both publishers")

        sent = []

        def send_own():
            p_own.publish(TwistStamped())
            sent.append(1)
            return sim.counts[1]["cmd_vel_received"] >= 1
        wait_until(send_own, 10, "robot 1's first cmd_vel taken")
        wait_until(lambda: sim.counts[1]["cmd_vel_received"] == len(sent), 5, f"all {len(sent)} own cmd_vel taken")
        sim.answered[1] = False
        received = sim.counts[1]["cmd_vel_received"]

        def flood():
            p_foreign.publish(TwistStamped())
            return sim.counts[1]["foreign_publisher"] >= 20
        wait_until(flood, 10, "20 foreign cmd_vel messages refused and counted")
        assert sim.counts[1]["cmd_vel_received"] == received, "a foreign cmd_vel was taken as robot 1's"
        assert sim.answered[1] is False, "a foreign cmd_vel counted as robot 1's lockstep answer"
        assert sim.diagnostics_msg() is not None
    finally:
        stop.set()
        th.join(timeout=5)
        ex.shutdown()
        for n in (own, foreign, sim):
            n.destroy_node()


def test_messages_a_queue_dropped_are_counted_from_sequence_gaps(context):
    from sim_bridge.sim_node import SimNode
    sim = SimNode(context=context, parameter_overrides=[Parameter("robots", value=1)])
    try:
        me = {"publisher_gid": b"P" * 16}
        for seq in (1, 2, 3, 7, 8, 20):  # 3 then 11 lost in the queue
            sim.on_cmd_vel(1, TwistStamped(), {**me, "publication_sequence_number": seq})
        assert sim.counts[1]["cmd_vel_queue_drops"] == 3 + 11
        vals = {kv.key: kv.value for st in sim.diagnostics_msg().status if st.name == "sim: robot_1" for kv in st.values}
        assert vals.get("cmd_vel_queue_drops") == "14", vals
    finally:
        sim.destroy_node()
