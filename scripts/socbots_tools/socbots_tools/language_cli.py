"""``socbots language trace|table|adapt|bench|sweep|plot|bootstrap|compose``: the headless Yanco & Stein
experiments (``bootstrap`` and ``compose``: the paper's future work, sections 6.5 and 7).

Every command takes ``--seed`` and ``--json`` (one JSON object on stdout) and the variant flags
(``--variant`` preset, then individual flags override it; see ``language.Config``).
``--out FILE`` also writes the JSON object to FILE.  Heavy imports stay inside the commands.

Committed results are never overwritten by accident: without ``--out`` a command writes nothing,
and ``plot`` writes to a new folder under ``runs/`` unless ``--outdir`` is given;
``results/language/run_all.sh`` refreshes the committed reproduction with explicit paths.
"""
from __future__ import annotations

import argparse
import json
import sys

from socbots_tools.argtypes import COUNT, SEED, integer

#: a troupe (``--members``) and a language (``--size``) need at least two of each
AT_LEAST_TWO = integer(2)

# Named variants (see results/language/report.md for why "default" is the default).
VARIANTS = {
    "default": {},
    "separate": {"leader": "separate"},
    "untried-inf": {"prior": "untried"},
    "figure3": {"prior": "untried", "denominator": "figure3", "ties": "last"},
    "strict": {"ties": "last"},
    "counts": {"criterion": "counts"},
    "bag": {"inputs": "bag"},
}
FIELDS = ("z", "prior", "denominator", "ties", "leader", "inputs", "max_run", "criterion", "rounds",
          "count_verification", "cap")


def _variant_args(p: argparse.ArgumentParser) -> None:
    from learner_nodes.language import CRITERIA, INPUT_KINDS, LEADER_KINDS, PRIORS
    from learner_nodes.interval_estimation import DENOMINATORS, TIE_RULES
    g = p.add_argument_group("learner / experiment variant (defaults: see language.Config)")
    g.add_argument("--variant", choices=sorted(VARIANTS), default="default",
                   help="named preset; the individual flags below override it")
    g.add_argument("--z", type=float, help="z_{alpha/2} of the interval bound (default 1.0)")
    g.add_argument("--prior", choices=sorted(PRIORS),
                   help="virtual (x, n) every table entry starts with: failure=(0,1) (default), "
                        "untried=(0,0) i.e. untried options have bound +inf, success=(1,1), half=(1,2)")
    g.add_argument("--denominator", choices=DENOMINATORS,
                   help="bound denominator: wilson 1+z^2/n (default) or figure3 1+z^2/(2n) as printed")
    g.add_argument("--ties", choices=TIE_RULES,
                   help="tie rule: random (default), first, last (= Figure 3's strict '>')")
    g.add_argument("--leader", choices=LEADER_KINDS,
                   help="leader table per input: joint (action, signal) pairs (default) or separate")
    g.add_argument("--inputs", choices=INPUT_KINDS, help="instructor input function (default biased)")
    g.add_argument("--unbiased", action="store_true", help="shorthand for --inputs unbiased")
    g.add_argument("--max-run", type=int, dest="max_run",
                   help="biased inputs: longest allowed series of one input (default 1)")
    g.add_argument("--criterion", choices=CRITERIA,
                   help="convergence: rounds (default) or per-input success counts")
    g.add_argument("--rounds", type=int, help="rounds (or successes per input) without failure (default 3)")
    g.add_argument("--count-verification", action="store_true", default=None, dest="count_verification",
                   help="count the k verification iterations (default: not counted)")
    g.add_argument("--cap", type=int, help="iteration cap per run (default 5,000,000)")


def config_from_args(args):
    from learner_nodes.language import Config
    kw = dict(VARIANTS[args.variant])
    for f in FIELDS:
        v = getattr(args, f, None)
        if v is not None:
            kw[f] = v
    if getattr(args, "unbiased", False):
        if getattr(args, "inputs", None) not in (None, "unbiased"):
            raise SystemExit(f"socbots language: error: --unbiased is --inputs unbiased; it contradicts --inputs "
                             f"{args.inputs}")
        kw["inputs"] = "unbiased"
    try:
        return Config(**kw)
    except ValueError as exc:  # a clear message instead of a traceback
        raise SystemExit(f"socbots language: error: {exc}")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=SEED, default=0, help="master seed (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--out", help="also write the JSON object to this file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _variant_args(p)


