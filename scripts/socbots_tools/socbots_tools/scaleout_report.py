"""The table of results/scaleout: A_dov learning on one host and across hosts under link delay and loss.

    python -m socbots_tools.scaleout_report results/scaleout > results/scaleout/table.md

Reads ``<folder>/<condition>/learn_ros_A_dov.json`` (``socbots forage learn --ros ... --out``) for the
conditions in :data:`CONDITIONS` that exist, and prints one Markdown table row per condition.
"""
from __future__ import annotations

import json
import math
import statistics
import sys
from pathlib import Path

CONDITIONS = [  # folder, label
    ("one_host", "one host (default graph: loopback, shared memory)"),
    ("hosts_0ms", "5 hosts, no added delay"),
    ("hosts_20ms", "5 hosts, 20 ms per link end"),
    ("hosts_loss5", "5 hosts, 5 % loss per link end"),
    ("hosts_20ms_loss5", "5 hosts, 20 ms and 5 % loss per link end"),
    ("one_host_repeat", "one host again (the same command: run-to-run spread)"),
]


def _mean_sd(xs: list[float]) -> str:
    if not xs:
        return "-"
    sd = statistics.stdev(xs) if len(xs) > 1 else 0.0
    return f"{statistics.mean(xs):.3f} ± {sd / math.sqrt(len(xs)):.3f}"


def rows(folder: Path) -> list[dict]:
    out = []
    for name, label in CONDITIONS:
        f = folder / name / "learn_ros_A_dov.json"
        if not f.exists():
            continue
        res = json.loads(f.read_text())
        trials, graph = res["trials"], (res.get("graph") or {}).get("trials", [])
        out.append({
            "condition": label, "folder": name, "trials": len(trials),
            "converged": sum(bool(t["converged"]) for t in trials),
            "policy_fraction": [round(t["policy_fraction"], 3) for t in trials],
            "policy_fraction_mean_se": _mean_sd([t["policy_fraction"] for t in trials]),
            "rules_learned": sum(sum(v is not None for v in t["rule_learned_s"].values()) for t in trials),
            "rules_any": sum(sum(v is not None for v in t["rule_learned_any_s"].values()) for t in trials),
            "pucks_home": [t["pucks_home"] for t in trials],
            "rtf": [round(t["real_time_factor"], 2) for t in trials],
            "answered": [g["answered_fraction"] for g in graph],
            "lockstep_timeouts": sum(g["lockstep_timeouts"] for g in graph),
            "watchdog_stops": [g["watchdog_stops"] for g in graph],
            "command": res.get("command", ""),
        })
    return out


def table(rs: list[dict]) -> str:
    head = ("| condition | converged | policy fraction per seed | mean ± SE | rules learned by all 4 / by any "
            "(6 per trial) | pucks home | achieved rtf | ticks answered | watchdog stops |\n"
            "|---|---|---|---|---|---|---|---|---|\n")
    body = "".join(
        f"| {r['condition']} | {r['converged']}/{r['trials']} | {r['policy_fraction']} | "
        f"{r['policy_fraction_mean_se']} | {r['rules_learned']} / {r['rules_any']} | {r['pucks_home']} | {r['rtf']} | "
        f"{r['answered']} | {r['watchdog_stops']} |\n" for r in rs)
    cmds = "".join(f"- {r['folder']}: `{r['command']}`\n" for r in rs)
    return head + body + "\nCommands (as each result file records them):\n\n" + cmds


def main(argv: list[str] | None = None) -> int:
    import argparse
    p = argparse.ArgumentParser(prog="python -m socbots_tools.scaleout_report",
                                description="Print the Markdown table of the scale-out results.")
    p.add_argument("folder", nargs="?", default="results/scaleout",
                   help="the folder holding <condition>/learn_ros_A_dov.json (default results/scaleout)")
    folder = Path(p.parse_args(sys.argv[1:] if argv is None else argv).folder)
    rs = rows(folder)
    if not rs:
        print(f"scaleout_report: no learn_ros_A_dov.json under {folder}/<condition>/", file=sys.stderr)
        return 1
    print(table(rs), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
