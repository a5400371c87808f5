"""Headless foraging trials: one World, four ForagingControllers, four policies, stepped in process. No ROS.

The same controller and learner code the ROS nodes wrap; the loop below is
exactly what the nodes do over topics: sensors/positions/radio in, cmd_vel,
gripper and radio out, once per control tick.

Seeding: :mod:`msgs_json.seeding`, as in the node graph: the world seed, then per robot a controller stream
and a learner stream, all from the master seed.
"""
from __future__ import annotations

import copy
import json
import logging
import math
import time

import numpy as np

from msgs_json.arena import merge
from msgs_json.seeding import robot_seed_sequences, world_seed
from learner_nodes.social import (CONDITIONS, REINFORCEMENT_FUNCTIONS, FixedPolicy, SocialLearner,
                                  SocialLearnerParams, greedy_policy, social_policy)
from robot_nodes.foraging import INTERFERENCE, ForagingController, ForagingParams
from socbots_tools.trial import TrialConfig

MODES = ("greedy", "social", "fixed") + REINFORCEMENT_FUNCTIONS

#: Named readings of the paper's open choices: ForagingParams ("forage"), SocialLearnerParams ("learner") and
#: arena config ("config") overrides. "default" is the code's defaults. "stop7" is the reading committed before the
#: social-incentive work (results/forage up to that point): yield ends as soon as no peer is in range, broadcast sends the food
#: last found, every social report heard is recorded for imitation, vicarious reinforcement goes to the peer's
#: (condition, behaviour) from its episode report, no information credit, the local search of the stop-7
#: controller, pucks press the bump strip, collisions never knock a puck loose, the IR avoidance reacts at once
#: (no ``ir_latency_s``) and steers back to its goal as soon as the front is clear (no ``avoid_commit_s``).
PRESETS: dict[str, dict[str, dict]] = {
    "default": {"forage": {}, "learner": {}, "config": {}},
    "stop7": {"forage": {"yield_min_s": 0.0, "yield_until": "interfere", "broadcast_location": "food",
                         "store_records": "heard", "store_without_peer": False, "message_memory_s": 1e9,
                         "store_dedup": False,
                         "vicarious_target": "peer", "info_credit": False, "imitation_credit": False,
                         "local_search_turn_gain": 1.0, "local_search_speed": 1.0,
                         "local_search_on_goto_approach": False, "ir_latency_s": 0.0, "avoid_commit_s": 0.0},
              "learner": {},
              "config": {"robot": {"bump_senses_pucks": True}, "gripper": {"knock_loose_speed": 1e9}}},
    # the interference mechanisms in the basis behaviours, on (README, "Interference that costs"): measured, they
    # made the premise hold for fewer rules, so the default leaves them off
    "interference": {"forage": {"ir_latency_s": 0.3, "avoid_commit_s": 1.5}, "learner": {}, "config": {}},
}


def preset(name: str) -> dict[str, dict]:
    """A copy of a named preset; ValueError names the known ones."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; known: {sorted(PRESETS)}")
    return copy.deepcopy(PRESETS[name])


def deep_merge(a: dict, b: dict) -> dict:
    """``a`` with ``b`` merged in, recursively for dicts (copies; neither input changes)."""
    return merge(copy.deepcopy(a), b)


def build_config(spec: TrialConfig) -> dict:
    from msgs_json.arena import load_config
    cfg = load_config(spec.config)
    return deep_merge(cfg, spec.config_overrides) if spec.config_overrides else cfg


def act_on(world, rid: int, ctrl, tick) -> list[dict]:
    """Robot ``rid``'s controller acts on ``tick`` and the world takes its commands (wheels, gripper, radio);
    returns the controller's events."""
    act = ctrl.step(tick.time, tick.sensors[rid], tick.positions.get(rid), tick.radio_rx.get(rid, ()))
    world.set_cmd_vel(rid, act.v, act.w)
    if act.gripper:
        world.set_gripper(rid, act.gripper)
    if act.radio_tx is not None:
        world.radio_send(rid, act.radio_tx)
    return act.events


