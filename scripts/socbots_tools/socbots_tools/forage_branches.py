"""``socbots forage branches``: what does one social decision change, everything else held fixed? (The premise,
one decision at a time.)

``forage ablate`` swaps a rule for a whole run, and ``forage encounters`` compares onsets at which the robots
happened to choose differently (different situations). This command asks the counterfactual question at single
decision points: from one and the same state, what happens if the deciding robot takes the desired behaviour, and
what if it takes each alternative?

The main line is the fixed desired policy (Fig. 3, ``DESIRED_POLICY``) on every robot, ``--seeds`` trials of
``--minutes`` (headless, the fixed-policy trial ``forage ablate`` runs; ``--preset`` and ``--set`` apply as
there). It is run twice: once to list the onsets of the ``--conditions`` (default all six), and again to branch
at the ones chosen: per trial and condition at most ``--max-onsets`` N, evenly spaced over the onsets in the order
they happened (all of them when there are no more than N; else onset floor((i + 1/2) n / N) of n, i = 0..N-1).
At a chosen onset the whole system (the World and every controller with its policy) is deep-copied just before
the controllers act at that tick, and one copy per social behaviour (``BEHAVIOURS``) runs ``--window`` seconds
from there (past the trial's end if need be). In branch b the deciding robot takes b at this onset; every other
decision, its own later ones included, follows the desired policy. All four branches are copies of the same
state, so they step identically until the choice differs (a copy does not exactly reproduce its original, so
branches are compared with branches, never with the main line). A branch counts only if its override was used:
the deciding robot fired that condition at that tick, about the same peer, and took b; an onset whose branches
did not all use it is counted (``skipped``) and left out.

Measured per branch over the window (counters after minus before; the onset tick's controller step included):

* ``me_progress``, ``peer_progress``, ``group_progress``: net progress events (the progress estimator's + minus
  its - events: ``direct_plus - direct_minus``, what D is made of) of the deciding robot, of the peer the
  condition is about (the four conditions with a peer; null for finding food, and for receiving a message, whose
  onset names the sender, which may be anywhere in radio range), and of all robots;
* ``deliveries``: drops at home, all robots; ``collisions``: robot-robot collisions (each counted once);
* ``interference_s``: the controllers' ``stats["interference_s"]`` summed over all robots, the kinds not chosen
  (avoid, disperse, backoff, contact, as ``forage ablate``); time stopped to yield is ``yield_s``, apart;
* ``reinforcement``: what this choice earns the deciding robot's learner cell (condition, b) under A_dov, in
  matrix units with the default weights (``--set learner.KEY`` changes m, n, o, v, w, alpha, beta, gamma and the
  observation times): from the choice until the window ends or the robot chooses that cell again, whichever is
  first, every ``policy.reinforce`` call the controller makes for the cell (direct D while an episode of the cell
  is open, D to store from a used stored location or an imitated behaviour, V from the peers), plus O at the
  choice if a learner would get it (b is the behaviour last observed under the condition within
  ``observation_expiry_s``, and the robot has not chosen b there within ``self_recent_s``); split into
  ``reinforcement_direct``, ``_observational`` and ``_vicarious``. Only the desired branch can choose the cell
  again (the main line never chooses an alternative under that condition); its credit after that cannot be told
  from the new choice's and is left out. ``reinforcement_window`` is everything the cell receives in the window,
  the later choices' too (it favours the desired behaviour: ``cell_choices`` counts the cell's choices in the
  window, this one included). ``reinforcement_episode`` is O at the choice plus the D credited to the choice's own
  episode (the episode's sum, which the robot reports to its peers). ``reinforcement_direct_all`` is every direct
  D the deciding robot's learner receives from the choice to the window's end, in any cell: minus
  ``reinforcement_direct``, what its later choices' cells took of the robot's progress.

The main line's policy returns what an A_dov learner would add for each signal (a fixed policy returns 0), so the
episode reports the robots exchange, and the credit that depends on them, are a learner's; no choice and no
motion depends on them, so the trajectories are the fixed-policy trial's.

Per condition it reports each behaviour's means over the onsets, and per alternative the paired differences,
desired minus alternative, taken within each onset. Standard errors are clustered by trial seed (CR1; every onset
of a trial shares its world, and the windows of nearby onsets overlap), so they need two seeds (null with one);
``*_se_onsets`` treats every onset as independent, for comparison. The desired behaviour is ahead of an
alternative on group progress (on the learner's reinforcement) when its paired difference is positive and at
least twice its seed-clustered SE.
"""
from __future__ import annotations

