"""``socbots forage``: the Mataric (1997) experiments, and the premises they rest on.

* ``control``: greedy foraging against the hand-written social policy (Fig. 3),
  time to collect 80 % of the pucks per seed.
* ``learn``: the learning experiment of Fig. 4 for one or all reinforcement
  functions (A_d, A_do, A_dov): per trial the fraction of the desired policy
  learned over time, when each rule was learned, and whether it converged.
* ``ablate``: the premise rule by rule: Fig. 3 against each one-rule swap, paired by seed.
* ``signals``: the learning premise: the reinforcement each social choice earns, by source.
* ``encounters``: the physical premise: what a choice does to the two robots that meet.
* ``crossings``: the same in two-robot crossings: both going on against one yielding.
* ``branches``: one decision at a time: from the same state, the desired choice against each alternative.
* ``sweep``: any of learn, signals or crossings for every variant of a grid.
* ``report``: rebuild results/forage/report.md and the figures from the JSON files.

Headless by default (World + controllers + learners stepped in process, trials
in parallel over ``--workers`` processes). ``learn --ros`` runs the ROS graph
instead (socbots_tools.forage_graph).
"""
from __future__ import annotations

import argparse
import json
import os
import sys

from socbots_tools.argtypes import COUNT, POSITIVE, SEED, integer, number, number_list

DEFAULT_OUT = "results/forage"  # the committed reproduction: refreshed only by results/forage/run_all.sh (--out)
ROS_TRIALS = "ros_trials"  # forage learn --ros --out DIR: each graph trial's folder under DIR/ros_trials/


def _out_dir(args, what: str) -> str:
    """``--out`` if given ('' = write nothing), else a new folder under runs/ (never the committed results)."""
    if args.out is not None:
        return args.out
    import time
    base = os.path.join("runs", f"forage-{what}-{time.strftime('%Y%m%d-%H%M%S')}")
    d, k = base, 1
    while os.path.exists(d):
        k += 1
        d = f"{base}-{k}"
    return d


#: what --cache's help says when it is not given: ``cache_by_default`` True, the command keeps its trials in
#: <out>/trials; False (learn, control), only when given --cache. ``_out_and_cache`` reads the same flag.
_CACHE_DEFAULT = {True: "default: <out>/trials", False: "default: none, the trials are not kept"}


def _common(p: argparse.ArgumentParser, cache_by_default: bool = True, cache_note: str = "") -> None:
    p.add_argument("--seed", type=SEED, default=0, help="master seed; trial i uses seed + i (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--workers", type=COUNT, default=2, help="parallel trial processes (default 2)")
    p.add_argument("--out", default=None, help="directory for JSON/Markdown/PNG results (default: a new folder "
                   f"runs/forage-<command>-<time>/; the committed reproduction is --out {DEFAULT_OUT}); '' writes nothing")
    p.add_argument("--config", default=None, help="arena config JSON file (default: the world's default)")
    p.add_argument("--pucks", type=integer(0), default=None, help="override the number of pucks")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a ForagingParams (forage.KEY), SocialLearnerParams (learner.KEY) or arena config "
                        "(config.SECTION.KEY) value, e.g. --set forage.sigma_interfere=0.5 "
                        "--set learner.stability_window_s=60 --set config.gripper.knock_loose_speed=0.1")
    p.add_argument("--preset", default="default", help="a named reading of the paper's open choices "
                   "(socbots_tools.forage_run.PRESETS: default, stop7, interference); --set values apply on top")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--cache", default=None, help="keep each finished trial here as JSON; the same command run again "
                   f"computes only the missing ones ({_CACHE_DEFAULT[cache_by_default]}{cache_note})")
    p.set_defaults(cache_by_default=cache_by_default)
    from socbots_tools.executor import add_executor_args
    add_executor_args(p)


