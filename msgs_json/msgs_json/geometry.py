"""Plane geometry both sides of the graph use (no ROS)."""
from __future__ import annotations

import math


def wrap_angle(a: float) -> float:
    """``a`` (rad) wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