import argparse
import copy
import json
import logging
import time

import numpy as np

from learner_nodes.social import (BEHAVIOURS, CONDITIONS, DESIRED_POLICY, observation_due, recent_observation,
                                  signal_delta)
from socbots_tools.trial import TrialConfig

#: a trial result's layout; the key of a cached trial includes it
FORMAT = 2
#: the conditions whose onset is about a peer (the other two have no peer measures)
PEER_CONDITIONS = tuple(c for c in CONDITIONS if c.startswith(("near_", "too_near_")))
#: what each branch measures, in the order of the tables
MEASURES = ("group_progress", "me_progress", "peer_progress", "deliveries", "collisions", "interference_s", "yield_s",
            "reinforcement", "reinforcement_direct", "reinforcement_observational", "reinforcement_vicarious",
            "reinforcement_episode", "reinforcement_window", "reinforcement_direct_all", "cell_choices")
#: the measures a verdict is taken on
VERDICTS = {"group_progress": "ahead_on_group_progress", "reinforcement": "ahead_on_reinforcement"}
#: the standard error's key of a paired difference (as the brief's JSON names the two headline ones)
SE_KEY = {"group_progress": "paired_se", "reinforcement": "reinforcement_se"}
SOURCES = ("direct", "observational", "vicarious")


def condition_list(text: str) -> tuple[str, ...]:
    """argparse type: comma-separated social conditions, each known and listed once."""
    parts = [p.strip() for p in text.split(",")]
    if not text.strip() or any(not p for p in parts):
        raise argparse.ArgumentTypeError(f"expected comma-separated conditions, got {text!r}")
    bad = [p for p in parts if p not in CONDITIONS]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown condition(s) {bad}; known: {', '.join(CONDITIONS)}")
    if len(set(parts)) != len(parts):
        raise argparse.ArgumentTypeError(f"a condition is listed twice in {text!r}")
    return tuple(parts)


condition_list.__name__ = "condition list"


class BranchPolicy:
    """The main line's policy: ``mapping`` (condition -> behaviour), with one decision that can be overridden, and
    the ledger of what an A_dov learner's cell would receive once that decision is taken.

    ``override`` (condition, time key, occurrence, behaviour): the ``occurrence``-th choice for that condition at
    that time (``round(t, 3)``) returns ``behaviour``; ``hit`` says it happened. From then on ``ledger_window``
    sums by source everything that reaches the cell (condition, behaviour), and ``ledger`` what reaches it before
    the cell is chosen again (what this choice earns: after another choice of the cell the two cannot be told
    apart). ``reinforce`` returns what the learner would add (not
    0, as a fixed policy does), so the episode reports the controller sends are a learner's; no choice depends on
    it. ``observe`` and every choice are remembered as a learner remembers them, for O."""

    def __init__(self, mapping: dict[str, str], params):
        self.mapping = dict(mapping)
        self.p = params
        self.override: tuple | None = None
        self.seen = 0                       # choices at the override's condition and time so far
        self.hit = False
        self.cell: tuple[str, str] | None = None
        self.ledger = {s: 0 for s in SOURCES}
        self.ledger_window = {s: 0 for s in SOURCES}
        self.direct_all = 0                 # every direct D the learner receives from the choice on, in any cell
        self.o_at_choice = 0
        self.cell_choices = 0
        self.observed: dict[str, tuple[str, float]] = {}
        self.performed: dict[tuple[str, str], float] = {}

    def choose(self, condition: str, t: float) -> str | None:
        b = self.mapping.get(condition)
        ov = self.override
        if ov is not None and not self.hit and condition == ov[0] and round(float(t), 3) == ov[1]:
            if self.seen == ov[2]:
                b, self.hit, self.cell = ov[3], True, (condition, ov[3])
            self.seen += 1
        if b is None:
            return None
        if self.cell == (condition, b):
            self.cell_choices += 1
        o = self._observational(condition, b, float(t))
        if self.hit and self.cell_choices == 1 and self.cell == (condition, b):
            self.o_at_choice = o
        return b

    def _observational(self, c: str, b: str, t: float) -> int:
        """O for choosing ``b`` under ``c`` now, by the learner's rule (:func:`observation_due`; 0 if none)."""
        p = self.p
        last = self.performed.get((c, b))
        self.performed[(c, b)] = t
        if not observation_due(p, recent_observation(p, self.observed, c, t), b, last, t):
            return 0
        delta = round(p.beta * p.o)
        self._credit(c, b, "observational", delta)
        return delta

    def reinforce(self, condition: str, behaviour: str, source: str, sign: int, t: float) -> int:
        delta = signal_delta(self.p, source, sign)
        self._credit(condition, behaviour, source, delta)
        return delta

    def observe(self, condition: str, behaviour: str, t: float) -> None:
        self.observed[condition] = (behaviour, float(t))

    def _credit(self, c: str, b: str, source: str, delta: int) -> None:
        if self.hit and source == "direct":
            self.direct_all += int(delta)
        if self.cell == (c, b):
            self.ledger_window[source] += int(delta)
            if self.cell_choices == 1:
                self.ledger[source] += int(delta)


