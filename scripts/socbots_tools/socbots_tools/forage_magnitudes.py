"""The learning premise under every magnitude at once, from one random-choice run (``forage signals``).

The paper leaves m, n, o, v, w and the weights open (m > 0 > n, o > 0, v > 0 > w; alpha > beta >= gamma, summing
to 1). One choice adds round(alpha m) to A(c, b) per direct progress signal, round(alpha n) per regress, round(beta
o) per observation repeated, round(gamma v) and round(gamma w) per vicarious signal. With every behaviour chosen at
random, what the robots do does not depend on those numbers, so the *count* of each kind of signal one choice
brings is the same under all of them. The mean one choice earns is then a dot product:

    total(c, b) = a * P(c, b) + b * R(c, b) + c * O(c, b) + d * V+(c, b) + e * V-(c, b),

with (a, b, c, d, e) the five effective units (a, c, d > 0 > b, e; any such direction is reached by some integer
magnitudes under any weights the constraints allow, e.g. 0.5/0.3/0.2). One exception is handled exactly: the
credit a store gets when the behaviour it recorded is imitated takes the sign of that episode's weighted direct
sum (a * plus + b * minus), and a sum of 0 gives none and leaves the record for a later episode. So every
episode that imitated a record is listed, in order, with its counts, and the credits are replayed per direction.

``exact`` says it exactly, per reinforcement function: the largest margin by which the desired behaviour can lead
its best alternative under each condition, and the largest set of conditions in which it can lead at once (a
linear program per range of a / |b| in which every imitation credit keeps its sign, solved by enumerating its
vertices; the boundary is included, so it is the supremum over the open ranges). ``search`` walks a grid over the
directions (the simplex of |a| + |b| + ... = 1 at ``steps`` divisions, the sign of each unit fixed), which can
also ask for a lead of 2 SE. No ROS in this module.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from learner_nodes.social import BEHAVIOURS, CONDITIONS, DESIRED_POLICY, SocialLearnerParams, signal_delta

KEYS = ("direct+", "direct-", "observational+", "vicarious+", "vicarious-")
UNITS = ("a = round(alpha m)", "b = round(alpha n)", "c = round(beta o)", "d = round(gamma v)", "e = round(gamma w)")
SIGNS = np.array([1, -1, 1, 1, -1])
#: the units each function adds (A_d: D only; A_do: D and O; A_dov: all)
FUNCTION_UNITS = {"A_d": (0, 1), "A_do": (0, 1, 2), "A_dov": (0, 1, 2, 3, 4)}
#: the function a random-choice run must have summed for the sources a function's units need to be recorded
RECORDED_BY = {"A_d": ("A_d", "A_do", "A_dov"), "A_do": ("A_do", "A_dov"), "A_dov": ("A_dov",)}
DEFAULT_STEPS = {2: 200, 3: 60, 5: 30}


def units_of(p: SocialLearnerParams) -> dict[str, int]:
    """The five effective units of a learner's parameters, through its own rounding (``signal_delta``; O adds
    round(beta o))."""
    return {"a": signal_delta(p, "direct", 1), "b": signal_delta(p, "direct", -1), "c": round(p.beta * p.o),
            "d": signal_delta(p, "vicarious", 1), "e": signal_delta(p, "vicarious", -1)}


def default_units(function: str = "A_dov") -> np.ndarray:
    """The five effective units under the learner's default magnitudes and ``function``'s default weights."""
    return np.array(list(units_of(SocialLearnerParams(reinforcement=function)).values()), float)


def signal_tables(trials: list[dict]) -> dict:
    """Per trial: choices (T, C, B), signals by kind with the imitation credits taken out (T, C, B, K), and the
    imitating episodes as arrays (trial, store's condition index, record index, plus, minus), in order. Raises
    ValueError if a trial has no signal counts (a trial cached before they were recorded)."""
    T, C, B, K = len(trials), len(CONDITIONS), len(BEHAVIOURS), len(KEYS)
    n, s = np.zeros((T, C, B)), np.zeros((T, C, B, K))
    credits, records = [], {}
    store = BEHAVIOURS.index("store")
    for i, t in enumerate(trials):
        if "signal_counts" not in t:
            raise ValueError(f"trial seed {t.get('seed')} has no signal counts (run it again without its cache)")
        for r in t["robots"].values():
            n[i] += np.asarray(r["counts"], float)
        for k, cells in t["signal_counts"].items():
            for cb, v in cells.items():
                c, b = cb.split(":")
                s[i, CONDITIONS.index(c), BEHAVIOURS.index(b), KEYS.index(k)] += v
        for cond, record, sign, plus, minus in t.get("imitations", ()):
            ci = CONDITIONS.index(cond)
            if sign:
                s[i, ci, store, 0 if sign > 0 else 1] -= 1
            credits.append((i, ci, records.setdefault((i, record), len(records)), plus, minus))
    cr = np.array(credits, float).reshape(-1, 5)
    if len(cr):
        cr = cr[np.argsort(cr[:, 2], kind="stable")]  # grouped by record, each group in the order it came
    return {"choices": n, "signals": s, "credits": cr}


def totals(tables: dict, X: np.ndarray) -> np.ndarray:
    """Per direction (rows of X, the five units) and trial, the summed reinforcement per cell: (N, T, C, B)."""
    out = np.einsum("tcbk,nk->ntcb", tables["signals"], X)
    cr = tables["credits"]
    if len(cr):
        ab, back = np.unique(X[:, :2], axis=0, return_inverse=True)  # the credits depend on a and b alone
        credited = _credited(cr, ab)[back.reshape(-1)]
        add = np.where(credited > 0, X[:, 0:1], np.where(credited < 0, X[:, 1:2], 0.0))
        ti, ci = cr[:, 0].astype(int), cr[:, 1].astype(int)
        store = out[..., BEHAVIOURS.index("store")]  # a view, added to in the episodes' order (as a loop would)
        np.add.at(store, (slice(None), ti, ci), add)
    return out


def _credited(cr: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Per direction and imitating episode: the credit it gives its record's store (+1, -1) or 0. A record is
    credited by the first of its episodes whose weighted sum (a plus + b minus) is not 0, and only by that one."""
    r = X[:, 0:1] * cr[None, :, 3] + X[:, 1:2] * cr[None, :, 4]
    r = np.where(np.abs(r) < 1e-12, 0.0, r)
    nz = r != 0
    group = cr[:, 2].astype(int)
    start = np.r_[0, np.flatnonzero(np.diff(group)) + 1]
    run = np.cumsum(nz, axis=1)
    before = np.where(start > 0, run[:, np.maximum(start - 1, 0)], 0)  # credits given before each group starts
    within = run - np.repeat(before, np.diff(np.r_[start, len(cr)]), axis=1)
    return np.sign(r) * (nz & (within == 1))


def _simplex(k: int, steps: int):
    for comb in itertools.combinations(range(steps + k - 1), k - 1):
        prev, parts = -1, []
        for c in comb:
            parts.append(c - prev - 1)
            prev = c
        parts.append(steps + k - 2 - prev)
        yield parts


def directions(function: str, steps: int | None = None) -> np.ndarray:
    """The grid of signed unit directions for ``function`` (every unit it uses nonzero, the others 0)."""
    units = FUNCTION_UNITS[function]
    steps = steps or DEFAULT_STEPS[len(units)]
    pts = np.array([p for p in _simplex(len(units), steps) if all(p)], float) / steps
    X = np.zeros((len(pts), len(KEYS)))
    X[:, units] = pts * SIGNS[list(units)]
    return X


def evaluate(tables: dict, X: np.ndarray, desired: dict[str, str] = DESIRED_POLICY) -> dict:
    """Per direction: the per-choice means (pooled over trials), the margin of the desired behaviour over its best
    alternative per condition, and that margin in standard errors (per-trial means)."""
    tot = totals(tables, X)                                       # (N, T, C, B)
    n = tables["choices"]
    mean = tot.sum(1) / np.maximum(n.sum(0), 1)[None]             # (N, C, B)
    per = tot / np.maximum(n, 1)[None]                            # (N, T, C, B)
    seen = (n > 0).astype(float)[None]
    k = np.maximum(seen.sum(1), 2)
    avg = (per * seen).sum(1) / k
    se = np.sqrt(((per - avg[:, None]) ** 2 * seen).sum(1) / (k - 1) / k)   # (N, C, B)
    C = len(CONDITIONS)
    des = np.array([BEHAVIOURS.index(desired[c]) for c in CONDITIONS])
    mask = np.ones((C, len(BEHAVIOURS)), bool)
    mask[np.arange(C), des] = False
    diff = mean[:, np.arange(C), des][:, :, None] - mean
    z = diff / np.sqrt(se[:, np.arange(C), des][:, :, None] ** 2 + se ** 2 + 1e-12)
    margin = np.where(mask[None], diff, np.inf).min(-1)          # (N, C)
    zmin = np.where(mask[None], z, np.inf).min(-1)
    negative = np.where(mask[None], mean < 0, True).all(-1)      # every alternative earns less than nothing
    return {"mean": mean, "margin": margin, "z": zmin, "alternatives_negative": negative}


def _max_min(A: np.ndarray, b: np.ndarray, E: np.ndarray, f: np.ndarray) -> tuple[float, np.ndarray | None]:
    """max z[-1] subject to A z >= b and E z = f, by enumerating the vertices (the feasible set is bounded here):
    every choice of inequalities that, with the equalities, fixes z. Returns (max, argmax), (-inf, None) if none."""
    nz = A.shape[1]
    k = nz - len(E)
    combos = np.array(list(itertools.combinations(range(len(A)), k)))
    M = np.concatenate([A[combos], np.broadcast_to(E, (len(combos), *E.shape))], axis=1)
    rhs = np.concatenate([b[combos], np.broadcast_to(f, (len(combos), len(f)))], axis=1)
    ok = np.abs(np.linalg.det(M)) > 1e-12
    if not ok.any():
        return -math.inf, None
    z = np.linalg.solve(M[ok], rhs[ok][..., None])[..., 0]
    feasible = ((z @ A.T) >= b - 1e-9).all(1) & (np.abs(z @ E.T - f) < 1e-9).all(1)
    if not feasible.any():
        return -math.inf, None
    z = z[feasible]
    i = int(np.argmax(z[:, -1]))
    return float(z[i, -1]), z[i]


def _ratio_pieces(cr: np.ndarray) -> list[tuple[float, float]]:
    """The ranges of a / |b| between the ratios at which an imitating episode's sum changes sign (minus / plus),
    and those ratios themselves: [(lo, hi)], hi = inf for the last."""
    r = sorted({float(q / p) for p, q in cr[:, 3:5] if p > 0 and q > 0})
    edges = [0.0, *r, math.inf]
    pieces = [(lo, hi) for lo, hi in zip(edges[:-1], edges[1:])]
    return pieces + [(x, x) for x in r]


def _piece_coefficients(tables: dict, lo: float, hi: float) -> np.ndarray:
    """Per-choice signal counts (C, B, K) for every direction whose a / |b| lies in [lo, hi] (a range in which
    every imitation credit keeps its sign, from ``_ratio_pieces``): the counts without the credits, plus the
    credits given there, replayed at one ratio inside the range."""
    n = tables["choices"].sum(0)
    coef = tables["signals"].sum(0) / np.maximum(n, 1)[..., None]
    cr = tables["credits"]
    if len(cr):
        if lo == hi:
            rho = lo
        elif hi == math.inf:
            rho = 1.0 if lo == 0 else lo * 2  # (no ratio at which a credit changes sign: any finite one)
        else:
            rho = hi * 0.5 if lo == 0 else (lo + hi) / 2
        X = np.zeros((1, len(KEYS)))
        X[0, 0], X[0, 1] = rho, -1.0
        store = BEHAVIOURS.index("store")
        credited = _credited(cr, X)[0]
        for j in np.flatnonzero(credited):
            ci = int(cr[j, 1])
            coef[ci, store, 0 if credited[j] > 0 else 1] += 1.0 / max(n[ci, store], 1)
    return coef


def pieces(tables: dict) -> list[tuple[float, float, np.ndarray]]:
    """Each range of a / |b| (``_ratio_pieces``; the whole range when there is no imitating episode) with its
    per-choice signal counts (``_piece_coefficients``)."""
    cr = tables["credits"]
    return [(lo, hi, _piece_coefficients(tables, lo, hi))
            for lo, hi in (_ratio_pieces(cr) if len(cr) else [(0.0, math.inf)])]


def sup_margin(tables: dict, function: str, conditions, desired: dict[str, str] = DESIRED_POLICY,
               ranges: list | None = None) -> dict:
    """The largest t such that some magnitudes give the desired behaviour a margin of at least t over every
    alternative under every one of ``conditions`` at once (units with |units| summing to 1; the boundary included,
    so this is the supremum over m > 0 > n, o > 0, v > 0 > w): a linear program per range of a / |b|, solved
    exactly by enumerating its vertices. t <= 0: no magnitudes make the desired behaviour earn strictly the most
    under all of them. ``ranges``: ``pieces(tables)``, if already made."""
    units = list(FUNCTION_UNITS[function])
    nu = len(units)
    ia, ib = units.index(0), units.index(1)
    best, arg = -math.inf, None
    for lo, hi, coef in ranges if ranges is not None else pieces(tables):
        rows = []
        for c in conditions:
            ci, di = CONDITIONS.index(c), BEHAVIOURS.index(desired[c])
            rows += [[*(coef[ci, di, units] - coef[ci, bi, units]), -1.0] for bi in range(len(BEHAVIOURS)) if bi != di]
        for j, u in enumerate(units):  # each unit's sign
            rows.append([float(SIGNS[u]) if k == j else 0.0 for k in range(nu)] + [0.0])
        rows.append([1.0 if k == ia else lo if k == ib else 0.0 for k in range(nu)] + [0.0])  # a >= lo |b|
        if hi != math.inf:
            rows.append([-1.0 if k == ia else -hi if k == ib else 0.0 for k in range(nu)] + [0.0])  # a <= hi |b|
        E = np.array([[*(float(SIGNS[u]) for u in units), 0.0]])
        t, z = _max_min(np.array(rows), np.zeros(len(rows)), E, np.array([1.0]))
        if t > best:
            best, arg = t, z
    x = np.zeros(len(KEYS))
    if arg is not None:
        x[units] = arg[:-1]
    return {"margin": round(best, 6), "units": _units_dict(x)}


def exact(tables: dict, function: str, desired: dict[str, str] = DESIRED_POLICY) -> dict:
    """Per condition, ``sup_margin`` alone (with the margin in SE at that direction); and the largest set of
    conditions under which some magnitudes make the desired behaviour earn strictly the most at once."""
    per, ranges = {}, pieces(tables)
    for c in CONDITIONS:
        r = sup_margin(tables, function, [c], desired, ranges)
        x = np.array([[r["units"][k] for k in "abcde"]])
        r["z"] = round(float(evaluate(tables, x, desired)["z"][0, CONDITIONS.index(c)]), 2)
        per[c] = r
    possible = [c for c in CONDITIONS if per[c]["margin"] > 0]
    joint = {"conditions": [], "margin": None, "units": None}
    for k in range(len(possible), 0, -1):
        found = []
        for subset in itertools.combinations(possible, k):
            r = sup_margin(tables, function, subset, desired, ranges)
            if r["margin"] > 0:
                found.append((r["margin"], list(subset), r["units"]))
        if found:
            m, subset, u = max(found, key=lambda f: f[0])
            joint = {"conditions": subset, "margin": m, "units": u, "sets": len(found)}
            break
    return {"per_condition": per, "never_first": [c for c in CONDITIONS if per[c]["margin"] <= 0],
            "largest_joint": joint}


def _units_dict(x: np.ndarray) -> dict:
    return {u.split(" =")[0]: round(float(v), 4) for u, v in zip(UNITS, x)}


def search(trials: list[dict], functions=("A_d", "A_do", "A_dov"), steps: int | None = None,
           desired: dict[str, str] = DESIRED_POLICY, tables: dict | None = None) -> dict:
    """For each function: over every grid direction, in how many conditions the desired behaviour earns the most
    per choice (by its mean, and by 2 SE), the best direction, and per condition the share of directions under
    which it is first. ``tables``: ``signal_tables(trials)``, if already made."""
    tables = signal_tables(trials) if tables is None else tables
    out: dict = {"units": list(UNITS), "trials": len(trials), "imitating_episodes": int(len(tables["credits"])),
                 "functions": {}}
    for fn in functions:
        X = directions(fn, steps)
        ev = evaluate(tables, X, desired)
        first = ev["margin"] > 0
        first2 = ev["z"] >= 2.0
        both = first & ev["alternatives_negative"]
        count, count2 = first.sum(1), first2.sum(1)
        i = int(np.lexsort((ev["margin"].min(1), count))[-1])  # most conditions, then the widest smallest margin
        out["functions"][fn] = {
            "directions": int(len(X)),
            "steps": int(steps or DEFAULT_STEPS[len(FUNCTION_UNITS[fn])]),
            "desired_first_histogram": np.bincount(count, minlength=7).tolist(),
            "max_desired_first": int(count.max()),
            "max_desired_first_by_2se": int(count2.max()),
            "max_desired_first_and_alternatives_negative": int(both.sum(1).max()),
            "share_desired_first": {c: round(float(first[:, j].mean()), 4) for j, c in enumerate(CONDITIONS)},
            "never_first": [c for j, c in enumerate(CONDITIONS) if not first[:, j].any()],
            "best": {"units": _units_dict(X[i]),
                     "desired_first_in": [c for j, c in enumerate(CONDITIONS) if first[i, j]],
                     "margin": {c: round(float(ev["margin"][i, j]), 4) for j, c in enumerate(CONDITIONS)},
                     "z": {c: round(float(ev["z"][i, j]), 2) for j, c in enumerate(CONDITIONS)}},
        }
    return out


def default_check(trials: list[dict], function: str = "A_dov", tables: dict | None = None) -> float:
    """The largest difference between the run's summed reinforcement per cell and the one the signal counts
    predict under the default units (0 when the counts say everything the sums say)."""
    tables = signal_tables(trials) if tables is None else tables
    pred = totals(tables, default_units(function)[None])[0].sum(0)
    got = np.zeros_like(pred)
    for t in trials:
        for cells in t.get("matrix_by_source", {}).values():
            for cb, v in cells.items():
                c, b = cb.split(":")
                got[CONDITIONS.index(c), BEHAVIOURS.index(b)] += v
    return float(np.abs(pred - got).max())


def usable_functions(function: str) -> tuple[str, ...]:
    """The functions whose units a random-choice run summing ``function`` recorded."""
    return tuple(f for f in FUNCTION_UNITS if function in RECORDED_BY[f])


def inexact(forage: dict | None) -> str | None:
    """Why the counts do not say what a choice earns under other magnitudes in this world, or None. With V sent
    to the peer's or my own cell (``vicarious_target`` peer or own) its sign is that of the peer's weighted episode
    sum, which the counts do not carry."""
    target = (forage or {}).get("vicarious_target", "interaction")
    if target != "interaction":
        return f"forage.vicarious_target={target!r}: the sign of V depends on the peers' magnitudes"
    return None


def _described(trials: list[dict], forage: dict | None) -> dict | None:
    """``signal_tables(trials)``, or None when a trial has no signal counts or the world is not one the counts
    describe (``inexact``)."""
    if inexact(forage) is not None or not trials or any("signal_counts" not in t for t in trials):
        return None
    return signal_tables(trials)


def exact_summary(trials: list[dict], function: str, forage: dict | None = None) -> dict | None:
    """Per function the run recorded, ``exact`` in short: the most conditions at once under any magnitudes, which,
    and the conditions under which no magnitudes make the desired behaviour earn strictly the most. None as for
    ``magnitude_search``."""
    tables = _described(trials, forage)
    if tables is None:
        return None
    out = {}
    for fn in usable_functions(function):
        ex = exact(tables, fn)
        out[fn] = {"most_at_once": len(ex["largest_joint"]["conditions"]),
                   "conditions": ex["largest_joint"]["conditions"], "never_first": ex["never_first"]}
    return out


def magnitude_search(trials: list[dict], function: str, forage: dict | None = None) -> dict | None:
    """``search`` over the functions the run recorded, with the default check; None when a trial has no signal
    counts or the world is not one the counts describe (``inexact``)."""
    tables = _described(trials, forage)
    if tables is None:
        return None
    out = search(trials, usable_functions(function), tables=tables)
    for fn, r in out["functions"].items():
        r["exact"] = exact(tables, fn)
    out["default_check"] = default_check(trials, function, tables)
    return out


def _units_text(units: dict) -> str:
    return ", ".join(f"{k} {v:+.3g}" for k, v in units.items() if v)


def format_table(res: dict) -> str:
    lines = ["| function | the most conditions at once (exact) | those conditions | never the most under (exact) | "
             "grid: directions, at most / by 2 SE |", "|---|---|---|---|---|"]
    for fn, r in res["functions"].items():
        ex = r["exact"]
        j = ex["largest_joint"]
        lines.append(f"| {fn} | {len(j['conditions'])}/6 | {', '.join(j['conditions']) or '-'} | "
                     f"{', '.join(ex['never_first']) or '-'} | {r['directions']}: {r['max_desired_first']}/6, "
                     f"{r['max_desired_first_by_2se']}/6 |")
    return "\n".join(lines)


def format_closest(res: dict, function: str = "A_dov") -> str:
    """Per condition, how far past its best alternative the desired behaviour can get under any magnitudes."""
    r = res["functions"][function]
    lines = ["| condition | desired | largest margin over the best alternative (units per choice) | in SE there | "
             "at | grid directions where it earns the most |", "|---|---|---|---|---|---|"]
    for c in CONDITIONS:
        e = r["exact"]["per_condition"][c]
        lines.append(f"| {c} | {DESIRED_POLICY[c]} | {e['margin']:+.4f} | {e['z']:+.2f} | {_units_text(e['units'])} | "
                     f"{100 * r['share_desired_first'][c]:.1f} % |")
    return "\n".join(lines)


def example_magnitudes(units: dict, steps: int, function: str = "A_dov") -> dict:
    """Integer learner magnitudes (m, n, o, v, w under ``function``'s default weights) whose effective units are
    ``units`` x ``steps`` (a grid direction's units are multiples of 1 / steps), checked through the learner's own
    rounding (``signal_delta``). Raises ValueError if no such integers exist for a unit."""
    p = SocialLearnerParams(reinforcement=function)
    target = {k: int(round(units[k] * steps)) for k in ("a", "b", "c", "d", "e")}
    weight = {"m": p.alpha, "n": p.alpha, "o": p.beta, "v": p.gamma, "w": p.gamma}
    unit_of = {"m": "a", "n": "b", "o": "c", "v": "d", "w": "e"}
    out = {}
    for k, u in unit_of.items():
        if target[u] == 0:
            continue
        if weight[k] == 0:
            raise ValueError(f"{function} gives {k} no weight, so unit {u} cannot be {target[u]}")
        out[k] = int(round(target[u] / weight[k]))
    got = units_of(SocialLearnerParams(reinforcement=function, **out))
    bad = {u: (got[u], t) for u, t in target.items() if t and got[u] != t}
    if bad:
        raise ValueError(f"no integer magnitudes give units {bad} under {function}'s weights")
    return out
