"""The simulator node's command-line options (``ros2 run sim_bridge sim`` and ``socbots sim``), as ROS parameters."""
from __future__ import annotations

import argparse

from msgs_json.seeding import master_seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options; one left out leaves its parameter to the params file or the node's default."""
    p.add_argument("--robots", type=int, help="number of robots, ids 1..N (default 4)")
    p.add_argument("--config", help="arena config JSON (default: the built-in arena)")
    p.add_argument("--seed", type=master_seed, help="master seed (default 0)")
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