def register(subparsers) -> None:
    p = subparsers.add_parser("forage", help="Mataric 1997 social foraging experiments (control, learn, report)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="forage_cmd", metavar="SUBCOMMAND")

    c = sub.add_parser("control", help="greedy vs hand-written social policy: time to collect 80%% of the pucks")
    _common(c, cache_by_default=False)
    c.add_argument("--seeds", type=COUNT, default=10, help="number of seeds (default 10)")
    c.add_argument("--minutes", type=POSITIVE, default=30.0, help="give up after this many simulated minutes (default 30)")
    c.add_argument("--stop-fraction", type=number(0.0, 1.0), default=0.8,
                   help="stop a run once this fraction of the pucks is home (default 0.8); 0 runs the full --minutes "
                        "(t80 is still measured)")
    c.add_argument("--rule-effects", action="store_true",
                   help="also run, per condition, the social policy without that rule and greedy foraging with that "
                        "rule alone, paired by seed: which rules make the social policy faster or slower")
    c.set_defaults(func=_control)

    lr = sub.add_parser("learn", help="learn the social rules (Fig. 4) with A_d, A_do, A_dov or all",
                        description="Learn the social rules (Fig. 4). Writes learn_<function>.json (with --ros: "
                        "learn_ros_<function>.json), report.md and the figures into --out. With --ros each graph "
                        f"trial's folder (logs, learner checkpoints, arena.png, summaries) goes to "
                        f"<out>/{ROS_TRIALS}/<function>_seed<seed>/ (without --out: "
                        "runs/forage-ros-<time>-<pid>/<function>_seed<seed>/).")
    _common(lr, cache_by_default=False, cache_note="; headless trials only")
    lr.add_argument("--reinforcement", default="A_dov", choices=["A_d", "A_do", "A_dov", "all"],
                    help="reinforcement function (default A_dov); 'all' runs the three")
    lr.add_argument("--trials", type=COUNT, default=10, help="trials per reinforcement function (default 10)")
    lr.add_argument("--minutes", type=POSITIVE, default=30.0, help="simulated minutes per trial (default 30)")
    lr.add_argument("--record-every", type=POSITIVE, default=10.0, help="learning-curve sampling period, s (default 10)")
    lr.add_argument("--checkpoints", default=None, help="write each learner's final learner_state JSON here")
    lr.add_argument("--ros", action="store_true", help="run over the ROS graph (socbots_tools.forage_graph) "
                    "instead of headless: learn_ros_<function>.json, report.md and the figures in --out, each trial's "
                    f"folder in <out>/{ROS_TRIALS}/ (without --out: runs/forage-ros-<time>-<pid>/); the graph records "
                    "no per-robot condition or signal counts, so the report leaves that table out")
    from socbots_tools.graph_bench import add_arguments as add_hosts_arguments
    add_hosts_arguments(lr, "with --ros: the simulator (and this command's monitor) on one test host, the robots "
                        "spread over N more (network namespaces; root)")
    lr.set_defaults(func=_learn)

    ab = _cached_parser(sub, "ablate", "the premise, rule by rule: the desired policy against each one-rule swap",
                        "socbots_tools.forage_ablate")
    ab.add_argument("--seeds", type=COUNT, default=10, help="number of paired seeds (default 10)")
    ab.add_argument("--minutes", type=POSITIVE, default=10.0, help="simulated minutes per run (default 10)")
    ab.add_argument("--conditions", default=None, help="comma-separated conditions whose rule is swapped (default: all six)")
    ab.set_defaults(func=_ablate)

    sg = _cached_parser(sub, "signals", "the learning premise: mean reinforcement per social choice, by source",
                        "socbots_tools.forage_signals")
    sg.add_argument("--trials", type=COUNT, default=6, help="trials (default 6)")
    sg.add_argument("--minutes", type=POSITIVE, default=20.0, help="simulated minutes per trial (default 20)")
    sg.add_argument("--reinforcement", default="A_dov", choices=["A_d", "A_do", "A_dov"],
                    help="reinforcement function whose signals are summed (default A_dov)")
    sg.set_defaults(func=_signals)

    en = _cached_parser(sub, "encounters", "the physical premise: what each social choice does to the two robots "
                        "that meet", "socbots_tools.forage_encounters")
    en.add_argument("--trials", type=COUNT, default=6, help="trials (default 6)")
    en.add_argument("--minutes", type=POSITIVE, default=20.0, help="simulated minutes per trial (default 20)")
    en.add_argument("--window", type=number(1.0), default=10.0, help="seconds after an onset over which both robots' "
                    "progress is counted, at least 1 (the peer's choice is taken within 1 s; default 10: the credit "
                    "window)")
    en.add_argument("--joint", default="too_near_moving", help="condition whose joint-choice table is printed "
                    "(default too_near_moving)")
    en.set_defaults(func=_encounters)

    br = _cached_parser(sub, "branches", "the premise, one decision at a time: from one state, the desired choice "
                        "against each alternative", "socbots_tools.forage_branches")
    from socbots_tools.forage_branches import condition_list
    br.add_argument("--seeds", type=COUNT, default=6, help="main-line trials, seeds --seed .. --seed + N - 1 (default 6)")
    br.add_argument("--minutes", type=POSITIVE, default=10.0, help="simulated minutes per main-line trial (default 10)")
    br.add_argument("--conditions", type=condition_list, default=None,
                    help="comma-separated conditions whose onsets are branched (default: all six)")
    br.add_argument("--max-onsets", type=COUNT, default=20, help="onsets branched per trial and condition, at most; "
                    "evenly spaced over that trial's onsets of the condition (default 20)")
    br.add_argument("--window", type=number(0.1), default=20.0, help="seconds each branch runs from the onset, at "
                    "least 0.1 (one control tick; default 20)")
    br.set_defaults(func=_branches)

    cr = _cached_parser(sub, "crossings", "the physical premise, two robots: where a yield lets the other pass",
                        "socbots_tools.forage_crossings")
    cr.add_argument("--angles", type=number_list(0.0, 180.0, lo_open=True), default=None,
                    help="comma-separated crossing angles, degrees, 0 < angle <= 180 (180: head-on; default "
                         "180,150,120,90,60,30)")
    cr.add_argument("--offsets", type=number_list(-1.0, 1.0), default=None,
                    help="comma-separated sideways shifts of robot 2's path, m, within +-1 (+: robot 1 reaches the "
                         "crossing first; head-on, a shift sideways only; default -0.4,-0.2,0,0.2,0.4)")
    cr.add_argument("--seeds", type=integer(2), default=3, help="seeds per cell, at least 2 (a cell's standard "
                    "error needs two; default 3)")
    cr.add_argument("--leg", type=number(0.5), default=1.2, help="each robot starts this far before the crossing and "
                    "drives as far beyond it, m, at least 0.5 (default 1.2)")
    cr.add_argument("--limit", type=POSITIVE, default=60.0, help="a run ends after this many simulated seconds; a "
                    "robot that has not arrived counts it (jammed; default 60)")
    cr.add_argument("--no-plot", action="store_true", help="write no crossings.png")
    cr.set_defaults(func=_crossings)

    sw = _cached_parser(sub, "sweep", "the sensitivity study: every variant of a grid for A_d, A_do and A_dov",
                        "socbots_tools.forage_sweep")
    sw.add_argument("--grid", required=True, help="grid JSON file, 'region' (each open magnitude at half and "
                    "double its default), 'mechanisms' (the other open choices, one at a time), 'combinations' (40 random "
                    "combinations of 2-4 of those), 'hardware' (the R2's sensing, radio and drive imperfections, "
                    "one at a time), 'collisions' (costlier collisions: longer bump back-off, gripping bases), "
                    "'near_misses' (every pair of the settings whose premise came nearest) or 'jams' (bases that "
                    "push into each other lock for 10-90 s, a what-if)")
    sw.add_argument("--trials", type=COUNT, default=10, help="trials per variant and function; with --measure "
                    "crossings, seeds per crossing (default 10)")
    sw.add_argument("--minutes", type=POSITIVE, default=None, help="simulated minutes per trial (default: the grid's, "
                    "else 30)")
    sw.add_argument("--functions", default=None, help="comma-separated reinforcement functions (default: the "
                    "grid's, else A_d,A_do,A_dov)")
    sw.add_argument("--measure", default="learn", choices=["learn", "signals", "crossings"],
                    help="learn: run the learning and count converged trials (default); signals: the learning "
                    "premise per variant (random choices, mean reinforcement per choice, as forage signals); "
                    "crossings: the physical premise per variant in two-robot crossings (as forage crossings with "
                    "its default grid, --trials seeds per crossing; no learner, so --functions and --minutes do not "
                    "apply)")
    sw.set_defaults(func=_sweep)

    r = sub.add_parser("report", help="rebuild report.md and figures from the JSON results")
    r.add_argument("--out", default=DEFAULT_OUT, help=f"results directory (default {DEFAULT_OUT}); report only reads "
                   "the JSON there and rewrites report.md and the figures")
    r.add_argument("--json", action="store_true", help="print the summary JSON")
    r.set_defaults(func=_report)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _cached_parser(sub, name: str, help_text: str, module: str) -> argparse.ArgumentParser:
    """A subcommand whose trials are kept (``--cache``), described by its module's docstring."""
    import importlib
    p = sub.add_parser(name, help=help_text, description=importlib.import_module(module).__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    _common(p)
    return p


def _out_and_cache(args, what: str) -> tuple[str, str | None]:
    """The output folder, and the trial cache: ``--cache``, else ``<out>/trials`` for the commands whose trials
    are kept by default (``cache_by_default``, set by ``_common``: ablate, signals, encounters, crossings, sweep);
    learn and control keep their trials only when asked. Either one that cannot be a writable folder is refused
    before any trial runs."""
    from msgs_json.paths import folder_problem
    out_dir = _out_dir(args, what)
    cache = args.cache or (os.path.join(out_dir, "trials") if out_dir and args.cache_by_default else None)
    for opt, path in (("--out", out_dir), ("--cache", cache)):
        if path and (why := folder_problem(path)):
            raise SystemExit(f"socbots forage: {opt} {path}: {why}")
    return out_dir, cache


def _overrides(args) -> tuple[dict, dict, dict]:
    from socbots_tools.forage_run import preset
    try:
        pre = preset(getattr(args, "preset", "default"))
    except ValueError as exc:
        raise SystemExit(f"--preset: {exc}") from None
    forage, learner, cfg = pre["forage"], pre["learner"], pre["config"]
    for item in args.set:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise SystemExit(f"--set wants forage.KEY=VALUE or learner.KEY=VALUE, got {item!r}")
        key, val = item.split("=", 1)
        scope, name = key.split(".", 1)
        try:
            v = json.loads(val)
        except json.JSONDecodeError:
            v = val
        if scope == "forage":
            forage[name] = v
        elif scope == "learner":
            learner[name] = v
        elif scope == "config":
            from socbots_tools.forage_run import deep_merge
            from socbots_tools.forage_sweep import nest
            cfg = deep_merge(cfg, nest(name, v))
        else:
            raise SystemExit(f"--set scope must be forage, learner or config, got {scope!r}")
    from robot_nodes.foraging import ForagingParams
    from learner_nodes.social import SocialLearnerParams
    _refuse_unknown({"forage": (forage, ForagingParams), "learner": (learner, SocialLearnerParams)})
    _refuse_unused_learner(getattr(args, "forage_cmd", None), learner)
    if args.pucks is not None:
        cfg.setdefault("pucks", {})["count"] = int(args.pucks)
    fn = getattr(args, "reinforcement", "A_dov")
    _check_params(getattr(args, "config", None), forage, learner, cfg,
                  ("A_d", "A_do", "A_dov") if fn == "all" else (fn,))
    return forage, learner, cfg


def _refuse_unknown(scopes: dict) -> None:
    """Refuse a --set name its section has no field for, naming the section and the closest valid names."""
    import difflib
    problems = []
    for scope, (values, cls) in scopes.items():
        fields = [k for k in cls.__dataclass_fields__ if not (scope == "learner" and k == "reinforcement")]
        for k in values:
            if k in cls.__dataclass_fields__:
                continue
            close = difflib.get_close_matches(k, fields, n=3)
            problems.append(f"{scope}.{k} is not a {scope} parameter ({cls.__name__}); "
                            + (f"did you mean {' or '.join(f'{scope}.{c}' for c in close)}?" if close else
                               "none has a similar name (README, Robot parameters, lists them all)"))
    if problems:
        raise SystemExit(f"socbots forage: unknown parameter(s): {'; '.join(problems)}")


#: per command, the learner values it would not use ("*": all of them) and why: control, ablate and crossings run no
#: learner; signals chooses uniformly at random (forage_signals.UNIFORM), and encounters as well, measuring only the
#: robots' progress, which no learner value changes then; every learner's function comes from --reinforcement
_UNUSED_LEARNER = {
    "control": ("*", "runs no learner"),
    "ablate": ("*", "runs no learner"),
    "signals": (("p_observed", "p_untried", "p_best", "p_random"), "chooses every behaviour at random"),
    "encounters": ("*", "chooses at random and measures progress, which no learner value changes"),
    "crossings": ("*", "runs fixed rules, no learner"),
    "branches": (("p_observed", "p_untried", "p_best", "p_random", "stability_window_s"),
                 "runs the fixed desired policy (learner values only weigh the reinforcement it counts)"),
}


def _refuse_unused_learner(command: str | None, learner: dict) -> None:
    """A learner value the command would silently ignore is refused (its JSON would name it as used)."""
    if "reinforcement" in learner:
        raise SystemExit("socbots forage: learner.reinforcement comes from --reinforcement (or the command), not --set")
    unused, why = _UNUSED_LEARNER.get(command or "", ((), ""))
    ignored = sorted(learner) if unused == "*" else sorted(k for k in learner if k in unused)
    if ignored:
        raise SystemExit(f"socbots forage {command}: {', '.join('learner.' + k for k in ignored)} would be ignored: "
                         f"the command {why}")


def _check_types(cls, values: dict, scope: str) -> None:
    """Each value must have its field's type (a bool for a bool, a number for a number, an integer for an integer,
    a string for a string, a list for a tuple); a duration or distance (``*_s``, ``*_m``) must not be negative."""
    defaults = cls()
    for k, v in values.items():
        d = getattr(defaults, k)
        if isinstance(d, bool):
            ok = isinstance(v, bool)
        elif isinstance(d, int):
            ok = isinstance(v, int) and not isinstance(v, bool)
        elif isinstance(d, float) or d is None:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool)
        elif isinstance(d, str):
            ok = isinstance(v, str)
        elif isinstance(d, tuple):
            ok = isinstance(v, (list, tuple))
        else:
            ok = True
        if not ok:
            kind = type(d).__name__ if d is not None else "a number"
            raise SystemExit(f"socbots forage: {scope}.{k}={json.dumps(v)}: expected {kind} like the default "
                             f"{json.dumps(d)}")
        if (k.endswith("_s") or k.endswith("_m")) and isinstance(v, (int, float)) and v < 0:
            raise SystemExit(f"socbots forage: {scope}.{k}={v}: a duration or distance cannot be negative")


def _check_params(config, forage: dict, learner: dict, cfg: dict, functions=("A_dov",)) -> None:
    """Refuse, in one line before any trial starts, an arena config or a value the parameters do not take for any
    of the reinforcement ``functions`` the command runs (a worker would otherwise fail on it with a traceback)."""
    from learner_nodes.social import SocialLearnerParams
    from msgs_json.arena import load_config
    from robot_nodes.foraging import ForagingParams
    from socbots_tools.forage_run import build_config
    from socbots_tools.trial import TrialConfig
    _check_types(ForagingParams, forage, "forage")
    _check_types(SocialLearnerParams, learner, "learner")
    try:
        arena = load_config(build_config(TrialConfig(mode="greedy", seed=0, config=config, config_overrides=cfg)))
        ForagingParams.from_arena_config(arena, **forage)
        for fn in functions:
            SocialLearnerParams(**{**learner, "reinforcement": fn})
    except (OSError, TypeError, ValueError) as exc:
        raise SystemExit(f"socbots forage: {exc}") from None


def _progress(args) -> bool:
    return not args.quiet and sys.stderr.isatty()


def _write(out: str, name: str, obj: dict) -> None:
    if not out:
        return
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, name), "w") as f:
        json.dump(obj, f, indent=1)


