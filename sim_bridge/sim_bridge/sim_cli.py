"""``socbots sim``: start the simulator node (the same node as ``ros2 run sim_bridge sim``)."""
from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="run the simulator node (arena, R2 drivers, radio, IR channel, /clock)",
                       description="Run the simulator node. Options map to ROS parameters; anything after --ros-args "
                       "is passed to rclpy as `ros2 run` passes it (-p name:=value, -r from:=to, __ns).")
    p.add_argument("--robots", type=int, default=4, help="number of robots, ids 1..N (default 4)")
    p.add_argument("--config", default="", help="arena config JSON (default: the built-in arena)")
    p.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    p.add_argument("--rtf", default="1", help="real-time factor to pace at (with --lockstep: at most), or 'max' "
                   "(default 1)")
    p.add_argument("--lockstep", action="store_true", help="advance only when every robot answered its sensors")
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many simulated seconds (0 = never)")
    p.set_defaults(func=cmd_sim)


def sim_ros_args(args) -> list[str]:
    rtf = 0.0 if str(args.rtf).lower() == "max" else float(args.rtf)
    if rtf < 0:
        raise SystemExit("socbots sim: --rtf must be positive or 'max'")
    params = {"robots": args.robots, "seed": args.seed, "rtf": rtf, "lockstep": str(bool(args.lockstep)).lower(),
              "duration_s": float(args.duration)}
    if args.config:
        params["config"] = args.config
    out = ["--ros-args"]
    for k, v in params.items():
        out += ["-p", f"{k}:={v}"]
    return out


def cmd_sim(args) -> int:
    import sys
    from sim_bridge.world import graph_robot_count_problem
    problem = graph_robot_count_problem(args.robots, args.config or None)
    if problem:
        print(f"socbots sim: {problem}", file=sys.stderr)
        return 2
    from sim_bridge.sim_node import run_sim
    extra = list(getattr(args, "ros_args", []) or [])
    if extra and extra[0] == "--ros-args":
        extra = extra[1:]
    return run_sim(sim_ros_args(args) + extra)
