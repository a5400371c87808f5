"""``socbots forage ablate``: does each social rule pay in this world? (The paper's premise, rule by rule.)

The control experiment of Mataric (1997) rests on a premise: "the incentive for learning social rules did
exist". This command makes that premise checkable one rule at a time. It runs the hand-written desired
policy and, for each of the six conditions, the same policy with that one rule swapped for each alternative
behaviour (3 x 6 = 18 variants), on the same seeds, and compares them *paired by seed*:

* group deliveries per minute (every drop at home, all robots);
* interference time: seconds the robots spent avoiding (IR), dispersing from a peer, backing off, or with the
  bump strip pressed (``ForagingController.stats["interference_s"]``); time stopped to yield is chosen, not
  lost, and is reported apart (``yield_s``);
* robot-robot collisions (bases touching, from the world's contact callbacks);
* pucks knocked loose in a collision, and of them how many came within a radio period of the pair's too-near
  onset (too late for the rule to act), with no such onset in the last credit window, and while either robot of
  the pair yielded (``knock_context``);
* each robot's direct signals (progress +, regress -) and the signals its peers got while they were in
  a social interaction with it (``peer_plus``/``peer_minus``, the raw material of vicarious reinforcement).

Differences are taken as *desired minus alternative*, so a rule that pays shows a positive
``paired_diff_deliveries_per_min`` and a negative ``paired_diff_interference_s``. ``paired_se`` is the
standard error of the paired differences over seeds (null with one seed: JSON has no NaN). No ROS; the trials are headless
(:func:`socbots_tools.forage_run.run_trial`), in parallel, and kept in ``--cache`` so reruns are cheap.
"""
from __future__ import annotations

import math

import numpy as np

from learner_nodes.social import BEHAVIOURS, CONDITIONS, DESIRED_POLICY
from socbots_tools.trial import TrialConfig
from socbots_tools.forage_run import run_many

METRICS = ("deliveries_per_min", "interference_s", "yield_s", "collisions", "knocked_loose", "knocked_loose_at_onset",
           "knocked_loose_unwarned", "knocked_loose_yielding", "direct_plus", "direct_minus", "peer_plus",
           "peer_minus", "pucks_delivered", "jams")
#: a knock within this of the pair's too-near onset came with the condition: one period of the 1 Hz radio that
#: the condition is detected from, s
KNOCK_AT_ONSET_S = 1.0
#: a knock with no too-near onset of the pair for this long came without the condition (the credit window), s
KNOCK_UNWARNED_S = 10.0
#: time lost to interference: what the robots did not choose (yielding is chosen, and is counted apart)
LOST = ("avoid", "disperse", "backoff", "contact")


def variants(desired: dict[str, str] = DESIRED_POLICY,
             conditions: tuple[str, ...] = CONDITIONS) -> list[tuple[str, str | None, str | None, dict]]:
    """(name, condition, behaviour, policy): the desired policy first, then each one-rule swap."""
    out = [("desired", None, None, dict(desired))]
    for c in conditions:
        for b in BEHAVIOURS:
            if b != desired[c]:
                out.append((f"{c}={b}", c, b, {**desired, c: b}))
    return out


def trial_metrics(tr: dict) -> dict:
    """The per-trial measures compared by the ablation."""
    robots = tr["robots"].values()
    ws = tr.get("world_stats", {})
    return {
        "deliveries_per_min": tr["drops"] / (tr["sim_s"] / 60.0),
        "pucks_delivered": tr["pucks_delivered"],
        "interference_s": float(sum(tr["interference_s"][k] for k in LOST)),
        "yield_s": float(tr["interference_s"].get("yield", 0.0)),
        "interference_by_kind_s": tr["interference_s"],
        "collisions": ws.get("robot_collisions", 0) / 2.0,  # both robots count a collision
        "knocked_loose": ws.get("knocked_loose", 0),
        "jams": ws.get("robot_jams", 0) / 2.0,  # robot.jam_s's locks; both robots count one
        **knock_context(tr.get("knocks", [])),
        "direct_plus": sum(r["stats"]["direct_plus"] for r in robots),
        "direct_minus": sum(r["stats"]["direct_minus"] for r in robots),
        "peer_plus": sum(r["stats"].get("peer_plus", 0) for r in robots),
        "peer_minus": sum(r["stats"].get("peer_minus", 0) for r in robots),
    }