def _learner_params(learner: dict):
    from learner_nodes.social import SocialLearnerParams
    return SocialLearnerParams(**{**learner, "reinforcement": "A_dov"})


def main_line_start(spec: TrialConfig, learner: dict | None = None):
    """The world and controllers of the fixed-policy trial ``spec`` (mode fixed, the desired policy), each
    controller's policy a :class:`BranchPolicy`; returns (world, ctrls, first tick)."""
    from socbots_tools.forage_run import build_team
    world, ctrls, _ = build_team(spec)
    params = _learner_params(learner or {})
    for c in ctrls.values():
        c.policy = BranchPolicy(spec.policy or {}, params)
    return world, ctrls, world.step()


def main_line_ticks(spec: TrialConfig, world) -> int:
    """How many times the controllers act in a trial of ``spec.minutes`` (as in :func:`forage_run.run_trial`: at
    every tick from the first to the one at the trial's end)."""
    return int(round(spec.minutes * 60.0 / world.control_dt))


def step_controllers(world, ctrls: dict, tick) -> list[dict]:
    """Every controller acts on ``tick`` (as :func:`forage_run.run_trial` does); returns their events."""
    from socbots_tools.forage_run import act_on
    evs: list[dict] = []
    for rid in world.robot_ids:
        evs.extend(act_on(world, rid, ctrls[rid], tick))
    return evs


def onsets_in(evs: list[dict], conditions) -> list[dict]:
    """The onsets of ``conditions`` among one tick's events, each with its occurrence: how many onsets of the same
    condition the same robot had before it in this tick."""
    out, seen = [], {}
    for ev in evs:
        if ev["event"] != "social_condition":
            continue
        k = (ev["robot"], ev["condition"])
        occ = seen.get(k, 0)
        seen[k] = occ + 1
        if ev["condition"] in conditions:
            out.append({"t": round(float(ev["stamp"]), 3), "robot": int(ev["robot"]), "condition": ev["condition"],
                        "occurrence": occ, "peer": (ev.get("detail") or {}).get("peer"),
                        "behaviour": ev["behaviour"]})
    return out


def select(onsets: list[dict], max_onsets: int) -> list[dict]:
    """At most ``max_onsets`` of ``onsets`` (one condition, in the order they happened), evenly spaced."""
    n = len(onsets)
    if n <= max_onsets:
        return list(onsets)
    return [onsets[int((i + 0.5) * n / max_onsets)] for i in range(max_onsets)]


def _counters(world, ctrls: dict) -> dict[int, tuple]:
    from socbots_tools.forage_ablate import LOST
    return {rid: (c.stats["direct_plus"] - c.stats["direct_minus"], c.delivered,
                  sum(c.stats["interference_s"][k] for k in LOST), c.stats["interference_s"]["yield"],
                  world.stats[rid]["robot_collisions"]) for rid, c in ctrls.items()}