def _emit(args, obj: dict, text: str) -> None:
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(obj, fh, indent=1)
            fh.write("\n")
    if args.json:
        json.dump(obj, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(text)


def _sizes(s: str) -> list[int]:
    try:
        out = [int(v) for v in s.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"sizes must be comma-separated integers, got {s!r}")
    if not out or min(out) < 2:
        raise argparse.ArgumentTypeError(f"sizes must be >= 2, got {s!r}")
    return out


IMPLS = ("auto", "numba", "batched", "plain")
IMPL_HELP = ("implementation: numba (the compiled kernel), batched (numpy), plain (the reference loop); "
             "all give the same results. auto (default) = numba if it is installed, else batched")


def _impl_kernel_or_plain(p: argparse.ArgumentParser) -> None:
    """``--impl`` of the commands whose only fast implementation is the numba kernel."""
    p.add_argument("--impl", choices=("auto", "numba", "plain"), default="auto",
                   help="numba (the compiled kernel) or plain (the reference loop), same results; "
                        "auto (default) = numba if it is installed, else plain")


def resolve_impl(impl: str, fallback: str = "batched") -> str:
    """The implementation that will run: ``auto``/``numba`` become ``fallback`` (saying so on
    stderr when numba was asked for) if the kernel cannot run here."""
    if impl not in ("auto", "numba"):
        return impl
    from learner_nodes.language_kernel import unavailable
    why = unavailable()
    if why is None:
        return "numba"
    if impl == "numba":
        print(f"socbots language: numba kernel unavailable ({why}); using {fallback}", file=sys.stderr)
    return fallback


def runner(impl: str):
    """run_plain-shaped function of a resolved implementation name."""
    if impl == "numba":
        from learner_nodes.language_kernel import run_kernel
        return run_kernel
    if impl == "batched":
        from learner_nodes.language_batched import run_batched
        return run_batched
    from learner_nodes.language import run_plain
    return run_plain


def register_bench(sub, name: str) -> None:
    """The benchmark subcommand; also registered as ``socbots bench language``."""
    b = sub.add_parser(name, help="iterations/second of the plain loop vs the batched and compiled implementations",
                       description="Times run_plain on the first --plain-runs runs, and run_batched and the numba "
                                   "kernel (compiled before timing) on --runs runs of each size; reports "
                                   "iterations per wall second and per CPU second, the speedups over the plain "
                                   "loop (per CPU second), and whether the shared runs gave identical results.")
    b.add_argument("--sizes", type=_sizes, default=[3, 5, 10], help="sizes to time (default 3,5,10)")
    b.add_argument("--members", type=AT_LEAST_TWO, default=2, help="troupe size (default 2)")
    b.add_argument("--runs", type=COUNT, default=100, help="runs per size for the batched timing (default 100)")
    b.add_argument("--plain-runs", type=COUNT, default=30,
                   help="runs per size for the plain timing (default 30); the first min(--plain-runs, --runs) "
                        "runs are compared")
    _common(b)
    b.set_defaults(func=cmd_bench)


def register(subparsers) -> None:
    p = subparsers.add_parser("language", help="Yanco & Stein adaptive communication protocol (headless)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="language_cmd", metavar="SUBCOMMAND")

    t = sub.add_parser("trace", help="one run, iteration by iteration (as in the paper's Table 1)")
    t.add_argument("--size", type=AT_LEAST_TWO, default=2, help="language size k (default 2)")
    t.add_argument("--members", type=AT_LEAST_TWO, default=2, help="troupe size (default 2)")
    t.add_argument("--run", type=integer(0), default=0, help="which run of the seed's run streams (default 0)")
    t.add_argument("--max-lines", type=COUNT, default=60, dest="max_lines",
                   help="text output: show at most this many iterations (first and last half; default 60)")
    _common(t)
    t.set_defaults(func=cmd_trace)

    tb = sub.add_parser("table", help="iterations to convergence per language size (the paper's Table 2)")
    tb.add_argument("--members", type=AT_LEAST_TWO, default=2, help="troupe size (default 2)")
    tb.add_argument("--sizes", type=_sizes, default=[2, 3, 4, 5, 10, 20], help="comma-separated (default 2,3,4,5,10,20)")
    tb.add_argument("--runs", type=COUNT, default=100, help="runs per size (default 100)")
    tb.add_argument("--impl", choices=IMPLS, default="auto", help=IMPL_HELP)
    tb.add_argument("--jobs", type=COUNT, default=1, help="worker processes over sizes (default 1)")
    _common(tb)
    _executor_args(tb)
    tb.set_defaults(func=cmd_table)

    a = sub.add_parser("adapt", help="converge, change the task on one input, measure relearning")
    a.add_argument("--size", type=AT_LEAST_TWO, default=2, help="language size k (default 2)")
    a.add_argument("--members", type=AT_LEAST_TWO, default=2, help="troupe size (default 2)")
    a.add_argument("--runs", type=COUNT, default=100, help="runs (default 100)")
    a.add_argument("--change", choices=("leader", "follower", "all"), default="leader",
                   help="what changes on the last input (default leader: for k=2, leader spins, follower straight)")
    _impl_kernel_or_plain(a)
    _common(a)
    a.set_defaults(func=cmd_adapt)

    register_bench(sub, "bench")
    register_bootstrap(sub)
    register_compose(sub)

    sw = sub.add_parser("sweep", help="the variant comparison of the report: many variants x sizes",
                        description="Runs every variant of a fixed list (--list named: one change from the "
                                    "default per row; --list grid: leader x ties x prior x verification x "
                                    "inputs) through --impl (default: the numba kernel if installed); the variant flags are "
                                    "applied first, so e.g. --cap applies to every row.")
    sw.add_argument("--list", choices=("named", "grid"), default="named", dest="which")
    sw.add_argument("--sizes", type=_sizes, default=[2, 3, 4, 5], help="comma-separated (default 2,3,4,5)")
    sw.add_argument("--members", type=AT_LEAST_TWO, default=2, help="troupe size (default 2)")
    sw.add_argument("--runs", type=COUNT, default=100, help="runs per size (default 100)")
    sw.add_argument("--impl", choices=IMPLS, default="auto", help=IMPL_HELP)
    sw.add_argument("--jobs", type=COUNT, default=1, help="worker processes over cells (default 1)")
    _common(sw)
    _executor_args(sw)
    sw.set_defaults(func=cmd_sweep)

    pl = sub.add_parser("plot", help="pictures from the JSON written by table/trace (--out)")
    pl.add_argument("--tables", nargs="+", required=True, help="table JSON files (label=path or path)")
    pl.add_argument("--trace", help="trace JSON file")
    pl.add_argument("--outdir", default=None, help="where the PNGs go (default: a new folder runs/language-plot-<time>; "
                    "the committed figures are refreshed only by an explicit --outdir results/language)")
    pl.add_argument("--seed", type=SEED, default=0, help="unused (uniform CLI)")
    pl.add_argument("--json", action="store_true", help="print the written file names as JSON")
    pl.set_defaults(func=cmd_plot)

    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


# ---------------------------------------------------------------- trace
def cmd_trace(args) -> int:
    from learner_nodes.language import (InputSource, Task, Troupe, UniformStream, run_generator,
                                        run_to_convergence, uniforms_per_iteration)
    cfg = config_from_args(args)
    k, m = args.size, args.members
    gen = run_generator(args.seed, m, k, args.run)  # not the ones before it: a large --run would make them all
    troupe = Troupe(k, m, cfg)
    res = run_to_convergence(troupe, Task.identity(k, m), InputSource(k, cfg.inputs, cfg.max_run),
                             UniformStream(gen, uniforms_per_iteration(m - 1)), cfg, trace=True)
    from learner_nodes.language import describe_state
    state = describe_state(troupe)
    if len(res.trace) > args.max_lines:
        shown = res.trace[:args.max_lines // 2] + res.trace[-args.max_lines // 2:]
    else:
        shown = res.trace
    if k == 2:
        inp_n, act_n, sig_n = ("○○", "↑↑"), ("spin", "straight"), ("low", "high")
    else:
        inp_n = [f"i{i}" for i in range(k)]
        act_n = [f"a{i}" for i in range(k)]
        sig_n = [f"s{i}" for i in range(k)]
    lines = [f"{'#':>4} {'phase':6} {'input':6} {'leader':9} {'signal':6} {'followers':18} reinf"]
    half = args.max_lines // 2
    for n_line, r in enumerate(shown):
        if n_line == half and len(shown) < len(res.trace):
            lines.append(f"   ... ({len(res.trace) - len(shown)} iterations not shown)")
        lines.append(f"{r['iteration']:>4} {r['phase']:6} {inp_n[r['input']]:6} {act_n[r['leader_action']]:9} "
                     f"{sig_n[r['signal']]:6} {','.join(act_n[a] for a in r['follower_actions']):18} "
                     f"{'+' if r['reward'] else '-'}")
    from learner_nodes.language import dialect_name
    dname = dialect_name(res.dialect, k) if res.converged else None
    lines.append(f"converged={res.converged} iterations={res.iterations} (executed {res.executed}) dialect: {dname}")
    if not res.converged:
        lines.append("final greedy choices: " + json.dumps(state))
    obj = {"command": "trace", "seed": args.seed, "run": args.run, "size": k, "members": m,
           "config": cfg.as_dict(), "converged": res.converged, "iterations": res.iterations,
           "executed": res.executed, "dialect": list(res.dialect) if res.dialect else None,
           "dialect_name": dname, "final_state": state, "trace": res.trace}
    _emit(args, obj, "\n".join(lines))
    return 0


# ---------------------------------------------------------------- table
def _executor_args(p: argparse.ArgumentParser) -> None:
    from socbots_tools.executor import add_executor_args
    add_executor_args(p, "--jobs")


def _run_cells(args, jobs: list, desc: str, unit: str) -> list:
    """``_cell`` of every job through the chosen executor (``--jobs`` spawned processes, or Ray), kept in ``--cache``."""
    from msgs_json.codec import stable_hash
    from socbots_tools.executor import executor_from_args, run_jobs
    keys = [f"cell_k{k}_m{members}_r{runs}_s{seed}_{impl}_{stable_hash(cfg.as_dict())}"
            for k, members, runs, seed, cfg, impl in jobs]
    with executor_from_args(args, args.jobs, method="spawn") as ex:
        return run_jobs(_cell, jobs, keys, ex, cache_dir=args.cache, desc=desc, unit=unit,
                        progress=not args.quiet and sys.stderr.isatty())


def _cell(job):
    k, members, runs, seed, cfg, impl = job
    import time
    from learner_nodes.language import summarize
    t0, c0 = time.perf_counter(), time.process_time()
    res = runner(impl)(k, members, runs, seed, cfg)
    dt = time.perf_counter() - t0
    s = summarize(res, k)
    s["wall_s"] = dt
    s["cpu_s"] = time.process_time() - c0  # this cell's CPU time (the machine may be shared)
    s["iterations_per_s"] = s["executed_iterations"] / dt if dt > 0 else None
    return k, s


def cmd_table(args) -> int:
    import time
    cfg = config_from_args(args)
    impl = resolve_impl(args.impl)
    jobs = [(k, args.members, args.runs, args.seed, cfg, impl) for k in args.sizes]
    # largest first so the parallel pool finishes sooner
    jobs.sort(key=lambda j: -j[0])
    t0 = time.perf_counter()
    out = {int(k): s for k, s in _run_cells(args, jobs, f"language table M={args.members}", "size")}
    wall = time.perf_counter() - t0
    sizes = {str(k): out[k] for k in sorted(out)}
    obj = {"command": "table", "seed": args.seed, "members": args.members, "runs": args.runs,
           "impl": impl, "jobs": args.jobs, "config": cfg.as_dict(), "wall_s": wall,
           "cpu_s_sum": sum(s["cpu_s"] for s in sizes.values()), "sizes": sizes}
    lines = [f"members={args.members} runs={args.runs} variant={cfg.as_dict()}",
             f"{'size':>4} {'mean':>12} {'min':>9} {'max':>9} {'not conv':>8} {'dialects':>8} {'wall s':>7}"]
    for k, s in sizes.items():
        mean = f"{s['mean']:.2f}" if s["mean"] is not None else "-"
        lines.append(f"{k:>4} {mean:>12} {s['min'] if s['min'] is not None else '-':>9} "
                     f"{s['max'] if s['max'] is not None else '-':>9} {s['not_converged']:>8} "
                     f"{s['distinct_dialects']:>8} {s['wall_s']:>7.1f}")
        if int(k) <= 3:
            lines.append(f"      dialects: {s['dialects']}")
    lines.append(f"wall time {wall:.1f} s, CPU time of the cells {obj['cpu_s_sum']:.1f} s")
    _emit(args, obj, "\n".join(lines))
    return 0


# ---------------------------------------------------------------- adapt
def cmd_adapt(args) -> int:
    import numpy as np
    from learner_nodes.language import Task, adapt_runs
    cfg = config_from_args(args)
    impl = resolve_impl(args.impl, fallback="plain")
    if impl == "numba":
        from learner_nodes.language_kernel import adapt_kernel as adapt_runs
    k, m = args.size, args.members
    runs = adapt_runs(k, m, args.runs, args.seed, cfg, args.change)
    both = [r for r in runs if r["first"] is not None and r["relearn"] is not None]
    first = np.array([r["first"] for r in both], float)
    rel = np.array([r["relearn"] for r in both], float)
    ratio = rel / first if both else np.array([])

    def st(a):
        return None if a.size == 0 else {"mean": float(a.mean()), "median": float(np.median(a)),
                                         "min": float(a.min()), "max": float(a.max())}
    task0 = Task.identity(k, m)
    obj = {"command": "adapt", "seed": args.seed, "size": k, "members": m, "runs": args.runs,
           "change": args.change, "impl": impl, "config": cfg.as_dict(),
           "task_before": [list(a) for a in task0.actions],
           "task_after": [list(a) for a in task0.changed(args.change).actions],
           "first_not_converged": sum(r["first"] is None for r in runs),
           "relearn_not_converged": sum(r["first"] is not None and r["relearn"] is None for r in runs),
           "first": st(first), "relearn": st(rel), "ratio_relearn_over_first": st(ratio),
           "signals_changed": {str(v): sum(r["signals_changed"] == v for r in both)
                               for v in sorted({r["signals_changed"] for r in both})},
           "per_run": runs}
    f, r_, q = obj["first"], obj["relearn"], obj["ratio_relearn_over_first"]
    text = (f"size={k} members={m} runs={args.runs} change={args.change}\n"
            f"task before {obj['task_before']} after {obj['task_after']}\n"
            + (f"first learning: mean {f['mean']:.1f} median {f['median']:.0f} range {f['min']:.0f}-{f['max']:.0f}\n"
               f"relearning:     mean {r_['mean']:.1f} median {r_['median']:.0f} range {r_['min']:.0f}-{r_['max']:.0f}\n"
               f"ratio relearn/first: mean {q['mean']:.2f} median {q['median']:.2f}\n" if both else "no run converged twice\n")
            + f"not converged: first {obj['first_not_converged']}, relearn {obj['relearn_not_converged']}; "
              f"signals changed: {obj['signals_changed']}")
    _emit(args, obj, text)
    return 0


# ---------------------------------------------------------------- bench
def cmd_bench(args) -> int:
    import time
    from learner_nodes.language import run_plain
    from learner_nodes.language_batched import run_batched
    cfg = config_from_args(args)
    from learner_nodes.language_kernel import unavailable
    impls = [("batched", run_batched)]
    why = unavailable()
    if why is not None:
        print(f"socbots language bench: numba kernel unavailable ({why}); not timed", file=sys.stderr)
    else:
        from learner_nodes.language_kernel import run_kernel, warm_up
        warm_up()  # compile (or load the cache) before any timing
        impls.append(("numba", run_kernel))

    def timed(fn, runs, k):
        t0, c0 = time.perf_counter(), time.process_time()
        res = fn(k, args.members, runs, args.seed, cfg)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        it = sum(r.executed for r in res)
        # iterations per wall second and per CPU second (the latter is fair on a shared machine)
        return res, {"runs": runs, "iterations": it, "wall_s": wall, "cpu_s": cpu,
                     "iterations_per_s": it / wall, "iterations_per_cpu_s": it / cpu}

    rows = {}
    shared = min(args.plain_runs, args.runs)  # the runs both timings did: the first ones of the same streams
    for k in args.sizes:
        rp, row = timed(run_plain, args.plain_runs, k)
        rows[str(k)] = r = {"plain": row}
        first = [(x.iterations, x.dialect) for x in rp[:shared]]
        for name, fn in impls:
            res, r[name] = timed(fn, args.runs, k)
            key = "" if name == "batched" else f"_{name}"
            r[f"speedup{key}"] = r[name]["iterations_per_cpu_s"] / row["iterations_per_cpu_s"]
            r[f"first_runs_identical{key}"] = first == [(x.iterations, x.dialect) for x in res[:shared]]
    obj = {"command": "bench", "seed": args.seed, "members": args.members, "config": cfg.as_dict(),
           "runs": args.runs, "plain_runs": args.plain_runs, "compared_runs": shared,
           "impls": ["plain"] + [n for n, _ in impls], "sizes": rows}
    lines = [f"{'size':>4} {'impl':8} {'it/s':>11} {'it/CPU s':>11} {'speedup (CPU)':>13} identical"]
    for k, r in rows.items():
        for name in obj["impls"]:
            key = "" if name == "batched" else f"_{name}"
            sp, same = ("", "") if name == "plain" else (f"{r[f'speedup{key}']:.1f}", r[f"first_runs_identical{key}"])
            lines.append(f"{k:>4} {name:8} {r[name]['iterations_per_s']:>11.0f} {r[name]['iterations_per_cpu_s']:>11.0f} "
                         f"{sp:>13} {same}")
    _emit(args, obj, "\n".join(lines))
    return 0


# ---------------------------------------------------------------- plot
def cmd_plot(args) -> int:
    from socbots_tools.language_plots import PlotInputError, plot_all
    import time
    outdir = args.outdir or f"runs/language-plot-{time.strftime('%Y%m%d-%H%M%S')}"
    try:
        files = plot_all(args.tables, args.trace, outdir)
    except PlotInputError as exc:
        raise SystemExit(f"socbots language plot: {exc}")
    if args.json:
        print(json.dumps({"command": "plot", "files": files}))
    else:
        print("\n".join(files))
    return 0


# ---------------------------------------------------------------- sweep
NAMED_SWEEP = [
    ("default", {}), ("separate", {"leader": "separate"}), ("half", {"prior": "half"}),
    ("bag", {"inputs": "bag"}), ("untried", {"prior": "untried"}),
    ("untried-z0.5", {"prior": "untried", "z": 0.5}), ("z0.5", {"z": 0.5}), ("z1.96", {"z": 1.96}),
    ("figure3-denominator", {"denominator": "figure3"}), ("counts", {"criterion": "counts"}),
    ("separate-last-bag", {"leader": "separate", "ties": "last", "inputs": "bag"}),
    ("unbiased", {"inputs": "unbiased"}),
]


def _grid():
    import itertools
    for lead, ties, prior, cv, inp in itertools.product(("joint", "separate"), ("random", "last"),
                                                         ("failure", "untried", "half"), (False, True),
                                                         ("biased", "bag")):
        yield (f"{lead} {ties} {prior} {'vc' if cv else '--'} {inp}",
               {"leader": lead, "ties": ties, "prior": prior, "count_verification": cv, "inputs": inp})


def cmd_sweep(args) -> int:
    import dataclasses
    base = config_from_args(args)
    impl = resolve_impl(args.impl)
    rows = NAMED_SWEEP if args.which == "named" else list(_grid())
    jobs = [(k, args.members, args.runs, args.seed, dataclasses.replace(base, **kw), impl)
            for _, kw in rows for k in args.sizes]
    done = iter(_run_cells(args, jobs, "language sweep", "cell"))
    out, lines = {}, []
    for name, kw in rows:
        cfg = dataclasses.replace(base, **kw)
        cells, txt = {}, []
        for k in args.sizes:
            _, s = next(done)
            for f in ("iterations", "wall_s", "cpu_s", "iterations_per_s"):  # the sweep reports results only
                s.pop(f)
            cells[str(k)] = s
            txt.append(f"k{k}: {s['mean']:.2f} [{s['min']}-{s['max']}] nc={s['not_converged']}"
                       if s["mean"] is not None else f"k{k}: nc={s['not_converged']}")
        out[name] = {"config": cfg.as_dict(), "sizes": cells}
        lines.append(f"{name:28s} " + " | ".join(txt))
    obj = {"command": "sweep", "list": args.which, "seed": args.seed, "members": args.members,
           "runs": args.runs, "impl": impl, "variants": out}
    _emit(args, obj, "\n".join(lines))
    return 0


# ---------------------------------------------------------------- beyond the paper (issue 15)
def register_bootstrap(sub) -> None:
    """``bootstrap``: the first of the two experiments the paper leaves for future work (``compose``: the second)."""
    bs = sub.add_parser("bootstrap", help="two members agree on a dialect first, then the others join (section 6.5)",
                        description="Per size: the M-member troupe from scratch (the same runs as `language table "
                                    "--members M`), then a newcomer replacing a follower (and then the leader) of "
                                    "the converged troupe; and the bootstrapped troupe: --pairs-first members "
                                    "converge first, the others join one at a time or all at once while everybody "
                                    "keeps learning. Speedup = scratch mean / bootstrapped mean, with a 95 %% "
                                    "resampling interval. See learner_nodes/language_bootstrap.py.")
    bs.add_argument("--members", type=int, default=3, help="troupe size M (default 3)")
    bs.add_argument("--sizes", type=_sizes, default=[2, 3, 4, 5], help="comma-separated language sizes (default 2,3,4,5)")
    bs.add_argument("--runs", type=COUNT, default=100, help="runs per size and schedule (default 100)")
    bs.add_argument("--pairs-first", type=int, default=2, dest="pairs_first",
                    help="members (leader included) that learn first (default 2)")
    bs.add_argument("--schedule", choices=("one-at-a-time", "all-at-once", "both"), default="both",
                    help="how the others join (default both)")
    bs.add_argument("--plot", default=None, help="also write the iterations plot (PNG) to this file")
    _impl_kernel_or_plain(bs)
    _common(bs)
    bs.set_defaults(func=cmd_bootstrap)


def _bar(args, total: int, desc: str):
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit="run", file=sys.stderr, disable=args.quiet or not sys.stderr.isatty())


def cmd_bootstrap(args) -> int:
    from learner_nodes import language_bootstrap as lb
    cfg = config_from_args(args)
    m, p = args.members, args.pairs_first
    try:
        lb.check_args(2, m, p)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    impl = resolve_impl(args.impl, fallback="plain")
    schedules = list(lb.SCHEDULES) if args.schedule == "both" else [args.schedule]
    bar = _bar(args, len(args.sizes) * args.runs * (1 + len(schedules)), f"language bootstrap M={m}")
    sizes, lines = {}, [f"members={m} pairs_first={p} runs={args.runs} impl={impl}",
                        f"{'size':>4} {'case':16} {'mean':>10} {'min':>7} {'max':>7} {'nc':>4} speedup (95% interval)"]
    for k in args.sizes:
        sc = lb.scratch_cell(k, m, args.runs, args.seed, cfg, impl, progress=bar.update)
        scratch_its = [r.scratch.iterations for r in sc]
        cell = {"scratch": {**lb.stats(scratch_its), "iterations": scratch_its},
                "replace_follower": {**lb.stats([r.replace_follower for r in sc]),
                                     "iterations": [r.replace_follower for r in sc]},
                "replace_leader": {**lb.stats([r.replace_leader for r in sc]),
                                   "iterations": [r.replace_leader for r in sc]}}
        for sch in schedules:
            res = lb.bootstrap_cell(k, m, args.runs, args.seed, cfg, p, sch, impl, progress=bar.update)
            its = [r.iterations for r in res]
            names = ["pair"] + [f"join_{i + 1}" for i in range(len(res[0].phases) - 1)]
            cell[sch] = {**lb.stats(its), "iterations": its,
                         "phases": {n: lb.stats([r.phases[i] for r in res]) for i, n in enumerate(names)},
                         "speedup": lb.speedup(scratch_its, its)}
        sizes[str(k)] = cell
        for case in ["scratch", *schedules, "replace_follower", "replace_leader"]:
            s = cell[case]
            sp = s.get("speedup")
            sp_txt = f"{sp['ratio_of_means']:.2f} ({sp['ci95'][0]:.2f}-{sp['ci95'][1]:.2f})" if sp else ""
            mean = f"{s['mean']:.1f}" if s["mean"] is not None else "-"
            lines.append(f"{k:>4} {case:16} {mean:>10} {s['min'] if s['min'] is not None else '-':>7} "
                         f"{s['max'] if s['max'] is not None else '-':>7} {s['not_converged']:>4} {sp_txt}")
    bar.close()
    obj = {"command": "bootstrap", "seed": args.seed, "members": m, "pairs_first": p, "runs": args.runs,
           "schedules": schedules, "impl": impl, "config": cfg.as_dict(), "sizes": sizes}
    if args.plot:
        from socbots_tools.language_beyond_plots import plot_bootstrap
        plot_bootstrap(obj, args.plot)
        lines.append(f"plot: {args.plot}")
    _emit(args, obj, "\n".join(lines))
    return 0


def _grid_specs(s: str) -> list[tuple[int, int]]:
    try:
        out = [tuple(int(v) for v in item.lower().split("x")) for item in s.split(",") if item.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--scale takes DxS items, comma-separated (e.g. 2x2,4x3), got {s!r}")
    if not out or any(len(t) != 2 or min(t) < 1 or max(t) < 2 for t in out):
        raise argparse.ArgumentTypeError(f"--scale takes DxS items with D, S >= 1 and D*S >= 2, got {s!r}")
    return out


def register_compose(sub) -> None:
    c = sub.add_parser("compose", help="a compositional (direction, speed) language learned per word (section 7)",
                       description="Actions are (direction, speed) pairs; an utterance is one direction word and "
                                   "one speed word (radio layout 'words'); the leader and the followers learn per "
                                   "word, the reward is task based on the whole action. Compared with the flat "
                                   "language of D*S single signals (the `language table` troupe at k = D*S): "
                                   "iterations to convergence and learned table entries. --holdout H combinations "
                                   "are never taught; after convergence each is tried once (no reinforcement): "
                                   "unseen_understood_fraction. --scale adds the comparison over several D x S. "
                                   "See learner_nodes/language_compose.py.")
    c.add_argument("--directions", type=int, default=4, help="direction vocabulary = directions D (default 4)")
    c.add_argument("--speeds", type=int, default=3, help="speed vocabulary = speed bands S (default 3)")
    c.add_argument("--members", type=int, default=2, help="troupe size (default 2)")
    c.add_argument("--runs", type=COUNT, default=100, help="runs per language (default 100)")
    c.add_argument("--holdout", type=int, default=None,
                   help="combinations held out for the generalisation test, along the wrapped diagonal "
                        "(default D; 0 = no test)")
    c.add_argument("--scale", type=_grid_specs, default=None,
                   help="also run these D x S grids, e.g. 2x2,3x2,3x3,4x3,4x4,5x4 (no hold-out)")
    c.add_argument("--plot", default=None, help="with --scale: write the scaling plot (PNG) to this file")
    c.add_argument("--follower-cue", choices=("none", "direction", "speed"), default="none", dest="follower_cue",
                   help="the followers also see this part of the instructor's input (section 3's future work) and "
                        "read the leader's words in its light: their tables are indexed by (word, cue); the same "
                        "for the flat language (default none)")
    _impl_kernel_or_plain(c)
    _common(c)
    c.set_defaults(func=cmd_compose)


def _compose_pair(d: int, s: int, args, cfg, impl, bar, held=None) -> dict:
    """The compositional (d, s) language and the flat d*s one, optionally with held-out combinations."""
    from learner_nodes import language_bootstrap as lb
    from learner_nodes import language_compose as lc
    out = {}
    cue = {"none": None, "direction": 0, "speed": 1}[getattr(args, "follower_cue", "none")]
    cues = None if cue is None else [c[cue] for c in lc.combinations((d, s))]  # same for both: flat index = (d, s)'s
    for name, comps in (("compositional", (d, s)), ("flat", (d * s,))):
        idx = [] if held is None else [lc.flat_index(h, (d, s)) for h in held]
        res = lc.compose_cell(comps, args.members, args.runs, args.seed, cfg, idx, impl, progress=bar.update, cues=cues)
        its = [r.iterations for r in res]
        cell = {**lb.stats(its), "table_entries": lc.table_entries(comps, args.members, lc.n_cues(cues)),
                "iterations": its}
        if held is not None:
            probes = [r.probes for r in res if r.probes is not None]
            n = sum(len(p) for p in probes)
            cell["unseen_understood_fraction"] = sum(map(sum, probes)) / n if n else None
            cell["unseen_understood_per_combination"] = {
                f"{h[0]},{h[1]}": sum(p[i] for p in probes) / len(probes) if probes else None for i, h in enumerate(held)}
            cell["runs_understanding_every_unseen"] = sum(all(p) for p in probes)
        out[name] = cell
    sp = lb.speedup(out["flat"]["iterations"], out["compositional"]["iterations"])
    out["speedup_flat_over_compositional"] = sp
    return out


def cmd_compose(args) -> int:
    from learner_nodes import language_compose as lc
    cfg = config_from_args(args)
    d, s = args.directions, args.speeds
    h = d if args.holdout is None else args.holdout
    try:
        lc.check((d, s), args.members, cfg)
        held = lc.diagonal_holdout((d, s), h) if h else None
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.plot and not args.scale:
        print("error: --plot needs --scale", file=sys.stderr)
        return 2
    impl = resolve_impl(args.impl, fallback="plain")
    grids = args.scale or []
    bar = _bar(args, 2 * args.runs * (1 + (held is not None) + len(grids)), "language compose")
    main = _compose_pair(d, s, args, cfg, impl, bar)
    obj = {"command": "compose", "seed": args.seed, "directions": d, "speeds": s, "members": args.members,
           "runs": args.runs, "impl": impl, "follower_cue": args.follower_cue, "config": cfg.as_dict(), **main}
    lines = [f"directions={d} speeds={s} members={args.members} runs={args.runs} impl={impl}",
             f"{'language':14} {'mean':>10} {'min':>7} {'max':>8} {'nc':>4} {'entries':>8}"]

    def row(name, c):
        mean = f"{c['mean']:.1f}" if c["mean"] is not None else "-"
        return (f"{name:14} {mean:>10} {c['min'] if c['min'] is not None else '-':>7} "
                f"{c['max'] if c['max'] is not None else '-':>8} {c['not_converged']:>4} {c['table_entries']['total']:>8}")
    lines += [row("compositional", main["compositional"]), row(f"flat ({d * s})", main["flat"])]
    if main["speedup_flat_over_compositional"]:
        sp = main["speedup_flat_over_compositional"]
        lines.append(f"flat / compositional mean: {sp['ratio_of_means']:.1f} ({sp['ci95'][0]:.1f}-{sp['ci95'][1]:.1f})")
    if held is not None:
        ho = _compose_pair(d, s, args, cfg, impl, bar, held)
        obj["holdout"] = {"combinations": [list(c) for c in held], **ho}
        obj["unseen_understood_fraction"] = ho["compositional"]["unseen_understood_fraction"]
        fl = ho["flat"]["unseen_understood_fraction"]
        lines.append(f"held out {len(held)} of {d * s} combinations {[tuple(c) for c in held]}: learning on the rest "
                     f"{ho['compositional']['mean'] or float('nan'):.1f} (nc {ho['compositional']['not_converged']}); "
                     f"unseen understood on first use: compositional {obj['unseen_understood_fraction']}, "
                     f"flat {fl}")
    else:
        obj["unseen_understood_fraction"] = None
    if grids:
        obj["scaling"] = {}
        for gd, gs in grids:
            p = _compose_pair(gd, gs, args, cfg, impl, bar)
            obj["scaling"][f"{gd}x{gs}"] = {"directions": gd, "speeds": gs, "actions": gd * gs, **p}
            lines += [f"scale {gd}x{gs}:", "  " + row("compositional", p["compositional"]),
                      "  " + row(f"flat ({gd * gs})", p["flat"])]
        if args.plot:
            from socbots_tools.language_beyond_plots import plot_compose_scaling
            plot_compose_scaling(obj, args.plot)
            lines.append(f"plot: {args.plot}")
    bar.close()
    _emit(args, obj, "\n".join(lines))
    return 0
