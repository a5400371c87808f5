"""``socbots forage signals``: what reinforcement does each social choice earn? (The learning premise.)

The ablation (``forage ablate``) asks whether a rule pays the group. This command asks whether the learner
can *see* it: the robots choose every social behaviour uniformly at random (selection probabilities
0/0/0/1: no imitation, no untried-first, no best) while the learner sums reinforcement as usual, so every
(condition, behaviour) cell is sampled alike. Per cell it reports the mean reinforcement one choice earns,
split by source (direct D, observational O, vicarious V, in weighted integer matrix units), with the
standard error over trials.

Why this is the premise: A(c, b) is a running *sum* and the learner picks the cell with the largest sum 65 %
of the time once everything is tried. If every cell earns a positive mean, the sums grow with how often a
cell is chosen, and the first cell to lead is chosen most and stays ahead (lock-in), whichever it is. The
desired behaviour can take over only when its mean is the largest *and* the alternatives it must overtake
earn less than nothing. Both conditions are reported per condition (``desired_is_best``,
``alternatives_negative``).
"""
from __future__ import annotations

import math

import numpy as np

from learner_nodes.social import BEHAVIOURS, CONDITIONS, DESIRED_POLICY
from socbots_tools.trial import TrialConfig
from socbots_tools.forage_run import run_many

UNIFORM = {"p_observed": 0.0, "p_untried": 0.0, "p_best": 0.0, "p_random": 1.0}
SOURCES = ("direct", "observational", "vicarious")


def cell_means(trial: dict) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(choice counts, per-source summed reinforcement) over the robots of one trial, shape (6, 4)."""
    counts = np.zeros((len(CONDITIONS), len(BEHAVIOURS)))
    for r in trial["robots"].values():
        counts += np.asarray(r["counts"], float)
    sums = {s: np.zeros_like(counts) for s in SOURCES}
    for s, cells in trial.get("matrix_by_source", {}).items():
        for key, v in cells.items():
            c, b = key.split(":")
            sums[s][CONDITIONS.index(c), BEHAVIOURS.index(b)] += v
    return counts, sums


def summarize(trials: list[dict], desired: dict[str, str] = DESIRED_POLICY) -> dict:
    per = [cell_means(t) for t in trials]
    out: dict = {"trials": len(trials), "conditions": {}}
    for ci, c in enumerate(CONDITIONS):
        cells = {}
        for bi, b in enumerate(BEHAVIOURS):
            n = sum(cnt[ci, bi] for cnt, _ in per)
            row = {"n": int(n)}
            for s in SOURCES:
                row[s] = float(sum(sm[s][ci, bi] for _, sm in per) / n) if n else None
            tot = [sum(sm[s][ci, bi] for s in SOURCES) / cnt[ci, bi] for cnt, sm in per if cnt[ci, bi] > 0]
            row["total"] = float(sum(sum(sm[s][ci, bi] for s in SOURCES) for _, sm in per) / n) if n else None
            row["total_se"] = float(np.std(tot, ddof=1) / math.sqrt(len(tot))) if len(tot) > 1 else None
            cells[b] = row
        want = desired[c]
        others = [b for b in BEHAVIOURS if b != want]
        tw = cells[want]["total"]
        out["conditions"][c] = {
            "desired": want, "behaviours": cells,
            "desired_is_best": bool(tw is not None and all(cells[b]["total"] is not None and tw > cells[b]["total"]
                                                           for b in others)),
            "alternatives_negative": bool(all(cells[b]["total"] is not None and cells[b]["total"] < 0 for b in others)),
        }
    out["desired_best_in"] = sum(v["desired_is_best"] for v in out["conditions"].values())
    out["alternatives_negative_in"] = sum(v["alternatives_negative"] for v in out["conditions"].values())
    return out


def run_signals(trials: int, seed0: int = 0, minutes: float = 20.0, function: str = "A_dov", workers: int = 2,
                progress: bool = True, cache_dir: str | None = None, forage: dict | None = None,
                learner: dict | None = None, config=None, config_overrides: dict | None = None,
                executor=None) -> dict:
    specs = [TrialConfig(mode=function, seed=seed0 + i, minutes=minutes, forage=dict(forage or {}),
                       learner={**(learner or {}), **UNIFORM}, config=config,
                       config_overrides=dict(config_overrides or {}))
             for i in range(trials)]
    res = run_many(specs, workers=workers, progress=progress, desc="signals", cache_dir=cache_dir, executor=executor)
    out = summarize(res)
    out.update(function=function, minutes=minutes, seeds=list(range(seed0, seed0 + trials)))
    from socbots_tools.forage_magnitudes import magnitude_search
    mag = magnitude_search(res, function, forage)
    if mag is not None:
        out["magnitudes"] = mag
    return out


def format_table(out: dict) -> str:
    lines = ["| condition | desired | " + " | ".join(BEHAVIOURS) + " | desired best | alternatives < 0 |",
             "|---|---|" + "---|" * len(BEHAVIOURS) + "---|---|"]
    for c, r in out["conditions"].items():
        cells = []
        for b in BEHAVIOURS:
            x = r["behaviours"][b]
            if x["total"] is None:
                cells.append("-")
                continue
            se = f" ±{x['total_se']:.2f}" if x["total_se"] is not None else ""
            cells.append(f"{x['total']:+.2f}{se} (D {x['direct']:+.2f}, O {x['observational']:+.2f}, "
                         f"V {x['vicarious']:+.2f})")
        lines.append(f"| {c} | {r['desired']} | " + " | ".join(cells) + f" | {'yes' if r['desired_is_best'] else 'no'} "
                     f"| {'yes' if r['alternatives_negative'] else 'no'} |")
    return "\n".join(lines)


def part_differences(conditions_list: list[tuple[str, dict]], condition: str, a: str, b: str) -> dict:
    """Per measured variant, what behaviour ``a`` earns per choice under ``condition`` minus what ``b`` earns, by
    source (the weighted direct, observational and vicarious parts, as in ``summarize``'s cells). The input is
    ``(label, conditions)`` pairs, ``conditions`` as ``summarize`` returns it; variants measured on the same
    trials (the same numbers) count once. Returns the rows and, per source, the median and range."""
    rows, seen = [], set()
    for label, conds in conditions_list:
        cell = conds.get(condition, {}).get("behaviours", {})
        if a not in cell or b not in cell or cell[a].get("total") is None or cell[b].get("total") is None:
            continue
        key = tuple(round(cell[x][s], 9) for x in (a, b) for s in SOURCES)
        if key in seen:
            continue
        seen.add(key)
        rows.append({"variant": label, **{s: cell[a][s] - cell[b][s] for s in SOURCES}})
    out = {"condition": condition, "a": a, "b": b, "n": len(rows), "rows": rows}
    for s in SOURCES:
        v = [r[s] for r in rows]
        out[s] = {"median": float(np.median(v)), "min": float(min(v)), "max": float(max(v))} if v else None
    out["a_ahead_on_direct_plus_vicarious"] = sum(r["direct"] + r["vicarious"] > 0 for r in rows)
    return out