def _control(args) -> int:
    import time
    from socbots_tools.trial import TrialConfig
    from socbots_tools.executor import executor_from_args
    from learner_nodes.social import DESIRED_POLICY
    from socbots_tools.forage_run import rule_effect_policies, run_many, summarize_control, summarize_rule_effects
    forage, learner, cfg = _overrides(args)
    stop = args.stop_fraction if args.stop_fraction > 0 else None
    specs, labels = [], []
    for i in range(args.seeds):
        for mode in ("greedy", "social"):
            specs.append(TrialConfig(mode=mode, seed=args.seed + i, minutes=args.minutes, config=args.config,
                                   config_overrides=cfg, forage=forage, learner=learner, stop_fraction=stop,
                                   snapshot_at_s=60.0 if i == 0 else None))
            labels.append(mode)
    if args.rule_effects:
        for name, pol in rule_effect_policies(DESIRED_POLICY).items():
            for i in range(args.seeds):
                specs.append(TrialConfig(mode="fixed", policy=pol, seed=args.seed + i, minutes=args.minutes,
                                         config=args.config, config_overrides=cfg, forage=forage, learner=learner,
                                         stop_fraction=stop))
                labels.append(name)
    args.out, cache = _out_and_cache(args, "control")
    w0 = time.perf_counter()
    with executor_from_args(args, args.workers) as ex:
        trials = run_many(specs, workers=args.workers, progress=_progress(args), desc="control", cache_dir=cache,
                          executor=ex)
    variants: dict[str, list[dict]] = {}
    for label, t in zip(labels, trials):
        if label not in ("greedy", "social"):
            variants.setdefault(label, []).append(t)
    trials = [t for label, t in zip(labels, trials) if label in ("greedy", "social")]
    summary = summarize_control(trials)
    if args.rule_effects:
        summary["rule_effects"] = summarize_rule_effects(trials, variants)
    summary["wall_s_total"] = round(time.perf_counter() - w0, 2)
    out = {"experiment": "control", "command": " ".join(["socbots"] + sys.argv[1:]) if sys.argv else "",
           "seed": args.seed, "seeds": args.seeds, "params": {"forage": forage, "learner": learner, "config": cfg},
           "summary": summary, "trials": trials}
    _write(args.out, "control.json", out)
    if args.out:
        _report_quiet(args.out, "control")
    if args.json:
        slim = dict(out)
        slim["trials"] = [{k: t[k] for k in ("mode", "seed", "t80_first_s", "t80_s", "pucks_delivered", "pucks_home",
                                             "sim_s", "wall_s")} for t in trials]
        print(json.dumps(slim))
    else:
        for label in ("first_delivery", "at_home"):
            m = summary[label]
            for mode in ("greedy", "social"):
                g = m[mode]
                print(f"{label:14s} {mode}: time to 80 % (censored at {args.minutes:g} min) mean "
                      f"{g['t80_censored_mean_s']:.0f} s, median {g['t80_censored_median_s']:.0f} s, "
                      f"reached {g['reached_80']}/{g['n']}")
            print(f"{label:14s} social faster in {m['social_faster_in']} (paired, greedy - social "
                  f"{m['paired_diff_mean_s']:+.0f} s)")
        for name, e in summary.get("rule_effects", {}).items():
            se = f"{e['paired_se_s']:.0f}" if e["paired_se_s"] is not None else "-"
            print(f"{name:34s} first deliveries of 80 %: {e['paired_diff_s']:+.0f} s against {e['base']} "
                  f"(SE {se}), faster in {e['faster_than_base_in']}")
    return 0


