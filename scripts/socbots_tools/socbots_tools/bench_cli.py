"""``socbots bench sim``: how fast the simulator runs, as a ratio to real time.

Headless (default): one :class:`sim_bridge.world.World` with N robots driven by a cheap
wandering controller that uses the IR ranges, cycles the gripper and broadcasts one radio
packet per second, so every sensor runs at its rate. The arena is scaled with
:func:`msgs_json.arena.scaled_config` when N robots would not fit the default home.
``--ros`` hands over to :func:`socbots_tools.graph_bench.run` (the sim node over DDS).

Prints one JSON object with ``--json``: robots, sim_seconds, wall_seconds,
real_time_factor (sim_seconds / wall_seconds), cpu_seconds and cpu_real_time_factor (the
same against this process's CPU time, steadier on a shared machine), and details. Times
cover stepping and the controller only (not building the world).
"""
from __future__ import annotations

import argparse
import json
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="benchmarks (simulation speed as a ratio to real time)",
                              description="Benchmarks. Figures are noisy on a shared machine; compare ratios from one run.")
    sub = p.add_subparsers(dest="bench_target", metavar="TARGET")
    s = sub.add_parser("sim", help="simulated seconds per wall second of the world (headless, or the ROS graph with --ros)")
    s.add_argument("--robots", type=int, default=4, help="number of robots (default 4)")
    s.add_argument("--seconds", type=float, default=60.0, help="simulated seconds to run (default 60)")
    s.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    s.add_argument("--config", default=None, help="arena config JSON (default: the built-in arena, scaled for many robots)")
    s.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    s.add_argument("--ros", action="store_true", help="benchmark the sim node and robot nodes over DDS instead")
    s.add_argument("--lockstep", action="store_true", help="with --ros: lockstep clock (the sim waits for every robot)")
    from socbots_tools.graph_bench import add_arguments as add_hosts_arguments  # --hosts N, --delay-ms, --loss
    add_hosts_arguments(s)
    s.add_argument("--no-controller", action="store_true", help="headless: robots get one constant command, no controller")
    s.add_argument("--profile", type=int, default=0, metavar="N",
                   help="headless: run under cProfile and print the top N functions to stderr")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_run)
    from socbots_tools.language_cli import register_bench  # `socbots bench language` = `socbots language bench`
    register_bench(sub, "language")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _run(args: argparse.Namespace) -> int:
    if args.robots < 1 or args.seconds <= 0:
        print("bench sim: --robots must be >= 1 and --seconds > 0", file=sys.stderr)
        return 2
    if args.hosts and not args.ros:
        print("bench sim: --hosts needs --ros (it places the graph's processes on hosts)", file=sys.stderr)
        return 2
    if args.ros:
        try:
            from socbots_tools import graph_bench  # the graph benchmark (sim node + robot nodes over DDS)
        except ModuleNotFoundError as exc:
            if exc.name != "socbots_tools.graph_bench":
                raise
            print("bench sim --ros: socbots_tools.graph_bench is not available in this build", file=sys.stderr)
            return 2
        return int(graph_bench.run(args) or 0)
    if args.profile:
        import cProfile
        import io
        import pstats

        prof = cProfile.Profile()
        prof.enable()
        out = run_headless(args.robots, args.seconds, args.seed, args.config, not args.no_controller, args.quiet)
        prof.disable()
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(args.profile)
        print(buf.getvalue(), file=sys.stderr)
    else:
        out = run_headless(args.robots, args.seconds, args.seed, args.config, not args.no_controller, args.quiet)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{out['robots']} robots, {out['sim_seconds']:.1f} s simulated in {out['wall_seconds']:.2f} s wall: "
              f"{out['real_time_factor']:.1f}x real time")
    return 0


def run_headless(n_robots: int, seconds: float, seed: int = 0, config=None, controller: bool = True,
                 quiet: bool = True) -> dict:
    """Run the headless world for ``seconds`` of simulated time; return the benchmark dict."""
    import math
    import time

    from sim_bridge.world import World
    from msgs_json.arena import load_config, scaled_config

    if config is None:
        cfg = load_config() if n_robots <= 4 else scaled_config(n_robots)
    else:
        cfg = load_config(config, n_robots)
    world = World(cfg, n_robots=n_robots, seed=seed)
    n_ticks = int(math.ceil(seconds / world.control_dt - 1e-9))
    rb = world.config["robot"]
    vmax, wmax = rb["max_speed"], rb["max_angular_speed"]
    bar = None
    if not quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=n_ticks, desc=f"bench sim {n_robots} robots", unit="tick", file=sys.stderr, mininterval=0.5)
    if not controller:
        for rid in world.robot_ids:
            world.set_cmd_vel(rid, 0.8 * vmax, 0.3 * wmax)
    n_sensor_msgs = n_fixes = n_rx = 0
    t0 = time.perf_counter()
    c0 = time.process_time()
    tick = None
    for k in range(n_ticks):
        tick = world.step()
        n_sensor_msgs += len(tick.sensors)
        n_fixes += len(tick.positions)
        if controller:
            for rid, s in tick.sensors.items():
                ir = s["ir"]
                front = min(ir[0], ir[1], ir[7])
                if front < 0.25 or any(s["bump"]):
                    world.set_cmd_vel(rid, 0.0, wmax if ir[1] >= ir[7] else -wmax)
                else:
                    world.set_cmd_vel(rid, vmax, 0.2 * wmax * math.sin(0.05 * k + rid))
                if k % 20 == rid % 20:
                    bb = s["break_beam"][0]
                    world.set_gripper(rid, {"grip": "close", "lift": "up"} if bb else {"grip": "open", "lift": "down"})
                if k % 10 == rid % 10:
                    world.radio_send(rid, bytes([0x10 | (rid & 0x0F), 0, 0, 0, 0, 0]))
            for msgs in tick.radio_rx.values():
                n_rx += len(msgs)
        if bar is not None:
            bar.update(1)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    if bar is not None:
        bar.close()
    sim = n_ticks * world.control_dt
    return {
        "bench": "sim", "mode": "headless", "robots": n_robots, "pucks": world.n_pucks, "seed": seed,
        "sim_seconds": sim, "wall_seconds": wall, "real_time_factor": sim / wall if wall > 0 else float("inf"),
        "cpu_seconds": cpu, "cpu_real_time_factor": sim / cpu if cpu > 0 else float("inf"),
        "physics_dt": world.physics_dt, "control_dt": world.control_dt, "ticks": n_ticks,
        "controller": controller, "sensor_bundles": n_sensor_msgs, "position_fixes": n_fixes, "radio_rx": n_rx,
        "grasps": sum(s["grasps"] for s in world.stats.values()), "pucks_at_home": world.pucks_at_home(),
        "arena": [world.config["arena"]["width"], world.config["arena"]["height"]],
    }