def run_trial(spec: TrialConfig | dict) -> dict:
    """Run one trial; returns a JSON-able result dict."""
    if isinstance(spec, dict):
        spec = TrialConfig.from_dict(spec)
    if spec.mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {spec.mode!r}")
    wall0 = time.perf_counter()
    world, ctrls, learners = build_team(spec)
    rec = TrialRecorder(spec, world, ctrls, learners)
    tick = world.step()
    while True:
        c0 = time.perf_counter()
        for rid in world.robot_ids:
            rec.controller_events(rid, act_on(world, rid, ctrls[rid], tick))
        for lrn in learners.values():
            rec.learner_events(lrn.drain_events())
        rec.ctrl_s += time.perf_counter() - c0
        if rec.after_tick(tick.time):
            break
        tick = world.step()
    return rec.result(tick.time, time.perf_counter() - wall0)


def build_team(spec: TrialConfig):
    """The world, and per robot a controller and its policy (a learner for A_d/A_do/A_dov), seeded as a
    robot process seeds its own (:mod:`msgs_json.seeding`)."""
    from sim_bridge.world import World
    cfg = build_config(spec)
    world = World(config=cfg, n_robots=spec.n_robots, seed=world_seed(spec.seed))
    fparams = ForagingParams.from_arena_config(cfg, **spec.forage)
    ctrls, learners = {}, {}
    for rid in world.robot_ids:
        ctrl_seq, learner_seq = robot_seed_sequences(spec.seed, rid)
        if spec.mode in REINFORCEMENT_FUNCTIONS:
            pol = SocialLearner(rid, SocialLearnerParams(reinforcement=spec.mode, **spec.learner),
                                np.random.default_rng(learner_seq))
            learners[rid] = pol
        elif spec.mode == "fixed":
            pol = FixedPolicy(spec.policy or {}, "fixed")
        else:
            pol = social_policy() if spec.mode == "social" else greedy_policy()
        ctrls[rid] = ForagingController(rid, fparams, np.random.default_rng(ctrl_seq), pol)
    return world, ctrls, learners


