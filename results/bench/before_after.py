"""Before/after of issue 13 in one run: `socbots bench sim --json` (world, then the bare-pymunk floor in the same
process) on the world of commit 97e94c3 and on this tree, alternated, twice per size.

Usage (from the repository root): python results/bench/before_after.py OLD_CHECKOUT > results/bench/before_after.json
where OLD_CHECKOUT is e.g. `git worktree add /tmp/old 97e94c3` with this tree's sim_bridge/bench_cli.py and
graph_bench.py copied in (the old bench had no floor). The old sources go first on PYTHONPATH."""
import json
import os
import subprocess
import sys

old = sys.argv[1]
sizes = [(4, 120), (32, 60)]
out = {"command": "python results/bench/before_after.py OLD_CHECKOUT", "old_commit": "97e94c3", "runs": []}
for n, secs in sizes:
    for rep in range(2):
        for which in ("before", "after"):
            env = dict(os.environ)
            if which == "before":
                env["PYTHONPATH"] = ":".join(f"{old}/{p}" for p in ("sim_bridge", "msgs_json", "learner_nodes",
                                                                    "robot_nodes"))
            res = subprocess.run(["nice", "-n", "10", sys.executable, "-m", "socbots_tools.cli", "bench", "sim",
                                  "--robots", str(n), "--seconds", str(secs), "--json", "--quiet"],
                                 env=env, capture_output=True, text=True, check=True)
            r = json.loads(res.stdout)
            out["runs"].append({"code": which, "robots": n, "seconds": secs, "repeat": rep,
                                "real_time_factor": r["real_time_factor"],
                                "cpu_real_time_factor": r["cpu_real_time_factor"],
                                "floor_real_time_factor": r["floor"]["real_time_factor"],
                                "floor_cpu_real_time_factor": r["floor"]["cpu_real_time_factor"],
                                "vs_floor": r["vs_floor"], "vs_floor_cpu": r["vs_floor_cpu"]})
            print(which, n, rep, round(r["vs_floor"], 3), round(r["vs_floor_cpu"], 3), file=sys.stderr)
print(json.dumps(out, indent=1))
