"""The simulator's conversions from the world core's plain data to ROS messages (sensors' mirrors, markers, /tf).

What the robots read too (poses, packets, diagnostics) is in :mod:`msgs_json.conversions`."""
from __future__ import annotations

import math

from geometry_msgs.msg import Point, Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, LaserScan
from std_msgs.msg import ColorRGBA, Float32MultiArray, MultiArrayDimension
from visualization_msgs.msg import Marker, MarkerArray

from msgs_json.conversions import MAP_FRAME, base_frame, stamp, yaw_quat

IR_RING = 8  # the top IR ring: index 0 straight ahead, then counter-clockwise every 45 degrees


def clock(t: float) -> Clock:
    return Clock(clock=stamp(t))


def twist_to_cmd(msg: Twist) -> tuple[float, float]:
    """Forward speed (m/s) and turn rate (rad/s); the other four components are ignored."""
    return float(msg.linear.x), float(msg.angular.z)


def truth_to_odom(truth: dict, t: float, robot_id: int, frame: str = MAP_FRAME) -> Odometry:
    m = Odometry()
    m.header.stamp = stamp(t)
    m.header.frame_id = frame
    m.child_frame_id = base_frame(robot_id)
    p = m.pose.pose
    p.position.x, p.position.y = float(truth["x"]), float(truth["y"])
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = yaw_quat(float(truth["theta"]))
    m.twist.twist.linear.x = float(truth.get("v", 0.0))
    m.twist.twist.angular.z = float(truth.get("w", 0.0))
    return m


def tf_message(truths: dict, t: float):
    """map -> robot_<id>/base_link for every robot, from ground truth, as one tf2_msgs/TFMessage."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
    out = TFMessage()
    st = stamp(t)
    for rid, g in truths.items():
        tr = TransformStamped()
        tr.header.stamp = st
        tr.header.frame_id = MAP_FRAME
        tr.child_frame_id = base_frame(rid)
        tr.transform.translation.x, tr.transform.translation.y = float(g["x"]), float(g["y"])
        q = tr.transform.rotation
        q.x, q.y, q.z, q.w = yaw_quat(float(g["theta"]))
        out.transforms.append(tr)
    return out


def ir_scan(bundle: dict, t: float, robot_id: int, max_range: float) -> LaserScan:
    """The top IR ring as one LaserScan in the robot's base_link: 8 rays from straight ahead,
    counter-clockwise every 45 degrees; nothing seen (a reading at the sensor's range) is +inf (REP 117)."""
    m = LaserScan()
    m.header.stamp = stamp(t)
    m.header.frame_id = base_frame(robot_id)
    m.angle_min = 0.0
    m.angle_increment = 2.0 * math.pi / IR_RING
    m.angle_max = m.angle_increment * (IR_RING - 1)
    m.range_min = 0.0
    m.range_max = float(max_range)
    m.ranges = [math.inf if r >= max_range - 1e-9 else float(r) for r in bundle["ir"]]
    return m


def battery_state(bundle: dict, t: float, robot_id: int, full_v: float, empty_v: float) -> BatteryState:
    """The battery as sensor_msgs/BatteryState; percentage (0..1) estimated linearly from the voltage."""
    b = bundle["battery"]
    m = BatteryState()
    m.header.stamp = stamp(t)
    m.header.frame_id = base_frame(robot_id)
    m.voltage = float(b["voltage"])
    m.current = -float(b["current"])  # BatteryState: negative while discharging
    m.charge = m.capacity = m.design_capacity = m.temperature = math.nan
    span = full_v - empty_v
    m.percentage = min(1.0, max(0.0, (m.voltage - empty_v) / span)) if span > 0 else math.nan
    m.power_supply_status = BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
    m.power_supply_health = BatteryState.POWER_SUPPLY_HEALTH_GOOD
    m.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_UNKNOWN
    m.present = True
    m.location = f"robot_{robot_id}"
    return m


def pair(values, label: str) -> Float32MultiArray:
    """A (left, right) pair as std_msgs/Float32MultiArray; the layout's one dimension is labelled."""
    m = Float32MultiArray()
    m.layout.dim = [MultiArrayDimension(label=label, size=2, stride=2)]
    m.data = [float(values[0]), float(values[1])]
    return m


def motor_current(bundle: dict) -> Float32MultiArray:
    return pair(bundle["motor_current"], "left_right_A")


def gripper_force(bundle: dict) -> Float32MultiArray:
    return pair(bundle["gripper"]["force"], "left_right_N")


# ---- the arena as markers (RViz / Foxglove 3D) ---------------------------------------------------------

def _color(r, g, b, a=1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _marker(ns: str, mid: int, kind: int, t: float, x=0.0, y=0.0, z=0.0, theta=0.0, scale=(1.0, 1.0, 1.0),
            color=(1.0, 1.0, 1.0, 1.0)) -> Marker:
    m = Marker()
    m.header.stamp = stamp(t)
    m.header.frame_id = MAP_FRAME
    m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
    m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), float(z)
    q = yaw_quat(theta)
    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = q
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in scale)
    m.color = _color(*color)
    return m


