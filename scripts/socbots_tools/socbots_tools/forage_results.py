"""The result of ``forage learn``, headless or over the graph: one builder, one printer."""
from __future__ import annotations

import json
import sys

from socbots_tools.forage_run import summarize_learning


def learn_result(fn: str, trials: list[dict], args, params: dict | None = None, wall: float | None = None,
                 ros: bool = False) -> dict:
    """One reinforcement function's result over its trials (``forage learn``, headless and ``--ros``)."""
    summ = summarize_learning(trials)
    res = {"experiment": "learn"}
    if ros:
        res["ros"] = True
    res.update(reinforcement=fn, command=" ".join(["socbots"] + sys.argv[1:]), seed=args.seed, trials_n=args.trials,
               minutes=args.minutes)
    if params is not None:
        res["params"] = params
    res.update(converged_fraction=summ["converged_fraction"], summary=summ)
    if wall is not None:
        res["wall_s_total"] = wall
    res["trials"] = trials
    return res


def emit_learn(results: dict, fns: list[str], as_json: bool, wall: float, **extra) -> int:
    """Print ``forage learn``'s result (headless or ``--ros``): one function's result, or all under ``results``."""
    if len(fns) == 1:
        out = dict(results[fns[0]])
    else:
        out = {"experiment": "learn", "reinforcement": "all",
               "converged_fraction": {fn: results[fn]["converged_fraction"] for fn in fns}, "results": results}
    out.update(extra, wall_s_total=wall)
    if as_json:
        print(json.dumps(slim_result(out)))
    else:
        where = " (ROS graph)" if extra.get("ros") else ""
        for fn in fns:
            s = results[fn]["summary"]
            print(f"{fn}{where}: converged {s['converged_fraction']:.2f}, policy fraction "
                  f"{s['policy_fraction_mean']:.2f} (sd {s['policy_fraction_sd']:.2f}); rules learned by all robots: "
                  + ", ".join(f"{c} {f:.0%}" for c, f in s["rule_learned_fraction"].items()))
        print(f"wall {wall} s")
    return 0


def slim_result(out: dict) -> dict:
    """Per-trial essentials for stdout (the files keep everything)."""
    def slim_trials(res):
        r = dict(res)
        r["trials"] = [{k: t.get(k) for k in ("seed", "converged", "policy_fraction", "rule_learned_s",
                                              "robots_converged_fraction", "pucks_home", "wall_s")}
                       | {"policy_fraction_curve": {"t": t["curve"]["t"], "fraction": t["curve"]["policy_fraction"]}}
                       for t in res["trials"]]
        return r
    if "results" in out:
        o = dict(out)
        o["results"] = {k: slim_trials(v) for k, v in out["results"].items()}
        return o
    return slim_trials(out)