def run_branch(ckpt: tuple, onset: dict, behaviour: str, window_s: float, trace: bool = False) -> dict:
    """One branch: a deep copy of ``ckpt`` (world, controllers, tick, taken just before the controllers act at the
    onset's tick) in which the onset's robot takes ``behaviour`` at that onset, run ``window_s`` seconds.

    Returns ``used`` (the override was taken at that onset, about the same peer) and the measures (module
    docstring); with ``trace``, also every robot's ground truth before each tick's controllers act and the
    onset's social_condition event as the branch fired it."""
    world, ctrls, tick = copy.deepcopy(ckpt)
    rid, c, t0, peer = onset["robot"], onset["condition"], onset["t"], onset["peer"]
    pol = ctrls[rid].policy
    pol.override = (c, t0, onset["occurrence"], behaviour)
    before = _counters(world, ctrls)
    t_end = t0 + window_s
    first, used, fired, episode, ep_r = True, False, None, None, 0
    rows = []
    while tick.time < t_end - 1e-9:
        if trace:
            rows.append({str(r): world.ground_truth(r) for r in world.robot_ids})
        evs = step_controllers(world, ctrls, tick)
        if first:
            first = False
            mine = [o for o in onsets_in(evs, (c,)) if o["robot"] == rid and o["occurrence"] == onset["occurrence"]]
            fired = mine[0] if mine else None
            used = bool(pol.hit and round(float(tick.time), 3) == t0 and fired is not None
                        and fired["behaviour"] == behaviour and fired["peer"] == peer)
            ep = ctrls[rid].episode
            if ep is not None and ep["t0"] == float(tick.time) and ep["c"] == c and ep["b"] == behaviour:
                episode = ep  # its "R" keeps the episode's sum after it closes
            else:  # another onset of this robot's in the same tick ended it at once
                ep_r = next((ev["reinforcement"] for ev in evs if ev["event"] == "social_episode_end"
                             and ev["robot"] == rid and ev["condition"] == c and ev["behaviour"] == behaviour
                             and ev["detail"]["duration_s"] == 0.0), 0)
        tick = world.step()
    after = _counters(world, ctrls)
    d = {r: tuple(a - b for a, b in zip(after[r], before[r])) for r in before}
    if episode is not None:
        ep_r = episode["R"]
    out = {
        "used": used,
        "group_progress": sum(x[0] for x in d.values()),
        "me_progress": d[rid][0],
        "peer_progress": d[peer][0] if c in PEER_CONDITIONS and peer in d else None,
        "deliveries": sum(x[1] for x in d.values()),
        "collisions": sum(x[4] for x in d.values()) / 2.0,  # both robots count a collision
        "interference_s": round(sum(x[2] for x in d.values()), 6),
        "yield_s": round(sum(x[3] for x in d.values()), 6),
        "reinforcement": sum(pol.ledger.values()),
        **{f"reinforcement_{s}": pol.ledger[s] for s in SOURCES},
        "reinforcement_episode": int(pol.o_at_choice + ep_r),
        "reinforcement_window": sum(pol.ledger_window.values()),
        "reinforcement_direct_all": pol.direct_all,
        "cell_choices": pol.cell_choices,
    }
    if trace:
        out["trace"] = rows
        out["fired"] = fired
    return out


def run_branch_trial(job: dict) -> dict:
    """One trial (``job``: spec, learner, conditions, max_onsets, window_s, format): the main line twice, branching
    at the chosen onsets the second time. JSON-able; no wall time in what the summary reads but ``wall_s``."""
    w0 = time.perf_counter()
    spec = TrialConfig.from_dict(job["spec"])
    conds, window = tuple(job["conditions"]), float(job["window_s"])

    def main_line(at=None):
        world, ctrls, tick = main_line_start(spec, job["learner"])
        seen = []
        for k in range(main_line_ticks(spec, world)):
            if k:
                tick = world.step()
            if at is not None:
                at(world, ctrls, tick)
            seen += onsets_in(step_controllers(world, ctrls, tick), conds)
        return world, ctrls, tick, seen

    *_, listed = main_line()
    chosen = [o for c in conds for o in select([o for o in listed if o["condition"] == c], job["max_onsets"])]
    by_t: dict[float, list[dict]] = {}
    for o in chosen:
        by_t.setdefault(o["t"], []).append(o)
    records = []

    def branch_here(world, ctrls, tick):
        todo = by_t.get(round(float(tick.time), 3))
        if not todo:
            return
        ckpt = copy.deepcopy((world, ctrls, tick))
        for o in todo:
            br = {b: run_branch(ckpt, o, b, window) for b in BEHAVIOURS}
            records.append({**o, "used": all(x.pop("used") for x in br.values()), "branches": br})

    world, ctrls, tick, again = main_line(branch_here)
    records.sort(key=lambda r: (CONDITIONS.index(r["condition"]), r["t"], r["robot"], r["occurrence"]))
    res = {"format": FORMAT, "seed": spec.seed, "minutes": spec.minutes, "window_s": window, "sim_s": round(tick.time, 3),
           "onsets_seen": {c: sum(o["condition"] == c for o in listed) for c in conds},
           "main_line_reproduced": again == listed,
           "main_line": {"drops": sum(c.delivered for c in ctrls.values()),
                         "collisions": sum(world.stats[r]["robot_collisions"] for r in world.robot_ids) / 2.0},
           "onsets": records, "wall_s": round(time.perf_counter() - w0, 3)}
    return json.loads(json.dumps(res))  # what the cache gives back: the same types either way