def _ablate(args) -> int:
    from socbots_tools.forage_ablate import format_table, run_ablation
    forage, learner, cfg = _overrides(args)
    out_dir, cache = _out_and_cache(args, "ablate")
    from learner_nodes.social import CONDITIONS
    conds = tuple(args.conditions.split(",")) if args.conditions else CONDITIONS
    bad = [c for c in conds if c not in CONDITIONS]
    if bad:
        raise SystemExit(f"forage ablate: unknown condition(s) {bad}; known: {list(CONDITIONS)}")
    from socbots_tools.executor import executor_from_args
    with executor_from_args(args, args.workers) as ex:
        res = run_ablation(args.seeds, seed0=args.seed, minutes=args.minutes, workers=args.workers,
                           progress=_progress(args), cache_dir=cache, conditions=conds, config=args.config,
                           config_overrides=cfg, forage=forage, learner=learner, executor=ex)
    res.update(experiment="ablate", command=" ".join(["socbots"] + sys.argv[1:]),
               params={"forage": forage, "learner": learner, "config": cfg})
    _write(out_dir, "ablate.json", res)
    if args.json:
        print(json.dumps({k: v for k, v in res.items() if k != "per_seed"}))
    else:
        print(format_table(res))
        print(f"rules whose desired behaviour beats every alternative by >= 2 SE: "
              f"{res['rules_holding']}/{res['rules_measured']}")
        if out_dir:
            print(f"wrote {os.path.join(out_dir, 'ablate.json')}")
    return 0


