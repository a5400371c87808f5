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

``socbots bench floor``: the physics floor. The same bodies as the world (a :class:`World` built from the same
config and seed: robot discs with their fingers and drive joints, pucks with their floor-friction joints, walls),
stepped with bare ``Space.step`` at the same physics step for the same simulated time, with no sensing, no
gripper or radio and no controller: each robot's drive gets one constant command, applied to its control body
once per control tick. Its real-time factor is what pymunk alone costs; ``bench sim`` runs it after the world
in the same process (unless ``--no-floor``) and reports ``vs_floor``, the world's real-time factor over the
floor's (wall and CPU).

``--robots 4,8,16`` runs each size in turn and prints one JSON object with a ``runs`` list; ``--plot FILE``
draws the real-time factor per size (matplotlib PNG). ``--profile [FILE]`` (headless) writes a pyinstrument
profile of the run (text, or HTML when FILE ends in .html).
"""
from __future__ import annotations

import argparse
import json
import sys

from socbots_tools.argtypes import COUNT, POSITIVE, SEED


def _robot_list(text: str) -> list[int]:
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--robots takes a number or a comma-separated list (4,8,16), got {text!r}")
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"--robots: every size must be >= 1, got {text!r}")
    return sizes


def _common(s) -> None:
    s.add_argument("--robots", type=_robot_list, default=[4],
                   help="number of robots, or a comma-separated list of sizes run one after the other (default 4)")
    s.add_argument("--seconds", type=POSITIVE, default=60.0,
                   help="simulated seconds to run, at least one control tick (default 60)")
    s.add_argument("--seed", type=SEED, default=0, help="master seed (default 0)")
    s.add_argument("--config", default=None, help="arena config JSON (default: the built-in arena, scaled for many robots)")
    s.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    s.add_argument("--quiet", action="store_true", help="no progress bar")


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="benchmarks (simulation speed as a ratio to real time)",
                              description="Benchmarks. Figures are noisy on a shared machine; compare ratios from one run.")
    sub = p.add_subparsers(dest="bench_target", metavar="TARGET")
    s = sub.add_parser("sim", help="simulated seconds per wall second of the world (headless, or the ROS graph with --ros)",
                       description="Simulated seconds per wall second of the headless world (and, headless, its ratio "
                                   "to the bare-pymunk floor measured right after it), or of the ROS graph (--ros).")
    _common(s)
    s.add_argument("--ros", action="store_true", help="benchmark the sim node and robot nodes over DDS instead")
    s.add_argument("--lockstep", action="store_true", help="with --ros: lockstep clock (the sim waits for every robot)")
    from socbots_tools.graph_bench import add_arguments as add_hosts_arguments  # --hosts N, --delay-ms, --loss
    add_hosts_arguments(s)
    s.add_argument("--no-controller", action="store_true", help="headless: robots get one constant command, no controller")
    s.add_argument("--no-floor", action="store_true",
                   help="headless: do not run the bare-pymunk floor after the world (no vs_floor in the output)")
    s.add_argument("--profile", nargs="?", const="", default=None, metavar="FILE",
                   help="headless: profile the run with pyinstrument and write the profile to FILE (text; HTML if FILE "
                        "ends in .html; default profile-sim-<robots>.txt)")
    s.add_argument("--plot", default=None, metavar="PNG",
                   help="draw the real-time factor per robot count into this PNG (matplotlib)")
    s.set_defaults(func=_run)
    f = sub.add_parser("floor", help="the physics floor: the world's bodies in bare pymunk, no sensing",
                       description="Steps the world's bodies (same config, seed, shapes, masses, friction, joints, "
                                   "physics step) with bare Space.step for the same simulated time, no sensing, no "
                                   "gripper, radio or controller; one constant drive command per robot applied once "
                                   "per control tick. Reports its real-time factor.")
    _common(f)
    f.add_argument("--pucks", type=COUNT, default=None,
                   help="override the puck count (default: the world's, 24 in the default arena, scaled with the robots)")
    f.set_defaults(func=_run_floor)
    from socbots_tools.language_cli import register_bench  # `socbots bench language` = `socbots language bench`
    register_bench(sub, "language")
    lang = sub.choices["language"]
    lang.add_argument("--profile", nargs="?", const="", default=None, metavar="FILE",
                      help="profile the benchmark with pyinstrument and write the profile to FILE (text; HTML if FILE "
                           "ends in .html; default profile-language.txt)")
    lang.set_defaults(func=_profiled(lang.get_default("func"), "profile-language.txt"))
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _profiled(func, default_name: str):
    """``func(args)``, under pyinstrument when ``args.profile`` is set (the profile goes to a file)."""
    def run(args):
        if getattr(args, "profile", None) is None:
            return func(args)
        with _Profile(args.profile or default_name):
            return func(args)
    return run


class _Profile:
    """Context manager: pyinstrument around a block, the profile written to ``path`` at the end."""

    def __init__(self, path: str):
        self.path = path

    def __enter__(self):
        try:
            from pyinstrument import Profiler
        except ModuleNotFoundError:
            raise SystemExit("bench --profile needs pyinstrument (pip install 'socbots[test]' or pip install pyinstrument)")
        self.prof = Profiler(interval=0.0005)
        self.prof.start()
        return self

    def __exit__(self, *exc):
        from pathlib import Path

        self.prof.stop()
        path = Path(self.path)
        if path.parent != Path(""):
            path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".html":
            path.write_text(self.prof.output_html(), encoding="utf-8")
        else:
            path.write_text(self.prof.output_text(unicode=False, color=False, show_all=False), encoding="utf-8")
        print(f"bench: profile written to {path}", file=sys.stderr)
        return False


def _check(args) -> bool:
    """Refuse, in one line before anything runs, an arena config no run would take (``--config``, or the puck
    count of ``bench floor --pucks``) and a ``--seconds`` shorter than one control tick (no tick: no rate)."""
    from msgs_json.arena import ConfigError

    cmd = f"bench {args.bench_target}"
    for n in args.robots:
        try:
            cfg = _world_config(n, args.config, getattr(args, "pucks", None))
        except ConfigError as exc:
            print(f"{cmd}: --config: {exc}" if args.config else f"{cmd}: {exc}", file=sys.stderr)
            return False
        tick = cfg["physics"]["control_dt"]
        if args.seconds < tick:
            print(f"{cmd}: --seconds must be at least one control tick ({tick:g} s), got {args.seconds:g}",
                  file=sys.stderr)
            return False
    return True


def _run(args: argparse.Namespace) -> int:
    if not _check(args):
        return 2
    if args.hosts and (not args.ros or len(args.robots) > 1):
        print("bench sim: --hosts needs --ros and one robot count (it places one graph's processes on hosts)",
              file=sys.stderr)
        return 2
    headless_only = [o for o, v in (("--no-controller", args.no_controller), ("--no-floor", args.no_floor),
                                    ("--profile", args.profile is not None)) if v]
    if args.ros and headless_only:
        print(f"bench sim --ros: {', '.join(headless_only)} apply to the headless world only", file=sys.stderr)
        return 2
    if args.ros and args.plot and len(args.robots) == 1:
        print("bench sim --ros: --plot draws the real-time factor per robot count; give several (--robots 4,8)",
              file=sys.stderr)
        return 2
    if args.ros:
        try:
            from socbots_tools import graph_bench  # the graph benchmark (sim node + robot nodes over DDS)
        except ModuleNotFoundError as exc:
            if exc.name != "socbots_tools.graph_bench":
                raise
            print("bench sim --ros: socbots_tools.graph_bench is not available in this build", file=sys.stderr)
            return 2
        sizes = args.robots
        from msgs_json.arena import graph_robot_count_problem

        for n in sizes:  # say so before starting anything, not after the first sizes ran
            why = graph_robot_count_problem(n, args.config or _world_config(n))
            if why:
                print(f"bench sim --ros: {why}", file=sys.stderr)
                return 2
        if len(sizes) == 1:
            args.robots = sizes[0]
            return int(graph_bench.run(args) or 0)
        runs = []
        for n in sizes:
            one = argparse.Namespace(**{**vars(args), "robots": n, "json": True})
            res = graph_bench.measure(one)
            if res is None:
                return 1
            runs.append(res)
        return _emit_runs(args, runs)
    runs = []
    for n in args.robots:
        if args.profile is not None:
            name = args.profile or f"profile-sim-{n}.txt"
            if args.profile and len(args.robots) > 1:
                from pathlib import Path

                pp = Path(args.profile)
                name = str(pp.with_name(f"{pp.stem}-{n}{pp.suffix}"))
        else:
            name = None
        out = run_headless(n, args.seconds, args.seed, args.config, not args.no_controller, args.quiet, profile=name)
        if not args.no_floor:
            fl = run_floor(n, args.seconds, args.seed, args.config)
            out["floor"] = {k: fl[k] for k in ("wall_seconds", "real_time_factor", "cpu_seconds", "cpu_real_time_factor")}
            out["vs_floor"] = out["real_time_factor"] / fl["real_time_factor"]
            out["vs_floor_cpu"] = out["cpu_real_time_factor"] / fl["cpu_real_time_factor"]
        runs.append(out)
    if len(runs) == 1 and args.plot is None:
        out = runs[0]
        if args.json:
            print(json.dumps(out))
        else:
            print(_line(out))
        return 0
    return _emit_runs(args, runs)


def _line(out: dict) -> str:
    if out.get("ros"):
        return (f"ROS graph, {out['robots']} robot processes, {'lockstep' if out['lockstep'] else 'free-running'}: "
                f"{out['real_time_factor']:.1f}x real time; {100 * out['answered_fraction']:.0f}% of sensor ticks answered")
    text = (f"{out['robots']} robots, {out['sim_seconds']:.1f} s simulated in {out['wall_seconds']:.2f} s wall: "
            f"{out['real_time_factor']:.1f}x real time")
    if "vs_floor" in out:
        text += (f"; bare-pymunk floor {out['floor']['real_time_factor']:.1f}x; world/floor {out['vs_floor']:.3f} "
                 f"(CPU {out['vs_floor_cpu']:.3f})")
    return text


def _emit_runs(args, runs: list[dict]) -> int:
    obj = {"bench": "sim", "mode": "ros" if args.ros else "headless", "lockstep": bool(getattr(args, "lockstep", False)),
           "seconds": args.seconds, "seed": args.seed, "sizes": [r["robots"] for r in runs],
           "real_time_factor": [r["real_time_factor"] for r in runs], "runs": runs}
    if all("cpu_real_time_factor" in r for r in runs):
        obj["cpu_real_time_factor"] = [r["cpu_real_time_factor"] for r in runs]
    if all("vs_floor" in r for r in runs):
        obj["vs_floor"] = [r["vs_floor"] for r in runs]
        obj["vs_floor_cpu"] = [r["vs_floor_cpu"] for r in runs]
    if args.plot:
        _plot(obj, args.plot)
        obj["plot"] = args.plot
    if args.json:
        print(json.dumps(obj))
    else:
        for r in runs:
            print(_line(r))
    return 0


def _plot(obj: dict, path: str) -> None:
    """Real-time factor against robot count, log-log: per CPU second (steady on a shared machine) and per wall
    second, with the floor's when it was measured, each world point labelled with its CPU ratio to the floor."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    sizes, runs = obj["sizes"], obj["runs"]
    if obj["mode"] == "ros":
        label = "ROS graph" + (", lockstep" if obj["lockstep"] else ", free-running")
        ax.plot(sizes, obj["real_time_factor"], "o-", color="C0", label=f"{label} (per wall s)")
    else:
        ax.plot(sizes, obj["cpu_real_time_factor"], "o-", color="C0",
                label="headless world (per CPU s; labels: CPU ratio to the floor)")
        ax.plot(sizes, obj["real_time_factor"], "o:", color="C0", alpha=0.5, label="headless world (per wall s)")
        if "vs_floor" in obj:
            ax.plot(sizes, [r["floor"]["cpu_real_time_factor"] for r in runs], "s-", color="C1",
                    label="bare-pymunk floor (per CPU s)")
            ax.plot(sizes, [r["floor"]["real_time_factor"] for r in runs], "s:", color="C1", alpha=0.5,
                    label="bare-pymunk floor (per wall s)")
            for n, r in zip(sizes, runs):
                ax.annotate(f"{r['vs_floor_cpu']:.2f}", (n, r["cpu_real_time_factor"]), textcoords="offset points",
                            xytext=(-6, -14), fontsize=8, color="C0")
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.text(sizes[0], 1.05, "real time", fontsize=7, color="grey")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(sizes)
    ax.set_xticklabels([str(n) for n in sizes])
    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.yaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax.yaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.set_xlabel("robots (arena and pucks scaled with them)" if obj["mode"] != "ros" else "robot processes")
    ax.set_ylabel("simulated s per second")
    ax.set_title(f"socbots bench sim{' --ros' if obj['mode'] == 'ros' else ''}: {obj['seconds']:g} s simulated "
                 "per size, one run", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _world_config(n_robots: int, config=None, pucks: int | None = None) -> dict:
    """The validated arena config of a run (``pucks``: the puck count instead); ConfigError naming the problem."""
    from msgs_json.arena import load_config, scaled_config

    # scaled_config(n) is the default arena for n <= 4
    cfg = scaled_config(n_robots) if config is None else load_config(config, n_robots)
    if pucks is not None:
        cfg["pucks"]["count"] = pucks
        cfg = load_config(cfg, n_robots)
    return cfg


def _run_floor(args: argparse.Namespace) -> int:
    if not _check(args):
        return 2
    runs = [run_floor(n, args.seconds, args.seed, args.config, args.pucks) for n in args.robots]
    if len(runs) == 1:
        print(json.dumps(runs[0]) if args.json else
              f"floor, {runs[0]['robots']} robots + {runs[0]['pucks']} pucks: {runs[0]['real_time_factor']:.1f}x real time")
    elif args.json:
        print(json.dumps({"bench": "floor", "sizes": [r["robots"] for r in runs],
                          "real_time_factor": [r["real_time_factor"] for r in runs], "runs": runs}))
    else:
        for r in runs:
            print(f"floor, {r['robots']} robots + {r['pucks']} pucks: {r['real_time_factor']:.1f}x real time")
    return 0


def run_floor(n_robots: int, seconds: float, seed: int = 0, config=None, pucks: int | None = None) -> dict:
    """Bare pymunk with the world's bodies for ``seconds`` simulated; return the benchmark dict.

    The Space is the one a :class:`World` builds (same bodies, shapes, joints, solver and sleeping settings);
    nothing of the world runs but ``Space.step``, and each robot's kinematic drive body gets the constant
    command (0.8 of top speed, 0.3 of top turn rate) along the robot's heading once per control tick."""
    import math
    import time

    from sim_bridge.world import World

    world = World(_world_config(n_robots, config, pucks), n_robots=n_robots, seed=seed)
    rb = world.config["robot"]
    v, w = 0.8 * rb["max_speed"], 0.3 * rb["max_angular_speed"]
    space, dt, n_sub = world.space, world.physics_dt, world._n_sub
    n_ticks = int(math.ceil(seconds / world.control_dt - 1e-9))
    drives = [(r.body, r.control) for r in world._robots]
    step = space.step
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_ticks):
        for body, control in drives:
            a = body.angle
            control.velocity = (v * math.cos(a), v * math.sin(a))
            control.angular_velocity = w
        for _ in range(n_sub):
            step(dt)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    sim = n_ticks * world.control_dt
    return {"bench": "floor", "robots": n_robots, "pucks": world.n_pucks, "seed": seed, "sim_seconds": sim,
            "wall_seconds": wall, "real_time_factor": sim / wall if wall > 0 else float("inf"),
            "cpu_seconds": cpu, "cpu_real_time_factor": sim / cpu if cpu > 0 else float("inf"),
            "physics_dt": dt, "ticks": n_ticks,
            "arena": [world.config["arena"]["width"], world.config["arena"]["height"]]}


def run_headless(n_robots: int, seconds: float, seed: int = 0, config=None, controller: bool = True,
                 quiet: bool = True, profile: str | None = None) -> dict:
    """Run the headless world for ``seconds`` of simulated time; return the benchmark dict.

    With ``profile`` (a file name) the timed loop, and only it, runs under pyinstrument."""
    import contextlib

    import math
    import time

    from sim_bridge.world import World

    world = World(_world_config(n_robots, config), n_robots=n_robots, seed=seed)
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
    prof = _Profile(profile) if profile else contextlib.nullcontext()
    prof.__enter__()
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
    prof.__exit__(None, None, None)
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