def job_key(job: dict) -> str:
    from msgs_json.codec import stable_hash
    return f"branches_seed{job['spec']['seed']}_{stable_hash(job)}"


def _mean_se(x: list[float], clusters: list) -> tuple[float | None, float | None]:
    from socbots_tools.forage_encounters import clustered_mean_se
    if not x:
        return None, None
    return clustered_mean_se(np.asarray(x, float), np.asarray(clusters))


def summarize(trials: list[dict], conditions=CONDITIONS, desired: dict[str, str] = DESIRED_POLICY) -> dict:
    """Per condition: each behaviour's means over the used onsets, and desired minus each alternative, paired
    within an onset; SEs clustered by trial seed (``*_se_onsets``: every onset its own cluster)."""
    out: dict = {"trials": len(trials), "conditions": {}}
    for t in trials:
        if t.get("format") != FORMAT:
            raise ValueError(f"trial seed {t.get('seed')} has another format ({t.get('format')}, not {FORMAT}): "
                             "delete its cached trial and run it again")
    for c in conditions:
        recs = [(t["seed"], r) for t in trials for r in t["onsets"] if r["condition"] == c]
        used = [(s, r) for s, r in recs if r["used"]]
        seeds = [s for s, _ in used]
        onset_ids = list(range(len(used)))
        want = desired[c]
        beh = {}
        for b in BEHAVIOURS:
            row = {}
            for m in MEASURES:
                vals = [r["branches"][b][m] for _, r in used]
                if any(v is None for v in vals) or not vals:
                    row[m], row[m + "_se"] = None, None
                    continue
                row[m], row[m + "_se"] = _mean_se(vals, seeds)
            beh[b] = row
        alts = {}
        for b in BEHAVIOURS:
            if b == want:
                continue
            row = {}
            for m in MEASURES:
                dv = [None if r["branches"][want][m] is None else r["branches"][want][m] - r["branches"][b][m]
                      for _, r in used]
                se_key = SE_KEY.get(m, m + "_se")
                if not dv or any(v is None for v in dv):
                    row["paired_diff_" + m], row[se_key] = None, None
                    if m in SE_KEY:
                        row[se_key + "_onsets"] = None
                    continue
                row["paired_diff_" + m], row[se_key] = _mean_se(dv, seeds)
                if m in SE_KEY:
                    row[se_key + "_onsets"] = _mean_se(dv, onset_ids)[1]
            for m, flag in VERDICTS.items():
                d, se = row["paired_diff_" + m], row[SE_KEY[m]]
                row[flag] = bool(d is not None and se is not None and d > 0 and d >= 2 * se)
            alts[b] = row
        out["conditions"][c] = {
            "desired": want, "onsets": len(used), "skipped": len(recs) - len(used),
            "onsets_seen": sum(t["onsets_seen"].get(c, 0) for t in trials),
            "clusters": len(set(seeds)), "behaviours": beh, "alternatives": alts,
            "holds_on_group_progress": bool(used) and all(a["ahead_on_group_progress"] for a in alts.values()),
            "holds_on_reinforcement": bool(used) and all(a["ahead_on_reinforcement"] for a in alts.values()),
        }
    rows = out["conditions"].values()
    out["rules_measured"] = sum(r["onsets"] > 0 for r in rows)
    out["rules_holding_on_group_progress"] = sum(r["holds_on_group_progress"] for r in rows)
    out["rules_holding_on_reinforcement"] = sum(r["holds_on_reinforcement"] for r in rows)
    out["onsets_skipped"] = sum(r["skipped"] for r in rows)
    return out