def knock_context(knocks: list[dict]) -> dict:
    """How many knocked-loose pucks (``forage_run.knock_record``) came within ``KNOCK_AT_ONSET_S`` of the pair's
    too-near onset, with no such onset for ``KNOCK_UNWARNED_S``, and while either robot of the pair yielded."""
    lead = [k["lead_s"] for k in knocks]
    return {"knocked_loose_at_onset": sum(x is not None and x < KNOCK_AT_ONSET_S for x in lead),
            "knocked_loose_unwarned": sum(x is None or x >= KNOCK_UNWARNED_S for x in lead),
            "knocked_loose_yielding": sum(bool(k["yield_s"]) for k in knocks)}


def _paired(a: list[float], b: list[float]) -> tuple[float, float | None]:
    """Mean paired difference and its standard error (None from one pair: no spread to measure)."""
    d = np.asarray(a, float) - np.asarray(b, float)
    if len(d) < 2:
        return float(d.mean()), None
    return float(d.mean()), float(d.std(ddof=1) / math.sqrt(len(d)))


def summarize(results: dict[str, list[dict]], desired: dict[str, str] = DESIRED_POLICY) -> dict:
    """``results``: variant name -> per-seed trial metrics (same seed order in every variant)."""
    base = results["desired"]
    out = {"desired": {m: float(np.mean([x[m] for x in base])) for m in METRICS}, "rules": {}}
    for c in CONDITIONS:
        if not any(k.startswith(c + "=") for k in results):
            continue
        alts = {}
        for b in BEHAVIOURS:
            if b == desired[c]:
                continue
            alt = results[f"{c}={b}"]
            row = {}
            for m in METRICS:
                d, se = _paired([x[m] for x in base], [x[m] for x in alt])
                key = "paired_diff_" + m
                row[key] = d
                row[("paired_se" if m == "deliveries_per_min" else m + "_se")] = se
            row["mean_deliveries_per_min"] = float(np.mean([x["deliveries_per_min"] for x in alt]))
            se_d, se_i = row["paired_se"], row["interference_s_se"]
            row["beats_on_deliveries"] = bool(se_d is not None and row["paired_diff_deliveries_per_min"] >= 2 * se_d
                                              and row["paired_diff_deliveries_per_min"] > 0)
            row["beats_on_interference"] = bool(se_i is not None and -row["paired_diff_interference_s"] >= 2 * se_i
                                                and row["paired_diff_interference_s"] < 0)
            row["beats"] = row["beats_on_deliveries"] or row["beats_on_interference"]
            alts[b] = row
        out["rules"][c] = {"desired": desired[c], "alternatives": alts,
                           "holds": all(r["beats"] for r in alts.values())}
    out["rules_holding"] = sum(r["holds"] for r in out["rules"].values())
    out["rules_measured"] = len(out["rules"])
    return out


def run_ablation(seeds: int, seed0: int = 0, minutes: float = 10.0, workers: int = 2, progress: bool = True,
                 cache_dir: str | None = None, conditions: tuple[str, ...] = CONDITIONS, executor=None,
                 **spec_kw) -> dict:
    """Every variant on seeds ``seed0 .. seed0 + seeds - 1``; returns :func:`summarize`'s dict plus the raw."""
    vs = variants(conditions=conditions)
    specs = [TrialConfig(mode="fixed", policy=pol, seed=seed0 + i, minutes=minutes, **spec_kw)
             for (_, _, _, pol) in vs for i in range(seeds)]
    trials = run_many(specs, workers=workers, progress=progress, desc="ablate", cache_dir=cache_dir, executor=executor)
    per = {}
    for k, (name, _, _, _) in enumerate(vs):
        per[name] = [trial_metrics(t) for t in trials[k * seeds:(k + 1) * seeds]]
    out = summarize(per)
    out["per_seed"] = {name: [{m: x[m] for m in METRICS} for x in xs] for name, xs in per.items()}
    out["seeds"] = list(range(seed0, seed0 + seeds))
    out["minutes"] = minutes
    return out


def format_table(summary: dict) -> str:
    """A Markdown table: one row per (condition, alternative)."""
    lines = ["| condition | desired | alternative | deliveries/min: desired - alt (SE) | interference s: desired - alt (SE) "
             "| collisions: desired - alt | holds |", "|---|---|---|---|---|---|---|"]
    for c, r in summary["rules"].items():
        for b, a in r["alternatives"].items():
            se_d, se_i = (f"{x:.{n}f}" if x is not None else "-"
                          for x, n in ((a["paired_se"], 3), (a["interference_s_se"], 1)))
            lines.append(f"| {c} | {r['desired']} | {b} | {a['paired_diff_deliveries_per_min']:+.3f} "
                         f"({se_d}) | {a['paired_diff_interference_s']:+.1f} "
                         f"({se_i}) | {a['paired_diff_collisions']:+.1f} | "
                         f"{'yes' if a['beats'] else 'no'} |")
    return "\n".join(lines)
