"""The simulator node and a fake robot on one executor, in this process: the lockstep loop without processes."""
import math

import pytest
from geometry_msgs.msg import Twist
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from msgs_json import codec, qos, topics


class FakeRobot(Node):
    """Answers every sensor bundle with a fixed forward speed, as a robot process's behaviour node would."""

    def __init__(self, robot_id: int, v: float, **kwargs):
        super().__init__("fake_robot", namespace=topics.robot_ns(robot_id), **kwargs)
        self.v = v
        self.stamps: list[float] = []
        self.cmd = self.create_publisher(Twist, topics.CMD_VEL, qos.COMMAND)
        self.create_subscription(String, topics.SENSORS, self.on_sensors, qos.SENSOR)

    def on_sensors(self, msg):
        self.stamps.append(codec.decode("sensors", msg.data)["stamp"])
        tw = Twist()
        tw.linear.x = self.v
        self.cmd.publish(tw)


@pytest.mark.timeout(120)
def test_the_simulator_and_a_fake_robot_on_one_executor_run_lockstep_and_the_robot_drives(context):
    from sim_bridge.sim_node import SimNode
    sim = SimNode(context=context, parameter_overrides=[
        Parameter("robots", value=1), Parameter("lockstep", value=True), Parameter("rtf", value=0.0),
        Parameter("duration_s", value=3.0), Parameter("startup_timeout_s", value=10.0),
        Parameter("lockstep_timeout_s", value=5.0)])
    robot = FakeRobot(1, 0.1, context=context)
    ex = SingleThreadedExecutor(context=context)
    for n in (sim, robot):
        ex.add_node(n)
    try:
        g0 = sim.world.ground_truth(1)
        sim.run(ex)
        s = sim.summary()
        assert s["sim_seconds"] == pytest.approx(3.0, abs=0.11), s
        assert s["counts"]["robot_1"].get("lockstep_timeouts", 0) == 0, s["counts"]
        # one answer per sensor tick (10 Hz): the robot saw every bundle in order
        assert len(robot.stamps) >= 29 and robot.stamps == sorted(robot.stamps), robot.stamps[:5]
        g1 = sim.world.ground_truth(1)
        moved = math.hypot(g1["x"] - g0["x"], g1["y"] - g0["y"])
        assert 0.15 < moved < 0.35, f"at 0.1 m/s for 3 s the robot drove {moved:.3f} m"
    finally:
        ex.shutdown()
        for n in (robot, sim):
            n.destroy_node()
