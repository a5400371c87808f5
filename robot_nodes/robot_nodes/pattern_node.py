"""A test-pattern driver: answers every sensor bundle once with a fixed cmd_vel, optionally beacons over the radio.

Like turtlesim's draw_square, it exists to exercise the hardware drivers: the graph
benchmark (every robot answers every sensor message) and the integration tests use it.
"""
from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from geometry_msgs.msg import Twist, TwistStamped
from std_msgs.msg import String, UInt8MultiArray

from msgs_json import codec, qos, radio, topics
from msgs_json.clock_guard import ClockGuard
from msgs_json.node_clock import pin_use_sim_time
from msgs_json.epoch import JumpDetector
from msgs_json.codec import PayloadError
from msgs_json.params import Param, declare_params
from robot_nodes.lockstep_answer import LockstepAnswer
from robot_nodes.sensor_silence import POLL_S, SensorSilence

PARAMETERS = {
    "v": Param(0.0, "forward speed to command, m/s", min=-1.0, max=1.0, live=True),
    "w": Param(0.0, "turn rate to command, rad/s", min=-10.0, max=10.0, live=True),
    "beacon_period_s": Param(0.0, "send a beacon packet this often, simulated seconds (0 = never)", min=0.0,
                             live=True),
}


class PatternNode(Node):
    def __init__(self, robot_id: int, **kwargs):
        super().__init__("pattern", namespace=topics.robot_ns(robot_id), **kwargs)
        self.robot_id = robot_id
        self.p = declare_params(self, PARAMETERS, on_change=lambda _n, _v: self._set_twist())
        self.cmd = self.create_publisher(TwistStamped, topics.CMD_VEL, qos.COMMAND)
        self.answer = LockstepAnswer(self.cmd, robot_id)  # each cmd_vel stamped with the tick it answers
        self.answer.watch_epoch(self)
        self.tx = self.create_publisher(UInt8MultiArray, topics.RADIO_TX, qos.COMMAND)
        self.create_subscription(String, topics.SENSORS, self.on_sensors, qos.SENSOR)
        self._set_twist()
        self.seq = 0
        self.next_beacon = 0.0
        self.rejected = 0
        self.clock_guard = ClockGuard(self)  # refuses /clock stamps rclpy cannot hold
        pin_use_sim_time(self)  # fixed while it runs: a change would also drop the /clock guard
        self.stamp_jumps = JumpDetector()  # a restarted simulator: the beacon timer restarts
        self.silence = SensorSilence(robot_id, self.get_logger())  # says so when no bundle comes (wall clock)
        self.create_timer(POLL_S, self.silence.poll, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _set_twist(self):
        self.twist = Twist()
        self.twist.linear.x = float(self.p["v"])
        self.twist.angular.z = float(self.p["w"])

    def on_sensors(self, msg: String):
        try:
            bundle = codec.decode("sensors", msg.data, topic=self.resolve_topic_name(topics.SENSORS))
        except PayloadError as exc:
            self.rejected += 1
            self.get_logger().warn(f"{exc}; answered with the last stamp, no beacon this tick",
                                   throttle_duration_sec=1.0)
            self.answer.send(self.twist)
            return
        self.silence.heard()
        if self.answer.is_repeat(bundle["seq"], bundle["stamp"]):  # the same tick again (lockstep start-up)
            self.answer.repeat()
            return
        self.answer.send(self.twist, bundle["stamp"])
        period = float(self.p["beacon_period_s"])
        if period > 0:
            t = float(bundle["stamp"])
            if self.stamp_jumps.check(t):
                self.next_beacon = 0.0
            if t + 1e-9 >= self.next_beacon:
                self.next_beacon = t + period
                try:
                    stamp_ds = int(t * 10) % 65536
                except OverflowError:  # a schema-valid stamp like 1e308
                    self.rejected += 1
                    self.get_logger().warn(f"sensor stamp {t} unusable; no beacon", throttle_duration_sec=1.0)
                    return
                data = radio.pack("beacon", self.robot_id, seq=self.seq % 65536, stamp_ds=stamp_ds)
                self.seq += 1
                m = UInt8MultiArray()
                m.data = data
                self.tx.publish(m)
