"""``socbots sim``: start the simulator node (the same node as ``ros2 run sim_bridge sim``)."""
from __future__ import annotations

import argparse

from sim_bridge.sim_args import add_arguments


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="run the simulator node (arena, R2 drivers, radio, IR channel, /clock)",
                       description="Run the simulator node. Options map to ROS parameters; anything after --ros-args "
                       "is passed to rclpy as `ros2 run` passes it (-p name:=value, --params-file FILE, -r from:=to, "
                       "__ns); those come after the options, so they win.")
    add_arguments(p)
    p.set_defaults(func=_sim)


def _sim(args) -> int:
    from sim_bridge.sim_node import cmd_sim
    return cmd_sim(args)
