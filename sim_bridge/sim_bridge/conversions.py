"""Conversions between the world core's plain data and ROS messages: the only place that knows both."""
from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseWithCovarianceStamped, Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, LaserScan
from std_msgs.msg import ColorRGBA, Float32MultiArray, MultiArrayDimension, UInt8MultiArray
from visualization_msgs.msg import Marker, MarkerArray

MAP_FRAME = "map"
IR_RING = 8  # the top IR ring: index 0 straight ahead, then counter-clockwise every 45 degrees


def base_frame(robot_id: int) -> str:
    """The robot's body frame (REP 105 base_link, prefixed per robot as tf2 multi-robot setups do)."""
    return f"robot_{robot_id}/base_link"


def stamp(t: float) -> Time:
    sec = int(math.floor(t))
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def clock(t: float) -> Clock:
    return Clock(clock=stamp(t))


def twist_to_cmd(msg: Twist) -> tuple[float, float]:
    """Forward speed (m/s) and turn rate (rad/s); the other four components are ignored."""
    return float(msg.linear.x), float(msg.angular.z)


def cmd_to_twist(v: float, w: float) -> Twist:
    t = Twist()
    t.linear.x = float(v)
    t.angular.z = float(w)
    return t


def _yaw_quat(theta: float):
    return 0.0, 0.0, math.sin(theta / 2.0), math.cos(theta / 2.0)


def yaw_of(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def fix_to_pose(fix: dict, t: float, frame: str = MAP_FRAME) -> PoseWithCovarianceStamped:
    """A triangulated fix {x, y, theta, cov: [var_x, var_y, var_theta]} as a PoseWithCovarianceStamped."""
    m = PoseWithCovarianceStamped()
    m.header.stamp = stamp(t)
    m.header.frame_id = frame
    p = m.pose.pose
    p.position.x, p.position.y = float(fix["x"]), float(fix["y"])
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = _yaw_quat(float(fix["theta"]))
    cov = [0.0] * 36
    vx, vy, vt = (float(c) for c in fix.get("cov", (0.0, 0.0, 0.0)))
    cov[0], cov[7], cov[35] = vx, vy, vt
    cov[14] = cov[21] = cov[28] = 1e6  # z, roll, pitch: not measured
    m.pose.covariance = cov
    return m


def pose_to_fix(m: PoseWithCovarianceStamped) -> dict:
    p = m.pose.pose
    c = m.pose.covariance
    return {"x": p.position.x, "y": p.position.y, "theta": yaw_of(p.orientation), "cov": [c[0], c[7], c[35]]}


def truth_to_odom(truth: dict, t: float, robot_id: int, frame: str = MAP_FRAME) -> Odometry:
    m = Odometry()
    m.header.stamp = stamp(t)
    m.header.frame_id = frame
    m.child_frame_id = base_frame(robot_id)
    p = m.pose.pose
    p.position.x, p.position.y = float(truth["x"]), float(truth["y"])
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = _yaw_quat(float(truth["theta"]))
    m.twist.twist.linear.x = float(truth.get("v", 0.0))
    m.twist.twist.angular.z = float(truth.get("w", 0.0))
    return m


def odom_to_truth(m: Odometry) -> dict:
    p = m.pose.pose
    return {"x": p.position.x, "y": p.position.y, "theta": yaw_of(p.orientation),
            "v": m.twist.twist.linear.x, "w": m.twist.twist.angular.z}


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
        q.x, q.y, q.z, q.w = _yaw_quat(float(g["theta"]))
        out.transforms.append(tr)
    return out


def packet_msg(data: bytes) -> UInt8MultiArray:
    m = UInt8MultiArray()
    m.data = bytes(data)
    return m


def packet_bytes(msg: UInt8MultiArray) -> bytes:
    d = msg.data
    return bytes(d) if not isinstance(d, bytes) else d


def diagnostics(t: float, statuses: list[tuple]) -> DiagnosticArray:
    """statuses: (name, level, message, {key: value}[, hardware_id]); level a DiagnosticStatus
    constant (OK, WARN, ERROR, STALE) as bytes or int; hardware_id defaults to ``socbots_sim``."""
    arr = DiagnosticArray()
    arr.header.stamp = stamp(t)
    for name, level, message, values, *hw in statuses:
        level = level if isinstance(level, bytes) else bytes([int(level)])
        s = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hw[0] if hw else "socbots_sim")
        s.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        arr.status.append(s)
    return arr


# ---- standard mirrors of the JSON sensor bundle (for rqt_plot, PlotJuggler, Foxglove, RViz) ----------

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
    q = _yaw_quat(theta)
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
