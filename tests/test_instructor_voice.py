"""The instructor hears the leader's radio as the simulator takes it: from robot_1's own process only. A second
process speaking for robot_1, and a packet that is not a radio packet, are refused, counted (in the summary) and
logged."""
import json

import rclpy
from rclpy.context import Context
from std_msgs.msg import UInt8MultiArray

from graph import SOCBOTS, wait_until
from msgs_json import qos, radio


def test_the_instructor_refuses_a_second_voice_for_the_leader_and_malformed_packets(ros, procs, tmp_path):
    summary = tmp_path / "troupe.json"
    inst = procs.start([SOCBOTS, "instructor", "--size", "2", "--summary", str(summary)], name="instructor")
    own = ros.publisher("/robot_1/radio/tx", UInt8MultiArray, qos.COMMAND)  # stands for robot_1's process
    other_ctx = Context()
    rclpy.init(context=other_ctx)
    intruder = rclpy.create_node("intruder", context=other_ctx)
    try:
        foreign = intruder.create_publisher(UInt8MultiArray, "/robot_1/radio/tx", qos.COMMAND)
        try:
            wait_until(lambda: own.get_subscription_count() >= 1 and foreign.get_subscription_count() >= 1, 20,
                       "the instructor's /robot_1/radio/tx subscription matched by both publishers")
        except AssertionError as exc:
            raise AssertionError(f"{exc}\n{inst.describe()}") from None
        own.publish(UInt8MultiArray(data=[0x10, 1, 2]))  # 3 bytes: malformed, but robot_1's process speaks first

        def said(text):
            return text in inst.output()
        wait_until(lambda: said("malformed so far"), 20, f"the instructor's refusal of a malformed packet\n"
                   f"{inst.describe()}")
        packet = list(radio.pack("signal", 1, signal=1, iteration=1))

        def refused_foreign():
            foreign.publish(UInt8MultiArray(data=packet))  # a well-formed signal, from a second process
            return said("speaking for robot_1: refused")
        wait_until(refused_foreign, 20, f"the instructor's refusal of a second process's packet\n{inst.describe()}")
    finally:
        intruder.destroy_node()
        rclpy.try_shutdown(context=other_ctx)
    assert inst.stop() == 0, inst.describe()
    wait_until(summary.exists, 10, f"the stopped instructor's summary {summary}")
    got = json.loads(summary.read_text())["rejected_leader_radio"]
    assert got["malformed"] == 1 and got["foreign"] >= 1, got