def _random_choice_run(args, what: str, run, **kw) -> dict | None:
    """Run a random-choice premise measure (``forage signals``, ``forage encounters``) with the common options, write
    ``<what>.json``; with ``--json`` print it and return None, else return it for the caller to print."""
    forage, learner, cfg = _overrides(args)
    out_dir, cache = _out_and_cache(args, what)
    from socbots_tools.executor import executor_from_args
    with executor_from_args(args, args.workers) as ex:
        res = run(args.trials, seed0=args.seed, minutes=args.minutes, workers=args.workers, progress=_progress(args),
                  cache_dir=cache, forage=forage, learner=learner, config=args.config, config_overrides=cfg,
                  executor=ex, **kw)
    res.update(experiment=what, command=" ".join(["socbots"] + sys.argv[1:]),
               params={"forage": forage, "learner": learner, "config": cfg})
    _write(out_dir, f"{what}.json", res)
    if args.json:
        print(json.dumps(res))
        return None
    return res


def _signals(args) -> int:
    from socbots_tools.forage_signals import format_table, run_signals
    res = _random_choice_run(args, "signals", run_signals, function=args.reinforcement)
    if res is not None:
        print(format_table(res))
        print(f"desired behaviour earns the most in {res['desired_best_in']}/6 conditions; every alternative "
              f"earns less than nothing in {res['alternatives_negative_in']}/6")
        if "magnitudes" in res:
            from socbots_tools.forage_magnitudes import format_closest, format_table as magnitude_table
            print("\nunder every magnitude and weighting at once (the same choices, re-weighted):")
            print(magnitude_table(res["magnitudes"]))
            print()
            print(format_closest(res["magnitudes"], list(res["magnitudes"]["functions"])[-1]))
    return 0


