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
interference mechanism) at half and at double its default (:func:`region_grid`). ``--grid mechanisms`` lists
the other choices the paper leaves open, one at a time: the readings of the behaviours and of the credit, the
progress estimator's period and threshold, the weights within the paper's constraints, the interference
mechanisms of the basis behaviours, more pucks and a smaller workspace (:data:`MECHANISM_VARIANTS`).
``--grid combinations`` draws 40 combinations of 2-4 of those one-at-a-time variants (:func:`combination_grid`).
``--grid hardware`` lists the R2's imperfections one at a time: IR dropout and noise, radio loss and latency,
position-fix noise, wheel slip, slippery bodies, the crowded home at dusk, and the sensing, radio and wheel noise together
(:data:`HARDWARE_VARIANTS`). ``--grid collisions`` makes a collision cost more: a longer bump back-off and bases
that grip, with and without the IR latency (:data:`COLLISION_VARIANTS`). ``--grid near_misses`` pairs the world
settings of the premise-sweep rows that came nearest (:func:`near_miss_grid`). ``--grid jams`` locks two bases that
meet while both push toward each other, for 10 to 90 s, a what-if bound (:data:`JAM_VARIANTS`).

Every trial is kept as one JSON file under ``--cache``; a rerun of the same command computes only the
missing trials. The table has one row per (variant, function): trials converged, the mean fraction of the
desired policy held at 10 min and at the end, and the rules learned by every robot.