def run_branches(seeds: int, seed0: int = 0, minutes: float = 10.0, conditions=CONDITIONS, max_onsets: int = 20,
                 window_s: float = 20.0, workers: int = 2, progress: bool = True, cache_dir: str | None = None,
                 forage: dict | None = None, learner: dict | None = None, config=None,
                 config_overrides: dict | None = None, executor=None) -> dict:
    """Every trial of seeds ``seed0 .. seed0 + seeds - 1`` through ``executor`` (kept in ``cache_dir``), and
    :func:`summarize` of them; ``onsets`` holds every onset's branch measures, per trial."""
    from socbots_tools.executor import LocalExecutor, run_jobs
    w0 = time.perf_counter()
    conds = [c for c in CONDITIONS if c in conditions]
    jobs = [{"format": FORMAT, "conditions": conds, "max_onsets": int(max_onsets), "window_s": float(window_s),
             "learner": dict(learner or {}),
             "spec": TrialConfig(mode="fixed", policy=dict(DESIRED_POLICY), seed=seed0 + i, minutes=minutes,
                                 forage=dict(forage or {}), config=config,
                                 config_overrides=dict(config_overrides or {})).to_dict()}
            for i in range(seeds)]
    world_log = logging.getLogger("sim_bridge.world")  # as forage_run.run_many: its throttled warnings are counted
    level = world_log.level
    world_log.setLevel(logging.ERROR)
    try:
        trials = run_jobs(run_branch_trial, jobs, [job_key(j) for j in jobs],
                          executor or LocalExecutor(workers, method="fork"), cache_dir=cache_dir, progress=progress,
                          desc="branches")
    finally:
        world_log.setLevel(level)
    out = summarize(trials, conds)
    out.update(seed=seed0, seeds=list(range(seed0, seed0 + seeds)), minutes=minutes, window_s=float(window_s),
               max_onsets=int(max_onsets), conditions_run=conds,
               main_line_reproduced=all(t["main_line_reproduced"] for t in trials),
               onsets={str(t["seed"]): t["onsets"] for t in trials},
               wall_s=round(time.perf_counter() - w0, 2))
    return out


def _f(x, fmt: str = "+.2f") -> str:
    return "-" if x is None else format(x, fmt)


def _pm(x, se, fmt: str = "+.2f") -> str:
    return "-" if x is None else f"{x:{fmt}}" + (f" ±{se:.2f}" if se is not None else "")


def format_table(out: dict) -> str:
    """Two Markdown tables: per (condition, behaviour) the means over the onsets; per (condition, alternative) the
    paired differences, desired minus alternative, with their seed-clustered SEs and the verdicts."""
    lines = [f"means per onset over a {out.get('window_s', 0):g} s window (± SE clustered by seed)", "",
             "| condition | behaviour | onsets | group progress | me | peer | deliveries | collisions | "
             "interference s | reinforcement of the choice | the cell's in the window (its choices) | "
             "direct D to all the robot's cells |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c, r in out["conditions"].items():
        for b in BEHAVIOURS:
            x = r["behaviours"][b]
            mark = " (desired)" if b == r["desired"] else ""
            lines.append(f"| {c} | {b}{mark} | {r['onsets']} | {_pm(x['group_progress'], x['group_progress_se'])} | "
                         f"{_f(x['me_progress'])} | {_f(x['peer_progress'])} | {_f(x['deliveries'], '.2f')} | "
                         f"{_f(x['collisions'], '.2f')} | {_f(x['interference_s'], '.1f')} | "
                         f"{_pm(x['reinforcement'], x['reinforcement_se'], '+.1f')} | "
                         f"{_f(x['reinforcement_window'], '+.1f')} ({_f(x['cell_choices'], '.2f')}) | "
                         f"{_f(x.get('reinforcement_direct_all'), '+.1f')} |")  # absent from format-1 results
    lines += ["", "desired minus alternative, paired within an onset (SE clustered by seed; ahead: > 0 by >= 2 SE)",
              "", "| condition | desired | alternative | onsets (skipped) | group progress | deliveries | "
              "interference s | reinforcement | ahead on progress / reinforcement |",
              "|---|---|---|---|---|---|---|---|---|"]
    for c, r in out["conditions"].items():
        for b, a in r["alternatives"].items():
            lines.append(f"| {c} | {r['desired']} | {b} | {r['onsets']} ({r['skipped']}) | "
                         f"{_pm(a['paired_diff_group_progress'], a['paired_se'])} | "
                         f"{_pm(a['paired_diff_deliveries'], a['deliveries_se'])} | "
                         f"{_pm(a['paired_diff_interference_s'], a['interference_s_se'], '+.1f')} | "
                         f"{_pm(a['paired_diff_reinforcement'], a['reinforcement_se'], '+.1f')} | "
                         f"{'yes' if a['ahead_on_group_progress'] else 'no'} / "
                         f"{'yes' if a['ahead_on_reinforcement'] else 'no'} |")
    return "\n".join(lines)