def _encounters(args) -> int:
    from socbots_tools.forage_encounters import PEER_CONDITIONS, format_joint, format_table, run_encounters
    if args.joint not in PEER_CONDITIONS:
        raise SystemExit(f"--joint must be one of {list(PEER_CONDITIONS)}, got {args.joint!r}")
    res = _random_choice_run(args, "encounters", run_encounters, window_s=args.window)
    if res is not None:
        print(format_table(res))
        print()
        print(format_joint(res, args.joint))
        print(f"the desired behaviour gives the pair the most progress in {res['desired_best_for_pair_in']}/4 "
              f"conditions with a peer, the robot itself in {res['desired_best_for_me_in']}/4")
    return 0


def _branches(args) -> int:
    from socbots_tools.forage_branches import CONDITIONS, format_table, run_branches
    forage, learner, cfg = _overrides(args)
    out_dir, cache = _out_and_cache(args, "branches")
    from socbots_tools.executor import executor_from_args
    with executor_from_args(args, args.workers) as ex:
        res = run_branches(args.seeds, seed0=args.seed, minutes=args.minutes, conditions=args.conditions or CONDITIONS,
                           max_onsets=args.max_onsets, window_s=args.window, workers=args.workers,
                           progress=_progress(args), cache_dir=cache, forage=forage, learner=learner,
                           config=args.config, config_overrides=cfg, executor=ex)
    res = {"experiment": "branches", "command": " ".join(["socbots"] + sys.argv[1:]),
           "params": {"forage": forage, "learner": learner, "config": cfg}, **res}
    onsets = res.pop("onsets")
    _write(out_dir, "branches.json", res)
    if out_dir:  # the per-onset records, one JSON object a line (seed, onset, every branch's measures)
        with open(os.path.join(out_dir, "branches_onsets.jsonl"), "w") as f:
            for seed, recs in onsets.items():
                for r in recs:
                    f.write(json.dumps({"seed": int(seed), **r}, separators=(",", ":")) + "\n")
    if args.json:
        print(json.dumps(res))
        return 0
    print(format_table(res))
    print(f"rules whose desired behaviour is ahead of every alternative by >= 2 SE: on group progress "
          f"{res['rules_holding_on_group_progress']}/{res['rules_measured']}, on the learner's reinforcement "
          f"{res['rules_holding_on_reinforcement']}/{res['rules_measured']}; onsets skipped (override not used): "
          f"{res['onsets_skipped']}")
    if out_dir:
        print(f"wrote {os.path.join(out_dir, 'branches.json')}")
    return 0


