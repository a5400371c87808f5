"""``socbots forage sweep``: the sensitivity study, every listed variant for each reinforcement function.

A grid file (JSON) lists the variants; each is a preset plus overrides, in the same ``forage.KEY`` /
``learner.KEY`` / ``config.a.b`` form as ``--set``::

    {"functions": ["A_d", "A_do", "A_dov"], "minutes": 30,
     "variants": [{"name": "default"},
                  {"name": "stop7", "preset": "stop7"},
                  {"name": "m=5", "set": {"learner.m": 5}},
                  {"name": "knock 0.3", "set": {"config.gripper.knock_loose_speed": 0.3}}]}

``--grid region`` builds the grid that shows how wide the region is in which a result holds: the default,
and each open magnitude of the paper (m, n, o, v, w, the windows, sigma_observe, sigma_interfere, the
interference mechanism) at half and at double its default (:func:`region_grid`).

Every trial is kept as one JSON file under ``--cache``; a rerun of the same command computes only the
missing trials. The table has one row per (variant, function): trials converged, the mean fraction of the
desired policy held at 10 min and at the end, and the rules learned by every robot.
"""
from __future__ import annotations

import json

import numpy as np

from learner_nodes.social import CONDITIONS, SocialLearnerParams
from robot_nodes.foraging import ForagingParams
from socbots_tools.trial import TrialConfig
from socbots_tools.forage_run import deep_merge, preset, run_many, summarize_learning

#: the paper's open magnitudes and windows, and the interference mechanism's parameters: scope, name
REGION_KEYS = (
    ("learner", "m"), ("learner", "n"), ("learner", "o"), ("learner", "v"), ("learner", "w"),
    ("learner", "observation_expiry_s"), ("learner", "stability_window_s"),
    ("forage", "credit_window_s"), ("forage", "vicarious_window_s"), ("forage", "sigma_observe"),
    ("forage", "sigma_interfere"), ("forage", "yield_min_s"), ("forage", "yield_max_s"),
    ("config", "gripper.knock_loose_speed"),
)


def _default_of(scope: str, name: str):
    if scope == "learner":
        return getattr(SocialLearnerParams(), name)
    if scope == "forage":
        return getattr(ForagingParams(), name)
    from msgs_json.arena import load_config
    cfg = load_config(None)
    for part in name.split("."):
        cfg = cfg[part]
    return cfg


def region_grid(functions=("A_dov",), minutes: float = 30.0) -> dict:
    """The default, then every REGION_KEYS value at half and at double its default."""
    variants = [{"name": "default"}]
    for scope, name in REGION_KEYS:
        d = _default_of(scope, name)
        for f, label in ((0.5, "half"), (2.0, "double")):
            v = d * f
            if isinstance(d, int) and not isinstance(d, bool):
                v = int(round(v))
            variants.append({"name": f"{name} {label} ({v:g})", "set": {f"{scope}.{name}": v}})
    return {"functions": list(functions), "minutes": minutes, "variants": variants}


def nest(path: str, value) -> dict:
    """``nest('a.b', 1) == {'a': {'b': 1}}``."""
    out: dict = {}
    cur = out
    parts = path.split(".")
    for p in parts[:-1]:
        cur = cur.setdefault(p, {})
    cur[parts[-1]] = value
    return out


def variant_overrides(v: dict) -> tuple[dict, dict, dict]:
    """(forage, learner, config) overrides of one grid variant; ValueError names a bad key."""
    pre = preset(v.get("preset", "default"))
    forage, learner, cfg = pre["forage"], pre["learner"], pre["config"]
    fk, lk = set(ForagingParams.__dataclass_fields__), set(SocialLearnerParams.__dataclass_fields__)
    for key, val in (v.get("set") or {}).items():
        scope, _, name = key.partition(".")
        if scope == "forage" and name in fk:
            forage[name] = val
        elif scope == "learner" and name in lk:
            learner[name] = val
        elif scope == "config" and name:
            cfg = deep_merge(cfg, nest(name, val))
        else:
            raise ValueError(f"variant {v.get('name')!r}: unknown key {key!r} (forage.KEY, learner.KEY or config.a.b)")
    return forage, learner, cfg


