"""``socbots sim``: start the simulator node (the same node as ``ros2 run sim_bridge sim``)."""
from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="run the simulator node (arena, R2 drivers, radio, IR channel, /clock)",
                       description="Run the simulator node. Options map to ROS parameters; anything after --ros-args "
                       "is passed to rclpy as `ros2 run` passes it (-p name:=value, --params-file FILE, -r from:=to, "
                       "__ns); those come after the options, so they win.")
    add_arguments(p)
    p.set_defaults(func=cmd_sim)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options; one left out leaves its parameter to the params file or the node's default."""
    p.add_argument("--robots", type=int, help="number of robots, ids 1..N (default 4)")
    p.add_argument("--config", help="arena config JSON (default: the built-in arena)")
    p.add_argument("--seed", type=int, help="master seed (default 0)")
    p.add_argument("--rtf", help="real-time factor to pace at (with --lockstep: at most), or 'max' (default 1)")
    p.add_argument("--lockstep", action="store_true", default=None,
                   help="advance only when every robot answered its sensors")
    p.add_argument("--duration", type=float, help="stop after this many simulated seconds (default 0 = never)")


def sim_ros_args(args) -> list[str]:
    """``-p`` for each option given: rcl lets a later ``-p`` or ``--params-file`` (the user's) win."""
    params: dict = {}
    if args.rtf is not None:
        try:
            rtf = 0.0 if str(args.rtf).lower() == "max" else float(args.rtf)
        except ValueError:
            rtf = -1.0
        if not rtf >= 0:
            raise SystemExit("socbots sim: --rtf must be positive or 'max'")
        params["rtf"] = rtf
    for opt, name in (("robots", "robots"), ("seed", "seed"), ("duration", "duration_s"), ("config", "config")):
        if getattr(args, opt) is not None:
            params[name] = float(getattr(args, opt)) if opt == "duration" else getattr(args, opt)
    if args.lockstep:
        params["lockstep"] = "true"
    if not params:
        return []
    out = ["--ros-args"]
    for k, v in params.items():
        out += ["-p", f"{k}:={v}"]
    return out


def cmd_sim(args) -> int:
    import sys
    from sim_bridge.world import graph_robot_count_problem
    # --robots left out: the count comes from a params file or the default, and the sim node checks it
    problem = None if args.robots is None else graph_robot_count_problem(args.robots, args.config or None)
    if problem:
        print(f"socbots sim: {problem}", file=sys.stderr)
        return 2
    from sim_bridge.sim_node import run_sim
    return run_sim(sim_ros_args(args) + list(getattr(args, "ros_args", []) or []))