def _crossings(args) -> int:
    from socbots_tools.executor import executor_from_args
    from socbots_tools.forage_crossings import (DEFAULT_ANGLES, DEFAULT_OFFSETS, check_geometry, format_table, plot,
                                                run_crossings)
    from socbots_tools.forage_run import build_config
    from socbots_tools.trial import TrialConfig
    if args.pucks is not None:
        raise SystemExit("socbots forage crossings: --pucks would be ignored: the arena's pucks are lined up out of "
                         "the way")
    angles = args.angles or DEFAULT_ANGLES
    forage, _, cfg = _overrides(args)
    if "pucks" in cfg:
        raise SystemExit("socbots forage crossings: config.pucks values would be ignored: the arena's pucks are "
                         "lined up out of the way")
    arena = build_config(TrialConfig(mode="greedy", seed=0, config=args.config, config_overrides=cfg))
    if args.config and arena["pucks"] != build_config(TrialConfig(mode="greedy", seed=0))["pucks"]:
        print(f"socbots forage crossings: note: the pucks section of {args.config} is not used (the pucks are lined "
              "up out of the way); the rest of the file is", file=sys.stderr)
    out_dir, cache = _out_and_cache(args, "crossings")
    offsets = args.offsets if args.offsets is not None else DEFAULT_OFFSETS
    try:
        check_geometry(arena, offsets, args.leg, angles)
    except ValueError as exc:
        raise SystemExit(f"socbots forage crossings: {exc}") from None
    try:
        with executor_from_args(args, args.workers) as ex:
            res = run_crossings(arena, forage, angles=angles, offsets=offsets,
                                seeds=tuple(range(args.seed, args.seed + args.seeds)), leg_m=args.leg,
                                limit_s=args.limit, workers=args.workers, progress=_progress(args), cache_dir=cache,
                                executor=ex)
    except ValueError as exc:  # e.g. a cached run of another format
        raise SystemExit(f"socbots forage crossings: {exc}") from None
    res.update(experiment="crossings", command=" ".join(["socbots"] + sys.argv[1:]),
               params={"forage": forage, "config": cfg})
    _write(out_dir, "crossings.json", res)
    if out_dir and not args.no_plot:
        plot(res, os.path.join(out_dir, "crossings.png"))
    if args.json:
        print(json.dumps(res))
        return 0
    s = res["summary"]
    print(format_table(res))
    print(f"a yield saves the pair time (by >= 2 SE) in {s['yield_pays_in']} of {s['cells']} crossings and costs it "
          f"in {s['yield_costs_in']}; mean margin {s['mean_yield_margin_s']:+.1f} s")
    if out_dir:
        print(f"wrote {os.path.join(out_dir, 'crossings.json')}" + ("" if args.no_plot else " and crossings.png"))
    return 0


def _sweep(args) -> int:
    from socbots_tools.forage_sweep import format_table, load_grid, region, run_sweep
    if args.set or args.preset != "default" or args.config or args.pucks is not None:
        raise SystemExit("forage sweep: put presets and overrides in the grid's variants, not on the command line")
    try:
        grid = load_grid(args.grid)
    except (OSError, ValueError) as exc:
        raise SystemExit(f"forage sweep: {exc}") from None
    if args.measure == "crossings" and (args.functions or args.minutes is not None):
        raise SystemExit("forage sweep --measure crossings: --functions and --minutes would be ignored (crossings "
                         "run fixed rules until both robots arrive)")
    if args.measure == "crossings" and args.trials < 2:
        raise SystemExit("forage sweep --measure crossings: --trials (seeds per crossing) must be at least 2")
    out_dir, cache = _out_and_cache(args, "sweep")
    fns = args.functions.split(",") if args.functions else None
    from learner_nodes.social import REINFORCEMENT_FUNCTIONS
    if fns is not None and (unknown := [f for f in fns if f not in REINFORCEMENT_FUNCTIONS]):
        raise SystemExit(f"forage sweep: unknown function(s) {unknown}; known: {list(REINFORCEMENT_FUNCTIONS)}")
    try:
        from socbots_tools.executor import executor_from_args
        with executor_from_args(args, args.workers) as ex:
            res = run_sweep(grid, args.trials, seed0=args.seed, workers=args.workers, progress=_progress(args),
                            cache_dir=cache, functions=fns, minutes=args.minutes, executor=ex,
                            measure=args.measure)
    except ValueError as exc:
        raise SystemExit(f"forage sweep: {exc}") from None
    res.update(experiment="sweep", command=" ".join(["socbots"] + sys.argv[1:]), grid=grid,
               region=region(res))
    _write(out_dir, "sweep.json", res)
    if args.json:
        print(json.dumps(res))
    else:
        print(format_table(res))
        for name, why in res.get("invalid", {}).items():
            print(f"not run, the parameters refuse it: {name} ({why})")
        if out_dir:
            print(f"wrote {os.path.join(out_dir, 'sweep.json')}")
    return 0


