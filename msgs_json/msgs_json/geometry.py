"""Plane geometry both sides of the graph use (no ROS)."""
from __future__ import annotations

import math


def wrap_angle(a: float) -> float:
    """``a`` (rad) wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def fix_yaw(a: float) -> float:
    """The heading a position fix carries: ``a`` wrapped into (-pi, pi) and rounded to 1e-9 rad.

    A fix travels as a PoseWithCovarianceStamped, whose heading is a quaternion, and yaw -> quaternion -> yaw is
    not exact in floating point. Rounded on both sides (the world's fix, and the robot's reading of the message),
    the heading a robot over DDS reads is bit for bit the one a headless robot gets, so one seed gives one run.
    A heading that is not finite comes back not finite (NaN), for the reader to reject.
    """
    if not math.isfinite(a):
        return math.nan
    y = round(wrap_angle(a), 9)
    if not -math.pi < y < math.pi:  # rounding went past +-pi: once more round lands inside
        y = round(wrap_angle(y), 9)
    return y