``--measure signals`` runs the learning premise (``forage signals``) for every variant instead of the learning:
the robots choose uniformly at random and each (condition, behaviour) cell's mean reinforcement per choice is
measured. It is the cheap check to run before any learning sweep: a summed matrix can move to the desired
policy only in a variant where the desired behaviour earns the most under every condition (and it is held there
reliably only where the alternatives earn less than nothing; see ``forage signals``). Pass ``--minutes 20`` to
measure what ``forage signals`` measures (the grids' own length is 30). One row per (variant, function): in
how many of the six conditions the desired behaviour earns the most, in how many every alternative earns less
than nothing, and per condition the margin (desired minus the best alternative) in standard errors.
"""
from __future__ import annotations

import json

import numpy as np

from learner_nodes.social import CONDITIONS, SocialLearnerParams
from robot_nodes.foraging import ForagingParams
from socbots_tools.trial import TrialConfig
from socbots_tools.forage_run import deep_merge, preset, run_many, summarize_learning
from socbots_tools import forage_signals

MEASURES = ("learn", "signals", "crossings")

#: the paper's open magnitudes and windows, and the interference mechanism's parameters: scope, name
REGION_KEYS = (
    ("learner", "m"), ("learner", "n"), ("learner", "o"), ("learner", "v"), ("learner", "w"),
    ("learner", "observation_expiry_s"), ("learner", "stability_window_s"),
    ("forage", "credit_window_s"), ("forage", "vicarious_window_s"), ("forage", "sigma_observe"),
    ("forage", "sigma_interfere"), ("forage", "yield_min_s"), ("forage", "yield_max_s"),
    ("config", "gripper.knock_loose_speed"),
)


#: the open choices that are not magnitudes to halve and double: each variant changes one of them (or, for a
#: preset, the set it names) against the default
MECHANISM_VARIANTS: tuple[dict, ...] = (
    {"name": "default"},
    {"name": "preset interference", "preset": "interference"},
    {"name": "preset stop7", "preset": "stop7"},
    {"name": "ir_latency_s 0.3", "set": {"forage.ir_latency_s": 0.3}},
    {"name": "ir_latency_s 0.6", "set": {"forage.ir_latency_s": 0.6}},
    {"name": "avoid_commit_s 1.5", "set": {"forage.avoid_commit_s": 1.5}},
    {"name": "bump_backoff_m 0.22", "set": {"forage.bump_backoff_m": 0.22}},
    {"name": "progress_period_s 0.5", "set": {"forage.progress_period_s": 0.5}},
    {"name": "progress_period_s 2", "set": {"forage.progress_period_s": 2.0}},
    {"name": "progress_eps_m 0.025", "set": {"forage.progress_eps_m": 0.025}},
    {"name": "progress_eps_m 0.1", "set": {"forage.progress_eps_m": 0.1}},
    {"name": "bump_regress off", "set": {"forage.bump_regress": False}},
    {"name": "act_s 2.5", "set": {"forage.act_s": 2.5}},
    {"name": "act_s 10", "set": {"forage.act_s": 10.0}},
    {"name": "condition_refractory_s 4", "set": {"forage.condition_refractory_s": 4.0}},
    {"name": "condition_refractory_s 16", "set": {"forage.condition_refractory_s": 16.0}},
    {"name": "moving_speed 0.02", "set": {"forage.moving_speed": 0.02}},
    {"name": "moving_speed 0.08", "set": {"forage.moving_speed": 0.08}},
    {"name": "yield_until interfere", "set": {"forage.yield_until": "interfere"}},
    {"name": "broadcast_location food", "set": {"forage.broadcast_location": "food"}},
    {"name": "store_locations any", "set": {"forage.store_locations": "any"}},
    {"name": "store_records heard", "set": {"forage.store_records": "heard"}},
    {"name": "store_without_peer off", "set": {"forage.store_without_peer": False}},
    {"name": "info_credit off", "set": {"forage.info_credit": False}},
    {"name": "imitation_credit off", "set": {"forage.imitation_credit": False}},
    {"name": "vicarious_target peer", "set": {"forage.vicarious_target": "peer"}},
    {"name": "vicarious_target own", "set": {"forage.vicarious_target": "own"}},
    {"name": "vicarious_after_s 0", "set": {"forage.vicarious_after_s": 0.0}},
    {"name": "vicarious_after_s 10", "set": {"forage.vicarious_after_s": 10.0}},
    {"name": "weights 0.34/0.33/0.33", "set": {"learner.alpha": 0.34, "learner.beta": 0.33, "learner.gamma": 0.33}},
    {"name": "weights 0.8/0.1/0.1", "set": {"learner.alpha": 0.8, "learner.beta": 0.1, "learner.gamma": 0.1}},
    {"name": "48 pucks", "set": {"config.pucks.count": 48}},
    # "the chosen workspace is small enough to induce frequent interaction and interference" (sec. 5): the arena
    # at 2/3 of its width and height (the home region kept, so that all four can still park in it)
    {"name": "workspace 3.0 x 2.4 m", "set": {"config.arena.width": 3.0, "config.arena.height": 2.4,
                                              "config.pucks.cluster_center": [2.33, 1.73],
                                              "config.pucks.cluster_radius": 0.3,
                                              "config.positioning.stations": [[0.0, -0.3], [3.0, -0.3]]}},
)


#: the R2's imperfect hardware, one choice at a time: what the paper says made the robots behave inconsistently
#: ("their inability to accurately sense external state", "radio transmission delays", sec. 7) and the crowded
#: home at dusk. Not in the combinations grid, so that grid draws what it drew before this one existed.
HARDWARE_VARIANTS: tuple[dict, ...] = (
    {"name": "default"},
    # sec. 6.3: the learning "is activated whenever" a condition holds, with no exception for the trip home at
    # dusk, when all four converge on the home region (sec. 5: just "large enough for all of them to park")
    {"name": "social_at_night on", "set": {"forage.social_at_night": True}},
    # "unintentional deserters": IR readings lost (each ray misses with this probability per reading) ...
    {"name": "ir.dropout 0.1", "set": {"config.ir.dropout": 0.1}},
    {"name": "ir.dropout 0.3", "set": {"config.ir.dropout": 0.3}},
    # ... or noisy (Gaussian on hits, m)
    {"name": "ir.noise_sd 0.05", "set": {"config.ir.noise_sd": 0.05}},
    # "radio transmission delays in communication": lost and late radio messages (beacons, broadcasts, V)
    {"name": "radio.loss 0.3", "set": {"config.radio.loss": 0.3}},
    {"name": "radio.latency 0.5", "set": {"config.radio.latency": 0.5}},
    # ultrasound triangulation: a worse position fix moves the sigma_observe / sigma_interfere conditions
    {"name": "positioning.range_noise_sd 0.1", "set": {"config.positioning.range_noise_sd": 0.1}},
    # wheel slip: a noisier drive, and half the traction (a robot pushing another stalls at half the force)
    {"name": "robot.wheel_speed_noise 0.05", "set": {"config.robot.wheel_speed_noise": 0.05}},
    {"name": "robot.drive_max_force 10", "set": {"config.robot.drive_max_force": 10.0}},
    # slippery bodies: robots in contact slide off each other instead of locking
    {"name": "robot.friction 0.2", "set": {"config.robot.friction": 0.2}},
    # all the sensing and radio noise above at once, with the IR reaction latency of the preset interference
    {"name": "noisy R2", "set": {"config.ir.dropout": 0.1, "config.ir.noise_sd": 0.05, "config.radio.loss": 0.3,
                                 "config.radio.latency": 0.5, "config.positioning.range_noise_sd": 0.1,
                                 "config.robot.wheel_speed_noise": 0.05, "forage.ir_latency_s": 0.3}},
)


#: what a collision between two robots costs: the R2's bump reflex reverses for a time the paper does not give
#: (``bump_backoff_s``, 0.8 s; at 2x, 4x and 8x, up to 0.58 m of reversing at the back-off speed), and its base
#: may grip another's instead of sliding off (``robot.friction`` 1.0 and 1.5 against 0.5: robots in contact lock and
#: push). Each in the default world and with the IR latency and committed avoidance of the preset "interference",
#: under which two robots that both go on meet before they turn. The open direction of analysis.md's "What it would
#: take": costs of interference far larger than a knocked-loose puck.
COLLISION_VARIANTS: tuple[dict, ...] = (
    {"name": "default"},
    {"name": "bump_backoff_s 1.6", "set": {"forage.bump_backoff_s": 1.6}},
    {"name": "bump_backoff_s 3.2", "set": {"forage.bump_backoff_s": 3.2}},
    {"name": "bump_backoff_s 6.4", "set": {"forage.bump_backoff_s": 6.4}},
    {"name": "robot.friction 1.0", "set": {"config.robot.friction": 1.0}},
    {"name": "robot.friction 1.5", "set": {"config.robot.friction": 1.5}},
    {"name": "preset interference", "preset": "interference"},
    {"name": "preset interference + bump_backoff_s 1.6", "preset": "interference",
     "set": {"forage.bump_backoff_s": 1.6}},
    {"name": "preset interference + bump_backoff_s 3.2", "preset": "interference",
     "set": {"forage.bump_backoff_s": 3.2}},
    {"name": "preset interference + bump_backoff_s 6.4", "preset": "interference",
     "set": {"forage.bump_backoff_s": 6.4}},
    {"name": "preset interference + robot.friction 1.5", "preset": "interference",
     "set": {"config.robot.friction": 1.5}},
    {"name": "preset interference + robot.friction 1.5 + bump_backoff_s 3.2", "preset": "interference",
     "set": {"config.robot.friction": 1.5, "forage.bump_backoff_s": 3.2}},
)


#: a jam that the R2's avoidance cannot resolve, the last open direction of analysis.md's "What it would take": two
#: bases that meet while both drives push toward each other lock for ``robot.jam_s`` (10, 30, 90 s), while a robot
#: that is stopped (yielding, picking up, parked) never locks. A what-if, not an R2 fact: the paper describes no such
#: jam. Each in the default world and with the preset "interference" (whose IR latency makes robots that both go on
#: meet before they turn), and with direct credit until the next choice (``credit_window_s`` 1e6), since the 10 s
#: window caps what any jam can cost a proceed's cell.
JAM_VARIANTS: tuple[dict, ...] = (
    {"name": "default"},
    {"name": "jam_s 10", "set": {"config.robot.jam_s": 10.0}},
    {"name": "jam_s 30", "set": {"config.robot.jam_s": 30.0}},
    {"name": "jam_s 90", "set": {"config.robot.jam_s": 90.0}},
    {"name": "preset interference + jam_s 10", "preset": "interference", "set": {"config.robot.jam_s": 10.0}},
    {"name": "preset interference + jam_s 30", "preset": "interference", "set": {"config.robot.jam_s": 30.0}},
    {"name": "preset interference + jam_s 90", "preset": "interference", "set": {"config.robot.jam_s": 90.0}},
    {"name": "jam_s 30 + credit_window_s 1e6", "set": {"config.robot.jam_s": 30.0, "forage.credit_window_s": 1e6}},
    {"name": "jam_s 90 + credit_window_s 1e6", "set": {"config.robot.jam_s": 90.0, "forage.credit_window_s": 1e6}},
    {"name": "preset interference + jam_s 90 + credit_window_s 1e6", "preset": "interference",
     "set": {"config.robot.jam_s": 90.0, "forage.credit_window_s": 1e6}},
)


#: the world settings of the premise-sweep rows (region, mechanisms, combinations, hardware; 6 trials x 20 min,
#: seed 100) in which some magnitudes let the desired behaviour earn the most in 5 of 6 conditions at once, the
#: most any row allowed, each condition left out by at least one of them (learner-only choices dropped: the exact
#: search covers every magnitude). :func:`near_miss_grid` pairs them: do two near misses together reach all six?
NEAR_MISSES: tuple[dict, ...] = (
    {"name": "credit_window_s double (20)", "set": {"forage.credit_window_s": 20.0}},
    {"name": "ir_latency_s 0.6", "set": {"forage.ir_latency_s": 0.6}},
    {"name": "condition_refractory_s 4", "set": {"forage.condition_refractory_s": 4.0}},
    {"name": "yield_until interfere", "set": {"forage.yield_until": "interfere"}},
    {"name": "info_credit off", "set": {"forage.info_credit": False}},
    {"name": "broadcast_location food + progress_eps_m 0.1",
     "set": {"forage.broadcast_location": "food", "forage.progress_eps_m": 0.1}},
    {"name": "yield_min_s half (1) + 48 pucks", "set": {"forage.yield_min_s": 1.0, "config.pucks.count": 48}},
    {"name": "sigma_observe double (2.4) + yield_max_s double (10) + moving_speed 0.08",
     "set": {"forage.sigma_observe": 2.4, "forage.yield_max_s": 10.0, "forage.moving_speed": 0.08}},
    {"name": "radio.loss 0.3", "set": {"config.radio.loss": 0.3}},
    {"name": "positioning.range_noise_sd 0.1", "set": {"config.positioning.range_noise_sd": 0.1}},
)


def collision_grid(functions=("A_dov",), minutes: float = 30.0) -> dict:
    return _listed_grid(COLLISION_VARIANTS, functions, minutes)


def jam_grid(functions=("A_dov",), minutes: float = 30.0) -> dict:
    return _listed_grid(JAM_VARIANTS, functions, minutes)


def near_miss_grid(functions=("A_dov",), minutes: float = 30.0) -> dict:
    """The default, then every pair of :data:`NEAR_MISSES` (45; none sets a key the other sets)."""
    import itertools
    variants = [{"name": "default"}]
    for a, b in itertools.combinations(NEAR_MISSES, 2):
        if set(a["set"]) & set(b["set"]):
            raise ValueError(f"near misses {a['name']!r} and {b['name']!r} set the same key")
        variants.append({"name": f"{a['name']} + {b['name']}", "set": {**a["set"], **b["set"]}})
    return _listed_grid(variants, functions, minutes)


def _listed_grid(variants, functions, minutes: float) -> dict:
    return {"functions": list(functions), "minutes": minutes, "variants": [dict(v) for v in variants]}


def hardware_grid(functions=("A_dov",), minutes: float = 30.0) -> dict:
    return _listed_grid(HARDWARE_VARIANTS, functions, minutes)


def mechanism_grid(functions=("A_dov",), minutes: float = 30.0) -> dict:
    return _listed_grid(MECHANISM_VARIANTS, functions, minutes)


def combination_grid(n: int = 40, seed: int = 1, functions=("A_dov",), minutes: float = 30.0) -> dict:
    """The default, then ``n`` random combinations of 2-4 of the one-at-a-time variants of the region and
    mechanisms grids (changing disjoint keys), drawn with ``random.Random(seed)``: the choices may matter only
    together. Variants the parameters refuse are not drawn. The stability window is left out: it changes when a rule
    counts as learned, nothing a choice earns."""
    import random
    pool = [v for v in MECHANISM_VARIANTS if v.get("set")]
    pool += [v for v in region_grid()["variants"] if v.get("set") and "learner.stability_window_s" not in v["set"]]
    pool = [v for v in pool if refusal(v) is None]
    rng = random.Random(seed)
    variants, seen = [{"name": "default"}], set()
    for _ in range(100 * n):
        if len(variants) > n:
            break
        pick = rng.sample(pool, rng.choice((2, 3, 4)))
        keys = [set(p["set"]) for p in pick]
        if any(a & b for i, a in enumerate(keys) for b in keys[i + 1:]):
            continue
        name = " + ".join(p["name"] for p in pick)
        v = {"name": name, "set": {k: x for p in pick for k, x in p["set"].items()}}
        if name in seen or refusal(v) is not None:
            continue
        seen.add(name)
        variants.append(v)
    return {"functions": list(functions), "minutes": minutes, "variants": variants}


def refusal(v: dict, functions=("A_dov",)) -> str | None:
    """Why the parameters refuse a variant for any of ``functions`` (e.g. sigma_interfere past sigma_observe), or
    None when they take it."""
    forage, learner, _ = variant_overrides(v)
    try:
        ForagingParams(**forage)
        for fn in functions:
            SocialLearnerParams(reinforcement=fn, **learner)
    except (TypeError, ValueError) as exc:
        return str(exc)
    return None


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


#: the grids ``--grid NAME`` builds (any other value is a grid file)
BUILT_IN_GRIDS = {"region": region_grid, "mechanisms": mechanism_grid, "combinations": combination_grid,
                  "hardware": hardware_grid, "collisions": collision_grid, "near_misses": near_miss_grid,
                  "jams": jam_grid}


def load_grid(path: str) -> dict:
    if path in BUILT_IN_GRIDS:
        return BUILT_IN_GRIDS[path]()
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
              executor=None, measure: str = "learn") -> dict:
    if measure not in MEASURES:
        raise ValueError(f"measure must be one of {MEASURES}, got {measure!r}")
    if measure == "crossings":  # the physical premise in two-robot crossings (trials: seeds per crossing)
        from socbots_tools import forage_crossings
        prepared = []
        for v in grid["variants"]:
            why = refusal(v)
            forage, _, cfg = variant_overrides(v) if why is None else ({}, {}, {})
            prepared.append((v, forage, cfg, why))
        out = forage_crossings.sweep(prepared, seeds=tuple(range(seed0, seed0 + trials)), workers=workers,
                                     progress=progress, cache_dir=cache_dir, executor=executor)
        out.update(trials=trials, seed=seed0)
        return out
    fns = functions or grid.get("functions") or ["A_d", "A_do", "A_dov"]
    mins = float(minutes if minutes is not None else grid.get("minutes", 30.0))
    select = forage_signals.UNIFORM if measure == "signals" else {}
    specs, index, invalid = [], [], {}
    for v in grid["variants"]:
        why = refusal(v, fns)
        if why is not None:  # a variant the parameters refuse is reported, not run
            invalid[v["name"]] = why
            continue
        forage, learner, cfg = variant_overrides(v)
        for fn in fns:
            for i in range(trials):
                specs.append(TrialConfig(mode=fn, seed=seed0 + i, minutes=mins, config_overrides=cfg,
                                         forage=forage, learner={**learner, **select}))
                index.append((v["name"], fn))
    res = run_many(specs, workers=workers, progress=progress, desc="sweep", cache_dir=cache_dir, executor=executor)
    rows = []
    for v in grid["variants"]:
        if v["name"] in invalid:
            continue
        for fn in fns:
            tr = [r for r, k in zip(res, index) if k == (v["name"], fn)]
            if measure == "signals":
                rows.append(signals_row(v, fn, tr))
                continue
            s = summarize_learning(tr)
            rows.append({"variant": v["name"], "function": fn, "set": v.get("set", {}), "preset": v.get("preset", "default"),
                         "trials": len(tr), "converged": int(round(s["converged_fraction"] * len(tr))),
                         "converged_fraction": s["converged_fraction"],
                         "policy_fraction_at_10min": s["policy_fraction_at_10min_mean"],
                         "policy_fraction_end": s["policy_fraction_mean"],
                         "rule_learned_fraction": s["rule_learned_fraction"],
                         "convergence_time_s": s["convergence_time_s"]["mean"]})
    return {"functions": fns, "minutes": mins, "trials": trials, "seed": seed0, "measure": measure, "rows": rows,
            "invalid": invalid}


def signals_row(v: dict, fn: str, trials: list[dict]) -> dict:
    """One variant's learning premise: where the desired behaviour earns the most, and by how many SEs."""
    sig = forage_signals.summarize(trials)
    margins = {}
    for c, r in sig["conditions"].items():
        cells = r["behaviours"]
        want = cells[r["desired"]]
        alts = [(b, x) for b, x in cells.items() if b != r["desired"] and x["total"] is not None]
        if want["total"] is None or not alts:
            margins[c] = None
            continue
        b, best = max(alts, key=lambda bx: bx[1]["total"])
        se = np.hypot(want["total_se"] or 0.0, best["total_se"] or 0.0)
        diff = want["total"] - best["total"]
        margins[c] = {"best_alternative": b, "diff": diff, "se": float(se),
                      "z": float(diff / se) if se > 0 else None}
    from socbots_tools.forage_magnitudes import exact_summary
    row = {"variant": v["name"], "function": fn, "set": v.get("set", {}), "preset": v.get("preset", "default"),
           "trials": len(trials), "desired_best_in": sig["desired_best_in"],
           "alternatives_negative_in": sig["alternatives_negative_in"], "margins": margins,
           "conditions": sig["conditions"]}
    mag = exact_summary(trials, fn, variant_overrides(v)[0])
    if mag is not None:
        row["magnitudes"] = mag  # the same choices under every magnitude and weighting (forage_magnitudes)
    return row


def format_table(out: dict) -> str:
    short = {c: "".join(w[0] for w in c.split("_")) for c in CONDITIONS}
    if out.get("measure") == "crossings":
        from socbots_tools.forage_crossings import format_sweep_table
        return format_sweep_table(out)
    if out.get("measure") == "signals":
        return format_signals_table(out, short)
    lines = ["| variant | function | converged | policy at 10 min | policy at end | rules learned by all robots "
             "(" + ", ".join(short.values()) + ") |", "|---|---|---|---|---|---|"]
    for r in out["rows"]:
        rules = " ".join(f"{r['rule_learned_fraction'][c]:.0%}" for c in CONDITIONS)
        lines.append(f"| {r['variant']} | {r['function']} | {r['converged']}/{r['trials']} | "
                     f"{r['policy_fraction_at_10min']:.0%} | {r['policy_fraction_end']:.0%} | {rules} |")
    return "\n".join(lines)


def format_signals_table(out: dict, short: dict) -> str:
    lines = ["| variant | function | desired earns the most | alternatives < 0 | margin in SE, desired - best "
             "alternative (" + ", ".join(short.values()) + ") | under any magnitudes: at most |",
             "|---|---|---|---|---|---|"]
    for r in out["rows"]:
        zs = []
        for c in CONDITIONS:
            m = r["margins"].get(c)
            zs.append("-" if m is None or m["z"] is None else f"{m['z']:+.1f}")
        mag = (r.get("magnitudes") or {}).get(r["function"])
        lines.append(f"| {r['variant']} | {r['function']} | {r['desired_best_in']}/6 | "
                     f"{r['alternatives_negative_in']}/6 | {' '.join(zs)} | "
                     f"{'-' if mag is None else str(mag['most_at_once']) + '/6'} |")
    return "\n".join(lines)


def magnitude_summary(rows: list[dict], function: str = "A_dov") -> dict | None:
    """Over a signals sweep's rows that carry the exact magnitude search: how many rows allow the desired behaviour
    to earn the most in k conditions at once (k = 0..6, under the best magnitudes of each), and per condition in
    how many rows no magnitudes let it."""
    got = [r["magnitudes"][function] for r in rows if (r.get("magnitudes") or {}).get(function)]
    if not got:
        return None
    return {"rows": len(got), "of": len(rows), **magnitude_counts(got)}


def magnitude_counts(searches: list[dict]) -> dict:
    """Over exact magnitude searches in short (``most_at_once``, ``never_first``; one per row or world): how many
    allow the desired behaviour to earn the most in k conditions at once (k = 0..6), and per condition in how many
    no magnitudes let it."""
    return {"most_at_once": [sum(g["most_at_once"] == k for g in searches) for k in range(7)],
            "never_first": {c: sum(c in g["never_first"] for g in searches) for c in CONDITIONS}}


def region(out: dict, function: str = "A_dov", threshold: float = 0.8) -> dict:
    """Which variants keep ``function`` converging in at least ``threshold`` of the trials (the learning measure),
    or make the desired behaviour earn the most under every condition (the signals measure)."""
    if out.get("measure") == "crossings":
        rows = out["rows"]
        return {"criterion": "a yield saves the pair time (by 2 SE) in more two-robot crossings than it costs",
                "holds": [r["variant"] for r in rows if r["yield_pays_in"] > r["yield_costs_in"]],
                "fails": [r["variant"] for r in rows if r["yield_pays_in"] <= r["yield_costs_in"]],
                "max_yield_pays_in": max((r["yield_pays_in"] for r in rows), default=None)}
    rows = [r for r in out["rows"] if r["function"] == function]
    if out.get("measure") == "signals":
        return {"function": function, "criterion": "desired behaviour earns the most in 6/6 conditions",
                "holds": [r["variant"] for r in rows if r["desired_best_in"] == len(CONDITIONS)],
                "fails": [r["variant"] for r in rows if r["desired_best_in"] < len(CONDITIONS)],
                "mean_desired_best_in": float(np.mean([r["desired_best_in"] for r in rows])) if rows else None}
    return {"function": function, "threshold": threshold,
            "holds": [r["variant"] for r in rows if r["converged_fraction"] >= threshold],
            "fails": [r["variant"] for r in rows if r["converged_fraction"] < threshold],
            "mean_converged_fraction": float(np.mean([r["converged_fraction"] for r in rows])) if rows else None}
