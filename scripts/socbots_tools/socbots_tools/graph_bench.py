"""``socbots bench sim --ros``: the simulator node plus N robot processes over real DDS.

Every robot process runs the test-pattern driver, which answers every sensor bundle with a
cmd_vel (and beacons over the radio), so the graph carries the full sensor and command load.
The simulator runs as fast as it can (``--rtf max``), free-running or ``--lockstep``; the figure
is the simulator's own count of simulated seconds per wall second, measured from its first tick
after every robot is up. Without ``--config``, more than 4 robots get the arena the headless bench
uses (:func:`msgs_json.arena.scaled_config`), so the two scale alike.
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path


def run(args) -> int:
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
    from socbots_tools.launcher import Graph, sim_argv, socbots_argv, wait_graph

    with tempfile.TemporaryDirectory(prefix="socbots-bench-") as tmp:
        out = Path(tmp)
        summary = out / "sim.json"
        graph = Graph(out / "logs")
        config = args.config or ""
        if not config and args.robots > 4:  # as the headless bench: arena, home and pucks scaled with the robots
            from msgs_json.arena import scaled_config

            config = str(out / "arena.json")
            Path(config).write_text(json.dumps(scaled_config(args.robots)), encoding="utf-8")
        sim = graph.add("sim", sim_argv(args.robots, args.seed, "max", args.lockstep, args.seconds, summary,
                                        config=config))
        for rid in range(1, args.robots + 1):
            graph.add(f"robot_{rid}", socbots_argv("robot", "--id", str(rid), "--behaviour", "pattern",
                                                   "--ros-args", "-p", "v:=0.05", "-p", "w:=0.2",
                                                   "-p", "beacon_period_s:=1.5"))
        wall0 = time.monotonic()
        graph.start()
        try:
            state = wait_graph(graph, sim, timeout_wall=120 + 5 * args.seconds)
        finally:
            graph.stop()
        if state != "done" or not summary.exists():
            print(f"bench sim --ros: the graph did not finish ({state}); simulator log:\n{graph.children[0].tail(30)}",
                  file=sys.stderr)
            return None
        s = json.loads(summary.read_text())
    res = {"robots": args.robots, "ros": True, "lockstep": bool(args.lockstep), "sim_seconds": s["sim_seconds"],
           "wall_seconds": s["wall_seconds"], "real_time_factor": s["real_time_factor"],
           "total_wall_seconds": round(time.monotonic() - wall0, 2),
           "lockstep_timeouts": sum(c.get("lockstep_timeouts", 0) for c in s["counts"].values()),
           "watchdog_stops": sum(c.get("watchdog_stops", 0) for c in s["counts"].values()),
           # cmd_vel answers per sensor bundle published: 1.0 when every robot kept up with every tick
           "answered_fraction": round(sum(c.get("cmd_vel_received", 0) for c in s["counts"].values())
                                      / max(1, s["ticks"] * args.robots), 3)}
    return res