def load_grid(path: str) -> dict:
    if path == "region":
        return region_grid()
    with open(path) as f:
        grid = json.load(f)
    if not isinstance(grid, dict) or not isinstance(grid.get("variants"), list) or not grid["variants"]:
        raise ValueError(f"{path}: a grid is an object with a non-empty 'variants' list")
    for v in grid["variants"]:
        if not isinstance(v, dict) or "name" not in v:
            raise ValueError(f"{path}: every variant needs a 'name'")
    return grid


def run_sweep(grid: dict, trials: int, seed0: int = 0, workers: int = 2, progress: bool = True,
              cache_dir: str | None = None, functions: list[str] | None = None, minutes: float | None = None,
              executor=None) -> dict:
    fns = functions or grid.get("functions") or ["A_d", "A_do", "A_dov"]
    mins = float(minutes if minutes is not None else grid.get("minutes", 30.0))
    specs, index, invalid = [], [], {}
    for v in grid["variants"]:
        forage, learner, cfg = variant_overrides(v)
        try:  # a variant the parameters refuse (e.g. sigma_interfere doubled past sigma_observe) is reported, not run
            ForagingParams(**forage)
            for fn in fns:
                SocialLearnerParams(reinforcement=fn, **learner)
        except (TypeError, ValueError) as exc:
            invalid[v["name"]] = str(exc)
            continue
        for fn in fns:
            for i in range(trials):
                specs.append(TrialConfig(mode=fn, seed=seed0 + i, minutes=mins, config_overrides=cfg,
                                       forage=forage, learner=learner))
                index.append((v["name"], fn))
    res = run_many(specs, workers=workers, progress=progress, desc="sweep", cache_dir=cache_dir, executor=executor)
    rows = []
    for v in grid["variants"]:
        if v["name"] in invalid:
            continue
        for fn in fns:
            tr = [r for r, k in zip(res, index) if k == (v["name"], fn)]
            s = summarize_learning(tr)
            rows.append({"variant": v["name"], "function": fn, "set": v.get("set", {}), "preset": v.get("preset", "default"),
                         "trials": len(tr), "converged": int(round(s["converged_fraction"] * len(tr))),
                         "converged_fraction": s["converged_fraction"],
                         "policy_fraction_at_10min": s["policy_fraction_at_10min_mean"],
                         "policy_fraction_end": s["policy_fraction_mean"],
                         "rule_learned_fraction": s["rule_learned_fraction"],
                         "convergence_time_s": s["convergence_time_s"]["mean"]})
    return {"functions": fns, "minutes": mins, "trials": trials, "seed": seed0, "rows": rows, "invalid": invalid}


def format_table(out: dict) -> str:
    short = {c: "".join(w[0] for w in c.split("_")) for c in CONDITIONS}
    lines = ["| variant | function | converged | policy at 10 min | policy at end | rules learned by all robots "
             "(" + ", ".join(short.values()) + ") |", "|---|---|---|---|---|---|"]
    for r in out["rows"]:
        rules = " ".join(f"{r['rule_learned_fraction'][c]:.0%}" for c in CONDITIONS)
        lines.append(f"| {r['variant']} | {r['function']} | {r['converged']}/{r['trials']} | "
                     f"{r['policy_fraction_at_10min']:.0%} | {r['policy_fraction_end']:.0%} | {rules} |")
    return "\n".join(lines)


def region(out: dict, function: str = "A_dov", threshold: float = 0.8) -> dict:
    """Which variants keep ``function`` converging in at least ``threshold`` of the trials."""
    rows = [r for r in out["rows"] if r["function"] == function]
    return {"function": function, "threshold": threshold,
            "holds": [r["variant"] for r in rows if r["converged_fraction"] >= threshold],
            "fails": [r["variant"] for r in rows if r["converged_fraction"] < threshold],
            "mean_converged_fraction": float(np.mean([r["converged_fraction"] for r in rows])) if rows else None}