class TrialRecorder:
    """What a headless trial measures, tick by tick, and the result it adds up to."""

    def __init__(self, spec: TrialConfig, world, ctrls: dict, learners: dict):
        self.spec, self.world, self.ctrls, self.learners = spec, world, ctrls, learners
        self.n_pucks = world.n_pucks
        self.t_end = spec.minutes * 60.0
        self.curve_t, self.curve_pucks, self.curve_frac = [], [], []
        self.curve_frac_robot = {rid: [] for rid in learners}
        self.t80 = self.t80_first = None
        self.snapshot = None
        self.next_rec = 0.0
        self.event_counts: dict[str, int] = {}
        self.decisions: dict[int, list] = {}      # robot -> its first social decisions (spec.first_decisions)
        self.episode_stats: dict[str, list] = {}  # "c:b" -> [n, sum, sum of squares] of the direct sum per episode
        self.by_source: dict[str, dict] = {}      # source -> "c:b" -> summed matrix contribution (all robots)
        self.signal_counts: dict[str, dict] = {}  # "direct+", "direct-", ... -> "c:b" -> signals delivered (all robots)
        # every episode that imitated what a store recorded, in order: [store's condition, the record (robot, the
        # episode's condition, when it was stored), the credit's sign (0: none, the episode's sum was 0), the
        # episode's direct + and - signals]
        self.imitations: list[list] = []
        self.ctrl_s = 0.0                         # wall time in the controllers and learners
        self.encounters = None                    # the judge's encounter record (spec.encounters_s > 0)
        self.too_near_onset: dict[tuple[int, int], float] = {}  # (robot, peer) -> its latest too-near onset, s
        self.knocked = {rid: 0 for rid in world.robot_ids}     # knocked-loose pucks seen so far, per robot
        self.knocks: list[dict] = []                           # each knock in its social context (knock_record)
        if spec.encounters_s > 0:
            from socbots_tools.encounter_log import EncounterLog
            self.encounters = EncounterLog(world, ctrls, spec.encounters_s, 2.0 * world.config["robot"]["radius"])

    def controller_events(self, rid: int, events: list[dict]) -> None:
        for ev in events:
            self.event_counts[ev["event"]] = self.event_counts.get(ev["event"], 0) + 1
            if ev["event"] == "social_condition" and len(self.decisions.get(rid, ())) < self.spec.first_decisions:
                self.decisions.setdefault(rid, []).append(decision(ev))
            if ev["event"] == "social_condition" and self.encounters is not None:
                self.encounters.onset(ev["stamp"], rid, ev)
            if (ev["event"] == "social_condition" and str(ev.get("condition")).startswith("too_near")
                    and (ev.get("detail") or {}).get("peer") is not None):
                self.too_near_onset[(rid, int(ev["detail"]["peer"]))] = float(ev["stamp"])
            if ev["event"] == "social_episode_end":
                _acc(self.episode_stats, f"{ev['condition']}:{ev['behaviour']}", ev["reinforcement"])
                im = (ev.get("detail") or {}).get("imitation")
                if im:
                    r = ev["reinforcement"]
                    self.imitations.append([im["condition"], f"{rid}:{ev['condition']}:{im['stored_s']!r}",
                                            (r > 0) - (r < 0), im["plus"], im["minus"]])

    def learner_events(self, events: list[dict]) -> None:
        for ev in events:
            if ev["event"] == "reinforcement":
                k = f"{ev['condition']}:{ev['behaviour']}"
                src = self.by_source.setdefault(ev["source"], {})
                src[k] = src.get(k, 0) + ev["reinforcement"]
                cnt = self.signal_counts.setdefault(ev["source"] + ("+" if ev["reinforcement"] > 0 else "-"), {})
                cnt[k] = cnt.get(k, 0) + 1

    def after_tick(self, t: float) -> bool:
        """Record this tick; True when the trial is over."""
        spec, world = self.spec, self.world
        if self.encounters is not None:
            self.encounters.tick(t)
        stats = world.stats
        for rid in world.robot_ids:
            n = stats[rid]["knocked_loose"]
            if n > self.knocked[rid]:
                self.knocked[rid] = n
                self.knocks.append(knock_record(t, rid, world, self.ctrls, self.too_near_onset))
        home = world.pucks_at_home()
        if self.t80 is None and home >= 0.8 * self.n_pucks:
            self.t80 = t
        if self.t80_first is None and world.pucks_delivered() >= 0.8 * self.n_pucks:
            self.t80_first = t
        if t >= self.next_rec - 1e-9:
            self.next_rec += spec.record_every_s
            self.curve_t.append(round(t, 3))
            self.curve_pucks.append(home)
            if self.learners:
                fr = [lrn.policy_fraction(t) for lrn in self.learners.values()]
                self.curve_frac.append(float(np.mean(fr)))
                for rid, lrn in self.learners.items():
                    self.curve_frac_robot[rid].append(lrn.policy_fraction(t))
        if self.snapshot is None and spec.snapshot_at_s is not None and t >= spec.snapshot_at_s:
            self.snapshot = world.snapshot()
            for r in self.snapshot["robots"]:
                r["behaviour"] = self.ctrls[r["id"]].state
        if t >= self.t_end - 1e-9:
            return True
        return (spec.stop_fraction is not None and home >= spec.stop_fraction * self.n_pucks
                and world.pucks_delivered() >= spec.stop_fraction * self.n_pucks)

    def result(self, t: float, wall_s: float) -> dict:
        spec, world, ctrls = self.spec, self.world, self.ctrls
        res = {
            "mode": spec.mode, "seed": spec.seed, "minutes": spec.minutes, "sim_s": round(t, 3),
            "n_pucks": self.n_pucks, "pucks_home": world.pucks_at_home(),
            "t80_s": self.t80, "t80_first_s": self.t80_first, "pucks_delivered": world.pucks_delivered(),
            "drops": sum(c.delivered for c in ctrls.values()),
            "interference_s": {k: round(sum(c.stats["interference_s"][k] for c in ctrls.values()), 2)
                               for k in INTERFERENCE},
            "wall_s": round(wall_s, 3), "controller_wall_s": round(self.ctrl_s, 3),
            "curve": {"t": self.curve_t, "pucks_home": self.curve_pucks},
            "events": self.event_counts,
            "episode_direct": {k: {"n": v[0], "mean": v[1] / v[0],
                                   "sd": float(np.sqrt(max(0.0, v[2] / v[0] - (v[1] / v[0]) ** 2)))}
                               for k, v in sorted(self.episode_stats.items())},
            "matrix_by_source": self.by_source,
            "signal_counts": self.signal_counts,  # imitation credits included (also listed with "imitations")
            "imitations": self.imitations,
            "robots": {str(rid): {"stats": c.stats, "delivered": c.delivered} for rid, c in ctrls.items()},
            "world_stats": _sum_stats(world.stats),
            "knocks": self.knocks,
        }
        if self.learners:
            res["curve"]["policy_fraction"] = self.curve_frac
            res["curve"]["policy_fraction_robot"] = {str(k): v for k, v in self.curve_frac_robot.items()}
            res.update(self._learning(t, res["robots"]))
        if self.snapshot is not None:
            res["snapshot"] = self.snapshot
        if self.encounters is not None:
            res["encounters"] = self.encounters.result()
        if spec.first_decisions:
            res["first_decisions"] = {str(rid): self.decisions.get(rid, []) for rid in world.robot_ids}
        return res

    def _learning(self, t: float, robots: dict) -> dict:
        """Each learner's end state into ``robots``, its checkpoint written; returns the team's learning."""
        spec = self.spec
        learned = {}
        for rid, lrn in self.learners.items():
            st = lrn.state_dict(t)
            learned[rid] = st["learned"]
            robots[str(rid)].update({
                "matrix": st["matrix"], "learned": st["learned"], "policy_fraction": lrn.policy_fraction(t),
                "greedy": {c: lrn.greedy(c) for c in CONDITIONS},
                "counts": st["detail"]["counts"], "totals": lrn.totals, "n_signals": lrn.n_signals,
                "selection_counts": lrn.selection_counts,
                "converged": lrn.policy_fraction(t) == 1.0})
            if spec.checkpoint_dir:
                import os
                os.makedirs(spec.checkpoint_dir, exist_ok=True)
                with open(os.path.join(spec.checkpoint_dir, f"{spec.mode}_seed{spec.seed}_robot{rid}.json"), "w") as f:
                    json.dump(st, f)
        return group_learning(learned, {rid: lrn.policy_fraction(t) for rid, lrn in self.learners.items()})


