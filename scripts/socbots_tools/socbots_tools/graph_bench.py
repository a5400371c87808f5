"""``socbots bench sim --ros``: the simulator node plus N robot processes over real DDS.

Every robot process runs the test-pattern driver, which answers every sensor bundle with a
cmd_vel (and beacons over the radio), so the graph carries the full sensor and command load.
The simulator runs as fast as it can (``--rtf max``), free-running or ``--lockstep``; the figure
is the simulator's own count of simulated seconds per wall second, measured from its first tick
after every robot is up. Without ``--config``, more than 4 robots get the arena the headless bench
uses (:func:`msgs_json.arena.scaled_config`), so the two scale alike.

``--hosts N`` runs the simulator on a host of its own and spreads the robots over N more (network namespaces
on a bridge, :mod:`socbots_tools.hosts`), with the link delay, jitter and loss asked for, DDS discovery over
the subnet and UDP only (:data:`socbots_tools.hosts.HOST_DDS_ENV`). The same benchmark on one host (the
default graph: loopback discovery, shared memory) runs first in the same command, so the two figures share
the machine's load. Root only.
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

from socbots_tools.argtypes import integer, number


def run(args) -> int:
    if getattr(args, "hosts", 0):  # robots on separate hosts (network namespaces)
        return run_hosts(args)
    res = measure(args)
    if res is None:
        return 1
    if args.json:
        print(json.dumps(res))
    else:
        print(f"ROS graph, {res['robots']} robot processes, {'lockstep' if res['lockstep'] else 'free-running'}: "
              f"{res['sim_seconds']:.0f} s simulated in {res['wall_seconds']:.1f} s wall: "
              f"{res['real_time_factor']:.1f}x real time; {100 * res['answered_fraction']:.0f}% of sensor ticks answered")
    return 0


def measure(args) -> dict | None:
    """Run the graph once (``args.robots`` an int); the result dict, or None (said on stderr) if it did not finish."""
    res = run_pattern_graph(args.robots, args.seconds, args.seed, args.lockstep, args.config or "")
    if res is not None:
        res.pop("summary")
    return res


def run_pattern_graph(robots: int, seconds: float, seed: int, lockstep: bool, config: str = "",
                      place=None, extra_env: dict | None = None, on_poll=None) -> dict | None:
    """Run the simulator and ``robots`` pattern robots for ``seconds`` simulated; the benchmark dict
    (with the simulator's whole summary under ``summary``), or None (said on stderr) when the graph failed.

    ``place(name, argv) -> argv`` puts a process on a host (``ip netns exec ...``); ``extra_env`` goes to
    every process (the multi-host DDS settings); ``on_poll(graph)`` is called while it runs."""
    from socbots_tools.launcher import Graph, sim_argv, socbots_argv, wait_graph

    place = place or (lambda _name, argv: argv)
    with tempfile.TemporaryDirectory(prefix="socbots-bench-") as tmp:
        out = Path(tmp)
        summary = out / "sim.json"
        if not config:  # as the headless bench: arena, home and pucks scaled with the robots (the default for <= 4)
            from msgs_json.arena import scaled_config

            config = str(out / "arena.json")
            Path(config).write_text(json.dumps(scaled_config(robots)), encoding="utf-8")
        graph = Graph(out / "logs")
        graph.add("sim", place("sim", sim_argv(robots, seed, "max", lockstep, seconds, summary, config=config)))
        for rid in range(1, robots + 1):
            graph.add(f"robot_{rid}", place(f"robot_{rid}", socbots_argv(
                "robot", "--id", str(rid), "--behaviour", "pattern", "--ros-args", "-p", "v:=0.05", "-p", "w:=0.2",
                "-p", "beacon_period_s:=1.5")))
        sim = graph.children[0]
        cpu: dict[str, float] = {}

        def poll():
            for c in graph.children:  # each process's CPU seconds, the last value seen before it ended
                if c.alive():
                    cpu[c.name] = _cpu_seconds(c.popen.pid) or cpu.get(c.name, 0.0)
            if on_poll:
                on_poll(graph)
        wall0 = time.monotonic()
        graph.start(extra_env)
        try:
            state = wait_graph(graph, sim, timeout_wall=120 + 5 * seconds, on_poll=poll)
        finally:
            graph.stop()
        if state != "done" or not summary.exists():
            print(f"bench sim --ros: the graph did not finish ({state}); simulator log:\n{sim.tail(30)}",
                  file=sys.stderr)
            return None
        s = json.loads(summary.read_text())
    counts = s["counts"].values()
    return {"robots": robots, "ros": True, "lockstep": bool(lockstep), "sim_seconds": s["sim_seconds"],
            "wall_seconds": s["wall_seconds"], "real_time_factor": s["real_time_factor"],
            "total_wall_seconds": round(time.monotonic() - wall0, 2),
            "lockstep_timeouts": sum(c.get("lockstep_timeouts", 0) for c in counts),
            "watchdog_stops": sum(c.get("watchdog_stops", 0) for c in counts),
            # cmd_vel answers per sensor bundle published: 1.0 when every robot kept up with every tick
            "answered_fraction": round(sum(c.get("cmd_vel_received", 0) for c in counts)
                                       / max(1, s["ticks"] * robots), 3),
            # CPU seconds over each process's life (start-up included), sampled every 0.2 s
            "cpu_seconds": {"sim": round(cpu.get("sim", 0.0), 2),
                            "robot_mean": round(sum(v for k, v in cpu.items() if k != "sim") / robots, 2)},
            "summary": s}


def _cpu_seconds(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def add_arguments(p, hosts_help: str = "with --ros: spread the robots over N hosts (network namespaces; root), "
                  "the simulator on one more, and print the one-host figure beside it") -> None:
    """--hosts N, --delay-ms, --jitter-ms, --loss (see :mod:`socbots_tools.hosts`)."""
    p.add_argument("--hosts", type=integer(0), default=0, metavar="N", help=hosts_help)
    p.add_argument("--delay-ms", type=number(0.0), default=0.0, help="with --hosts: added delay per link end and "
                   "direction, ms (a host-to-host packet crosses two link ends)")
    p.add_argument("--jitter-ms", type=number(0.0), default=0.0, help="with --hosts: jitter, +- ms")
    p.add_argument("--loss", type=number(0.0, 100.0), default=0.0, help="with --hosts: loss per link end and direction, percent")


def run_on_hosts(hosts, robots: int, seconds: float, seed: int, lockstep: bool, config: str = "",
                 on_poll=None) -> dict | None:
    """The pattern graph with its processes placed on ``hosts`` (see :meth:`Hosts.placement`)."""
    from socbots_tools.hosts import HOST_DDS_ENV
    return run_pattern_graph(robots, seconds, seed, lockstep, config, place=hosts.placement(),
                             extra_env=dict(HOST_DDS_ENV), on_poll=on_poll)


def run_hosts(args) -> int:
    """``--hosts N``: the one-host figure, then the same benchmark with the robots on N hosts."""
    from socbots_tools import hosts as H
    if args.hosts < 1:
        print("bench sim --hosts: N must be >= 1", file=sys.stderr)
        return 2
    try:
        link = H.Link(args.delay_ms, args.jitter_ms, args.loss)
    except H.HostsError as exc:
        print(f"bench sim --hosts: {exc}", file=sys.stderr)
        return 2
    why = H.impairment_unavailable() if link.impaired() else H.unavailable()
    if why:
        print(f"bench sim --hosts: {why}", file=sys.stderr)
        return 2
    one = run_pattern_graph(args.robots, args.seconds, args.seed, args.lockstep, args.config or "")
    if one is None:
        return 1
    prefix = f"sbb{os.getpid()}"
    H.down_stale("sbb")
    try:
        hosts = H.up(args.hosts + 1, prefix, link=link, seed=args.seed)
        before = H.port_counters(prefix, 0)
        many = run_on_hosts(hosts, args.robots, args.seconds, args.seed, args.lockstep, args.config or "")
        after = H.port_counters(prefix, 0)
        info = hosts.to_dict()
    except H.HostsError as exc:
        print(f"bench sim --hosts: {exc}", file=sys.stderr)
        return 2
    finally:
        H.down(prefix)
    if many is None:
        return 1
    keys = ("sim_seconds", "wall_seconds", "real_time_factor", "answered_fraction", "lockstep_timeouts",
            "watchdog_stops", "total_wall_seconds", "cpu_seconds")
    res = {"robots": args.robots, "ros": True, "lockstep": bool(args.lockstep), "seed": args.seed,
           "hosts": args.hosts, "link": {"delay_ms": link.delay_ms, "jitter_ms": link.jitter_ms,
                                         "loss_pct": link.loss_pct}, "impairment": info["backend"],
           "dds": dict(H.HOST_DDS_ENV),
           "one_host": {k: one[k] for k in keys}, "multi_host": {k: many[k] for k in keys}}
    # what crossed the simulator's link (start-up and discovery included), per simulated second
    res["sim_link_per_sim_s"] = {k: round((after[k] - before[k]) / max(1e-9, many["sim_seconds"]), 1) for k in before}
    if args.json:
        print(json.dumps(res))
    else:
        mode = "lockstep" if args.lockstep else "free-running"
        print(f"ROS graph, {args.robots} pattern robots, {mode}, {args.seconds:g} s simulated; "
              f"{args.hosts} robot hosts + 1 simulator host, link {link.delay_ms:g} ms +- {link.jitter_ms:g} ms, "
              f"{link.loss_pct:g} % loss ({info['backend']})")
        print(f"{'':12} {'rtf':>7} {'answered':>9} {'timeouts':>9} {'watchdog':>9}")
        for name, r in (("one host", one), ("multi-host", many)):
            print(f"{name:12} {r['real_time_factor']:7.2f} {r['answered_fraction']:9.3f} {r['lockstep_timeouts']:9d} "
                  f"{r['watchdog_stops']:9d}")
        link_s = res["sim_link_per_sim_s"]
        print(f"simulator's link per simulated second: {link_s['from_host_bytes'] / 1e3:.1f} kB out, "
              f"{link_s['to_host_bytes'] / 1e3:.1f} kB in")
    return 0