def _options(opts: list[str]) -> str:
    """``--a applies`` / ``--a, --b apply``: a refusal that names the options given reads right for one or more."""
    return f"{', '.join(opts)} {'applies' if len(opts) == 1 else 'apply'}"


def _stability_window(args, learner: dict) -> float:
    """The learners' stability window, s: ``learner.stability_window_s`` (--set or the preset), or with --ros a
    ``-p stability_window_s:=X`` among the ROS arguments, else the learner's default."""
    from learner_nodes.social import SocialLearnerParams
    window = learner.get("stability_window_s", SocialLearnerParams.stability_window_s)
    for a in getattr(args, "ros_args", None) or ():
        if a.startswith("stability_window_s:="):
            try:
                window = float(a.split(":=", 1)[1])
            except ValueError:
                pass
    return float(window)


def _warn_short_trials(args, learner: dict) -> None:
    """A trial no longer than the stability window can learn no rule: say so on stderr, and run it all the same."""
    window = _stability_window(args, learner)
    if args.minutes * 60.0 <= window:
        print(f"socbots forage learn: warning: a trial of --minutes {args.minutes:g} ({args.minutes * 60:g} s) is not "
              f"longer than the learners' stability window (stability_window_s = {window:g} s), so no rule can be "
              "learned in it; give more --minutes (or a shorter window)", file=sys.stderr)


def _learn(args) -> int:
    out_given = args.out not in (None, "")
    args.out, cache = _out_and_cache(args, "learn")
    if args.ros and (args.executor != "local" or args.ray_address):
        raise SystemExit("forage learn --ros runs one node graph at a time on this host; --executor and "
                         "--ray-address apply to headless trials")
    given = [o for o, v in (("--hosts", args.hosts), ("--delay-ms", args.delay_ms), ("--jitter-ms", args.jitter_ms),
                            ("--loss", args.loss)) if v]
    if given and not args.ros:
        raise SystemExit(f"forage learn: {_options(given)} to the node graph (--ros), not to headless trials")
    headless_only = [o for o, v in (("--preset", args.preset != "default"), ("--checkpoints", args.checkpoints),
                                    ("--cache", args.cache)) if v]
    if args.ros and headless_only:
        raise SystemExit(f"forage learn --ros: {_options(headless_only)} to headless trials only")
    if args.ros:
        from socbots_tools import forage_graph
        # each graph trial's folder: under --out when one is given, else a new folder under runs/
        args.ros_trials = os.path.join(args.out, ROS_TRIALS) if out_given else None
        if not (args.set or args.config or args.pucks):  # (else forage_graph refuses them)
            _warn_short_trials(args, {})
        rc = int(forage_graph.run(args) or 0)
        if rc == 0 and args.out:
            _report_quiet(args.out, "learn --ros")
        return rc
    import time
    from socbots_tools.forage_results import emit_learn, learn_result
    from socbots_tools.trial import TrialConfig
    from socbots_tools.executor import executor_from_args
    from socbots_tools.forage_run import run_many
    forage, learner, cfg = _overrides(args)
    _warn_short_trials(args, learner)
    fns = ["A_d", "A_do", "A_dov"] if args.reinforcement == "all" else [args.reinforcement]
    specs = [TrialConfig(mode=fn, seed=args.seed + i, minutes=args.minutes, config=args.config, config_overrides=cfg,
                       forage=forage, learner=learner, record_every_s=args.record_every,
                       checkpoint_dir=args.checkpoints, snapshot_at_s=300.0 if i == 0 else None)
             for fn in fns for i in range(args.trials)]
    w0 = time.perf_counter()
    with executor_from_args(args, args.workers) as ex:
        trials = run_many(specs, workers=args.workers, progress=_progress(args), desc="learn", cache_dir=cache,
                          executor=ex)
    wall = round(time.perf_counter() - w0, 2)
    results = {}
    for fn in fns:
        res = learn_result(fn, [t for t in trials if t["mode"] == fn], args,
                           params={"forage": forage, "learner": learner, "config": cfg}, wall=wall)
        results[fn] = res
        _write(args.out, f"learn_{fn}.json", res)
    if args.out:
        _report_quiet(args.out, "learn")
    return emit_learn(results, fns, args.json, wall)


def _report_quiet(out: str, command: str) -> None:
    try:
        from socbots_tools.forage_report import build_report
        build_report(out, command)
    except Exception as exc:  # the JSON results are already written; say why the report is missing
        print(f"forage report: could not build the report: {exc!r}", file=sys.stderr)


def _report(args) -> int:
    from socbots_tools.forage_report import build_report
    if not args.out or not os.path.isdir(args.out):
        raise SystemExit(f"forage report: --out {args.out!r} is not a folder of forage results")
    try:
        summary = build_report(args.out)
    except ValueError as exc:  # a results file that is not JSON (json.JSONDecodeError)
        raise SystemExit(f"forage report: {exc}") from None
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"wrote {os.path.join(args.out, 'report.md')}")
    return 0