def knock_record(t: float, rid: int, world, ctrls: dict, too_near_onset: dict) -> dict:
    """A puck knocked out of robot ``rid``'s gripper in the world step that ended at ``t``, in its social context.

    The robot it collided with is the nearest one (ground truth). ``lead_s``: how long before the knock the
    pair's latest too-near onset came (either robot's, with the other; None if there was none). ``yield_s``:
    per robot of the pair that was yielding at the knock, how long its yield had lasted. Only what began
    before ``t`` counts: the controllers acting on the tick that ends at ``t`` already sensed the knock."""
    me = world.ground_truth(rid)
    dist = {}
    for o in world.robot_ids:
        if o != rid:
            gt = world.ground_truth(o)
            dist[o] = math.hypot(gt["x"] - me["x"], gt["y"] - me["y"])
    other = min(dist, key=dist.get)
    onsets = [too_near_onset.get(k) for k in ((rid, other), (other, rid))]
    onsets = [x for x in onsets if x is not None and x < t]
    yielding = {}
    for r in (rid, other):
        ep = ctrls[r].acting_episode()
        if ep is not None and ep[1] == "yield" and ep[3] < t:
            yielding[str(r)] = round(t - ep[3], 3)
    return {"t": round(t, 3), "carrier": rid, "other": other,
            "lead_s": round(t - max(onsets), 3) if onsets else None, "yield_s": yielding}


def decision(ev: dict) -> dict:
    """A social decision as both runners report it: a ``social_condition`` event of the controller."""
    return {"t": round(float(ev["stamp"]), 3), "condition": ev["condition"], "behaviour": ev["behaviour"],
            "peer": (ev.get("detail") or {}).get("peer")}


def group_learning(learned: dict, fractions: dict) -> dict:
    """A team's learning from each robot's learned times (condition -> s or None) and policy fraction.

    The group has learned a rule when every robot has; the group time is the latest robot's. The
    trial converged when every robot holds the whole desired policy. Used by the headless runner
    and by ``forage learn --ros`` alike.
    """
    from msgs_json.topics import robot_order
    rids = sorted(learned, key=robot_order)  # one order of summing, however the robots' results came in
    rule = {}
    for c in CONDITIONS:
        ts = [learned[r][c] for r in rids]
        rule[c] = None if any(x is None for x in ts) else max(ts)
    return {
        "rule_learned_s": rule,
        "rule_learned_any_s": {c: min((learned[r][c] for r in rids if learned[r][c] is not None), default=None)
                               for c in CONDITIONS},
        "policy_fraction": float(np.mean([fractions[r] for r in rids])),
        "robots_converged_fraction": float(np.mean([fractions[r] == 1.0 for r in rids])),
        "converged": all(fractions[r] == 1.0 for r in rids),
        "rule_fraction_by_condition": {c: float(np.mean([learned[r][c] is not None for r in rids]))
                                       for c in CONDITIONS},
    }


