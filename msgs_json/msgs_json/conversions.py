"""Conversions between plain data and the ROS messages both sides of the graph use (poses, packets, diagnostics).

The simulator's own mirrors (scan, battery, markers, /tf) are in :mod:`sim_bridge.conversions`.
"""
from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped
from std_msgs.msg import UInt8MultiArray

from msgs_json.geometry import fix_yaw

MAP_FRAME = "map"


def base_frame(robot_id: int) -> str:
    """The robot's body frame (REP 105 base_link, prefixed per robot as tf2 multi-robot setups do)."""
    return f"robot_{robot_id}/base_link"


def stamp(t: float) -> Time:
    sec = int(math.floor(t))
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def yaw_quat(theta: float):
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
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = yaw_quat(float(fix["theta"]))
    cov = [0.0] * 36
    vx, vy, vt = (float(c) for c in fix.get("cov", (0.0, 0.0, 0.0)))
    cov[0], cov[7], cov[35] = vx, vy, vt
    cov[14] = cov[21] = cov[28] = 1e6  # z, roll, pitch: not measured
    m.pose.covariance = cov
    return m


def pose_to_fix(m: PoseWithCovarianceStamped) -> dict:
    p = m.pose.pose
    c = m.pose.covariance
    # the heading as the world gave it: rounded as the world rounds it (fix_yaw), the quaternion's error is gone
    return {"x": p.position.x, "y": p.position.y, "theta": fix_yaw(yaw_of(p.orientation)), "cov": [c[0], c[7], c[35]]}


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
