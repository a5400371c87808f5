"""A node's side of its clock (rclpy): which clock a node reads, and ``use_sim_time`` fixed at start.

``use_sim_time`` changed while a node runs swaps its time base between simulated and wall-clock seconds, and
rclpy's TimeSource then drops its /clock subscription and makes a new one: the /clock guard
(:mod:`msgs_json.clock_guard`), which wraps the first one's callback, would no longer stand in front of it.
:func:`pin_use_sim_time` makes the parameter read-only once the node is built (rclpy's own descriptor flag, so
``ros2 param describe`` shows it and ``ros2 param set`` / ``socbots param set`` fail with "Trying to set a
read-only parameter: use_sim_time"). The command line, a params file and ``parameter_overrides`` still set it at
start: ``--ros-args -p use_sim_time:=false``.
"""
from __future__ import annotations

import copy

USE_SIM_TIME = "use_sim_time"
FIXED_NOTE = ("fixed while the node runs (its clock, timers and checkpoints follow one time source; a change would "
              "also drop the /clock guard); set it at start with --ros-args -p use_sim_time:=...")


def clock_kind(node) -> str:
    """"sim" while the node's clock follows /clock, else "wall"."""
    return "sim" if node.get_clock().ros_time_is_active else "wall"


def now_s(node) -> float:
    return node.get_clock().now().nanoseconds * 1e-9


def pin_use_sim_time(node) -> None:
    """Make ``use_sim_time`` read-only on ``node`` from now on (its value stays what it was started with)."""
    d = copy.copy(node.describe_parameter(USE_SIM_TIME))
    if d.read_only:
        return
    d.read_only = True
    d.description = f"{d.description}; {FIXED_NOTE}" if d.description else f"use simulated time (/clock): {FIXED_NOTE}"
    node.set_descriptor(USE_SIM_TIME, d)