def _acc(d: dict, key: str, x: float) -> None:
    a = d.setdefault(key, [0, 0.0, 0.0])
    a[0] += 1
    a[1] += x
    a[2] += x * x


def _sum_stats(stats: dict) -> dict:
    out: dict[str, int] = {}
    for d in stats.values():
        for k, v in d.items():
            if isinstance(v, (int, float)):
                out[k] = out.get(k, 0) + v
    return out


def run_many(specs: list[TrialConfig], workers: int = 2, progress: bool = True, desc: str = "trials",
             cache_dir: str | None = None, executor=None) -> list[dict]:
    """Run trials through ``executor`` (default: ``workers`` local processes) with a tqdm bar on stderr.

    With ``cache_dir`` every finished trial is kept there as one JSON file named by :meth:`TrialConfig.key`, and a
    rerun computes only the trials that have no file yet (an interrupted sweep resumes where it stopped).
    See :mod:`socbots_tools.executor` (local processes or a Ray cluster).
    """
    from socbots_tools.executor import LocalExecutor, run_jobs
    # the world's throttled warnings (a puck knocked loose, a packet dropped) are counted in the results; on a
    # headless batch's terminal they would only bury the progress bar (the forked workers inherit the level; Ray
    # workers' output stays in Ray's logs)
    world_log = logging.getLogger("sim_bridge.world")
    level = world_log.level
    world_log.setLevel(logging.ERROR)
    try:
        return run_jobs(run_trial, specs, [s.key() for s in specs], executor or LocalExecutor(workers, method="fork"),
                        cache_dir=cache_dir, progress=progress, desc=desc)
    finally:
        world_log.setLevel(level)


def summarize_learning(trials: list[dict]) -> dict:
    """Across trials of one reinforcement function."""
    conv = [t["converged"] for t in trials]
    pf = [t["policy_fraction"] for t in trials]
    rule_frac = {c: float(np.mean([t["rule_learned_s"][c] is not None for t in trials])) for c in CONDITIONS}
    rule_time = {}
    for c in CONDITIONS:
        ts = [t["rule_learned_s"][c] for t in trials if t["rule_learned_s"][c] is not None]
        rule_time[c] = {"n": len(ts), "mean_s": float(np.mean(ts)) if ts else None,
                        "min_s": float(np.min(ts)) if ts else None, "max_s": float(np.max(ts)) if ts else None}
    conv_t = [max(t["rule_learned_s"].values()) for t in trials if t["converged"]]
    # fraction learned at 10 min (first curve sample at or after 600 s)
    def at(tr, ts):
        tt = tr["curve"]["t"]
        for i, x in enumerate(tt):
            if x >= ts:
                return tr["curve"]["policy_fraction"][i]
        return tr["curve"]["policy_fraction"][-1]
    return {
        "n_trials": len(trials),
        "converged_fraction": float(np.mean(conv)) if conv else 0.0,
        "robots_converged_fraction": float(np.mean([t["robots_converged_fraction"] for t in trials])),
        "policy_fraction_mean": float(np.mean(pf)), "policy_fraction_sd": float(np.std(pf)),
        "policy_fraction_at_10min_mean": float(np.mean([at(t, 600.0) for t in trials])),
        "policy_fraction_at_20min_mean": float(np.mean([at(t, 1200.0) for t in trials])),
        "rule_learned_fraction": rule_frac,
        "rule_learned_time": rule_time,
        "convergence_time_s": {"n": len(conv_t), "mean": float(np.mean(conv_t)) if conv_t else None},
        "wall_s_mean": float(np.mean([t["wall_s"] for t in trials])),
        "wall_s_max": float(np.max([t["wall_s"] for t in trials])),
    }


def rule_effect_policies(desired: dict[str, str]) -> dict[str, dict[str, str]]:
    """Per condition c: ``desired`` without c's rule (the base controller acts there, as in greedy foraging), and
    greedy foraging with c's rule alone. ``forage control --rule-effects`` runs them to say which rules make
    the social policy faster or slower than greedy foraging."""
    out = {}
    for c in CONDITIONS:
        out[f"social_without:{c}"] = {k: v for k, v in desired.items() if k != c}
        out[f"greedy_plus:{c}"] = {c: desired[c]}
    return out


