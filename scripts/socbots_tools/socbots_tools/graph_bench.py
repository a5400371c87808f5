"""``socbots bench sim --ros``: the simulator node plus N robot processes over real DDS.

Every robot process runs the test-pattern driver, which answers every sensor bundle with a
cmd_vel (and beacons over the radio), so the graph carries the full sensor and command load.
The simulator runs as fast as it can (``--rtf max``), free-running or ``--lockstep``; the figure
is the simulator's own count of simulated seconds per wall second, measured from its first tick
after every robot is up.
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path


def run(args) -> int:
    if getattr(args, "hosts", 0):
        from socbots_tools import hosts_bench  # robots on separate hosts (network namespaces)
        return hosts_bench.run(args)
    res = run_pattern_graph(args.robots, args.seconds, args.seed, args.lockstep, args.config or "")
    if res is None:
        return 1
    res.pop("summary")
    if args.json:
        print(json.dumps(res))
    else:
        print(f"ROS graph, {res['robots']} robot processes, {'lockstep' if res['lockstep'] else 'free-running'}: "
              f"{res['sim_seconds']:.0f} s simulated in {res['wall_seconds']:.1f} s wall: "
              f"{res['real_time_factor']:.1f}x real time; {100 * res['answered_fraction']:.0f}% of sensor ticks answered")
    return 0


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
        if not config and robots > 4:  # the default home parks 4 robots: the arena scaled as headless does
            from msgs_json.arena import scaled_config
            config = str(out / "arena.json")
            Path(config).write_text(json.dumps(scaled_config(robots)))
        graph = Graph(out / "logs")
        graph.add("sim", place("sim", sim_argv(robots, seed, "max", lockstep, seconds, summary, config=config)))
        for rid in range(1, robots + 1):
            graph.add(f"robot_{rid}", place(f"robot_{rid}", socbots_argv(
                "robot", "--id", str(rid), "--behaviour", "pattern", "--ros-args", "-p", "v:=0.05", "-p", "w:=0.2",
                "-p", "beacon_period_s:=1.5")))
        sim = graph.children[0]
        wall0 = time.monotonic()
        graph.start(extra_env)
        try:
            state = wait_graph(graph, sim, timeout_wall=120 + 5 * seconds,
                               on_poll=(lambda: on_poll(graph)) if on_poll else None)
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
            "summary": s}
