"""Topic names: the contract in the README's topic table.

Per-robot topics are relative names resolved in the robot's namespace
``/robot_<id>``; global ones are absolute.
"""
from __future__ import annotations

# per robot, relative to /robot_<id>
CMD_VEL = "cmd_vel"  # geometry_msgs/TwistStamped, in (in lockstep, stamped with the tick it answers)
GRIPPER_COMMAND = "gripper/command"  # std_msgs/String JSON (gripper_command), in
RADIO_TX = "radio/tx"  # std_msgs/UInt8MultiArray, 6 bytes, in
SENSORS = "sensors"  # std_msgs/String JSON (sensors), out
POSITION = "position"  # geometry_msgs/PoseWithCovarianceStamped, out
GROUND_TRUTH = "ground_truth"  # nav_msgs/Odometry, out (monitoring and judging only)
RADIO_RX = "radio/rx"  # std_msgs/UInt8MultiArray, out
IR_RX = "ir/rx"  # std_msgs/UInt8, out (instructor signal, receivers only)
REINFORCEMENT = "reinforcement"  # std_msgs/Int8, out (instructor reinforcement)
# standard mirrors of the sensor bundle, out (published only while subscribed, at mirror_rate_hz)
IR_SCAN = "ir/scan"  # sensor_msgs/LaserScan, the 8-ray top IR ring in robot_<id>/base_link
BATTERY = "battery"  # sensor_msgs/BatteryState
MOTOR_CURRENT = "motor_current"  # std_msgs/Float32MultiArray [left, right] A
GRIPPER_FORCE = "gripper/force"  # std_msgs/Float32MultiArray [left, right] N
LEARNER_STATE = "learner/state"  # std_msgs/String JSON (learner_state), out, latched
LEARNER_EVENTS = "learner/events"  # std_msgs/String JSON (experiment_event), out
BEHAVIOUR_EVENTS = "behaviour/events"  # std_msgs/String JSON (experiment_event), out
TROUPE_ACTION = "troupe/action"  # std_msgs/UInt8, troupe learner -> behaviour node: the action to perform

# global
CLOCK = "/clock"  # rosgraph_msgs/Clock
SIM_EPOCH = "/sim/epoch"  # std_msgs/UInt32 (latched): a new value each time a simulator starts
TF = "/tf"  # tf2_msgs/TFMessage, map -> robot_<id>/base_link from ground truth, at the ground_truth rate
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray
WORLD = "/sim/world"  # std_msgs/String JSON (world_snapshot)
MARKERS = "/sim/markers"  # visualization_msgs/MarkerArray, the arena in map, latched, at the /sim/world rate
DAY_PHASE = "/sim/day_phase"  # std_msgs/Float32 in [0,1); day while < day_length / (day_length + night_length)
INSTRUCTOR_IR = "/instructor/ir"  # std_msgs/UInt8, in to the simulator
INSTRUCTOR_REINFORCEMENT = "/instructor/reinforcement"  # std_msgs/Int8, in to the simulator
INSTRUCTOR_EVENTS = "/instructor/events"  # std_msgs/String JSON (experiment_event), one per troupe iteration
INSTRUCTOR_TICK = "/instructor/tick"  # std_msgs/Header, in to a lockstep simulator: the instructor has handled a tick
INSTRUCTOR_MEMBERS = "/instructor/members"  # std_msgs/UInt8MultiArray, latched: robot ids in a bootstrapped troupe


def robot_ns(robot_id: int) -> str:
    if not isinstance(robot_id, int) or robot_id < 1:
        raise ValueError(f"robot id must be an integer >= 1, got {robot_id!r}")
    return f"/robot_{robot_id}"


def robot_order(key) -> tuple:
    """A sort key putting robots in id order, whether a key is 3, '3' or 'robot_3' ('robot_10' after 'robot_2'):
    results gathered in the order robots reported come out the same for the same run."""
    tail = str(key).rsplit("_", 1)[-1]
    return (int(tail), str(key)) if tail.isdigit() else (float("inf"), str(key))


def robot_topic(robot_id: int, name: str) -> str:
    return f"{robot_ns(robot_id)}/{name}"