def _censored(t: dict, key: str = "t80_first_s") -> float:
    """A trial's time to 80 % on ``key``, censored: a run that never got there counts as its length."""
    return t[key] if t.get(key) is not None else t["minutes"] * 60.0


def summarize_rule_effects(control_trials: list[dict], variant_trials: dict[str, list[dict]]) -> dict:
    """Each variant's censored time to 80 % first deliveries against its base (social for ``social_without:``,
    greedy for ``greedy_plus:``), paired by seed: ``paired_diff_s`` is variant minus base (negative: faster)."""
    base = {mode: {t["seed"]: _censored(t) for t in control_trials if t["mode"] == mode} for mode in ("greedy", "social")}
    out = {}
    for name, trials in variant_trials.items():
        b = base["social" if name.startswith("social_without:") else "greedy"]
        mine = {t["seed"]: _censored(t) for t in trials}
        seeds = sorted(set(mine) & set(b))
        d = [mine[k] - b[k] for k in seeds]
        out[name] = {"base": "social" if name.startswith("social_without:") else "greedy",
                     "paired_seeds": len(seeds),
                     "t80_censored_mean_s": float(np.mean(list(mine.values()))) if mine else None,
                     "paired_diff_s": float(np.mean(d)) if d else None,
                     "paired_se_s": float(np.std(d, ddof=1) / np.sqrt(len(d))) if len(d) > 1 else None,
                     "faster_than_base_in": f"{sum(x < 0 for x in d)}/{len(d)} seeds"}
    return out


def summarize_control(trials: list[dict]) -> dict:
    """Greedy against the hand-written social policy, paired by seed, on the paper's measure.

    "Time required to pick up 80 % of the pucks": the first time 80 % of the pucks have each been delivered
    home at least once (``t80_first_s``); the time 80 % are at home together (``t80_s``) is the second measure.
    A run that never gets there is *censored* at its length (counted as the trial length, flagged), never
    dropped. A seed is a social win when the social run's censored time is strictly shorter.
    """
    out: dict = {}
    for key, label in (("t80_first_s", "first_delivery"), ("t80_s", "at_home")):
        m = {}
        for mode in ("greedy", "social"):
            ts = sorted((t for t in trials if t["mode"] == mode), key=lambda t: t["seed"])
            cens = [_censored(t, key) for t in ts]
            m[mode] = {"n": len(ts), "reached_80": sum(t.get(key) is not None for t in ts),
                       "t80_censored_mean_s": float(np.mean(cens)) if cens else None,
                       "t80_censored_median_s": float(np.median(cens)) if cens else None,
                       "t80_s": [t.get(key) for t in ts], "seeds": [t["seed"] for t in ts]}
        g = {t["seed"]: t for t in trials if t["mode"] == "greedy"}
        sc = {t["seed"]: t for t in trials if t["mode"] == "social"}
        seeds = sorted(set(g) & set(sc))
        diffs = [_censored(g[k], key) - _censored(sc[k], key) for k in seeds]
        wins = sum(d > 0 for d in diffs)
        m["paired_seeds"] = len(seeds)
        m["social_faster_seeds"] = wins
        m["social_faster_in"] = f"{wins}/{len(seeds)} seeds"
        m["paired_diff_mean_s"] = float(np.mean(diffs)) if diffs else None  # greedy minus social
        m["paired_diff_se_s"] = float(np.std(diffs, ddof=1) / np.sqrt(len(diffs))) if len(diffs) > 1 else None
        m["social_beats_greedy"] = bool(diffs and wins > len(seeds) / 2 and np.mean(diffs) > 0)
        out[label] = m
    first = out["first_delivery"]
    out["greedy"], out["social"] = first["greedy"], first["social"]  # the paper's measure at the top level
    out["social_faster_in"], out["social_beats_greedy"] = first["social_faster_in"], first["social_beats_greedy"]
    dpm = {mode: [sum(r["delivered"] for r in t["robots"].values()) / (t["sim_s"] / 60.0)
                  for t in trials if t["mode"] == mode] for mode in ("greedy", "social")}
    out["deliveries_per_min"] = {k: float(np.mean(v)) if v else None for k, v in dpm.items()}
    return out