def arena_markers(snap: dict, robot_radius: float = 0.15, puck_radius: float = 0.03, wall: float = 0.02,
                  finger_length: float = 0.11) -> MarkerArray:
    """A world_snapshot as a MarkerArray in ``map``: walls, home, obstacles, pucks (green at home,
    orange loose, white held), and per robot its body, heading arrow, gripper (open width and lift
    height; red while carrying) and a label. Ids are stable, so each array replaces the last."""
    t = float(snap["stamp"])
    ar = snap["arena"]
    w, h = float(ar["width"]), float(ar["height"])
    out = MarkerArray()
    walls = _marker("walls", 0, Marker.LINE_STRIP, t, scale=(wall, 0.0, 0.0), color=(0.2, 0.2, 0.2, 1.0))
    walls.points = [_point(x, y) for x, y in ((0, 0), (w, 0), (w, h), (0, h), (0, 0))]
    out.markers.append(walls)
    x0, y0, x1, y1 = (float(v) for v in ar["home"])
    out.markers.append(_marker("home", 0, Marker.CUBE, t, (x0 + x1) / 2, (y0 + y1) / 2, 0.001,
                               scale=(x1 - x0, y1 - y0, 0.002), color=(0.3, 0.8, 0.3, 0.35)))
    for i, (a, b, c, d) in enumerate(ar.get("obstacles", [])):
        out.markers.append(_marker("obstacles", i, Marker.CUBE, t, (a + c) / 2, (b + d) / 2, 0.05,
                                   scale=(c - a, d - b, 0.1), color=(0.4, 0.4, 0.45, 1.0)))
    pucks = _marker("pucks", 0, Marker.SPHERE_LIST, t, scale=(2 * puck_radius,) * 3)
    for p in snap["pucks"]:
        pucks.points.append(_point(p["x"], p["y"], puck_radius))
        held, home = p.get("held_by") is not None, p.get("at_home")
        pucks.colors.append(_color(1, 1, 1) if held else (_color(0.1, 0.7, 0.1) if home else _color(1.0, 0.55, 0.0)))
    out.markers.append(pucks)
    for r in snap["robots"]:
        rid, x, y, th = int(r["id"]), float(r["x"]), float(r["y"]), float(r["theta"])
        carrying = r.get("carrying") is not None
        out.markers.append(_marker("robots", rid, Marker.CYLINDER, t, x, y, 0.05, th,
                                   scale=(2 * robot_radius, 2 * robot_radius, 0.1), color=(0.2, 0.4, 0.9, 0.9)))
        out.markers.append(_marker("heading", rid, Marker.ARROW, t, x, y, 0.11, th,
                                   scale=(robot_radius + finger_length, 0.03, 0.03), color=(1.0, 1.0, 0.2, 1.0)))
        g = r.get("gripper") or {}
        gap = 0.02 + 0.08 * float(g.get("position", 0.0))
        cx = x + math.cos(th) * (robot_radius + finger_length / 2)
        cy = y + math.sin(th) * (robot_radius + finger_length / 2)
        out.markers.append(_marker("gripper", rid, Marker.CUBE, t, cx, cy, 0.02 + 0.06 * float(g.get("height", 0.0)),
                                   th, scale=(finger_length, gap, 0.02),
                                   color=(0.9, 0.1, 0.1, 1.0) if carrying else (0.6, 0.6, 0.6, 1.0)))
        label = _marker("labels", rid, Marker.TEXT_VIEW_FACING, t, x, y, 0.3, scale=(0.0, 0.0, 0.12))
        label.text = f"robot_{rid}"
        out.markers.append(label)
    return out


def _point(x, y, z=0.0) -> Point:
    return Point(x=float(x), y=float(y), z=float(z))
