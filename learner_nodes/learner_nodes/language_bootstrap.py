"""Beyond Yanco & Stein 1993 (section 6.5): a troupe that bootstraps its newcomers.  No ROS here.

The paper's suggestion: "having a subset of the agents ... agree on a dialect, then have these
robots bootstrap the other members of the troupe".  One run of ``bootstrap_run`` with ``members``
M, ``pairs_first`` P (default 2: the leader and one follower) and a schedule:

1. the first P members (the leader and P - 1 followers) learn the identity task on their own until
   the convergence tracker says converged (``language.run_to_convergence``);
2. the other M - P followers join, with fresh tables: ``"one-at-a-time"`` adds one follower, runs
   until the troupe (now one member larger) is converged again, then adds the next;
   ``"all-at-once"`` adds all of them, then runs once until converged.  Newcomers learn from the
   leader's signals with the same interval estimation and the same task-based reward (1 only if
   every current member did its appropriate action); the established members keep learning as
   well (nobody is frozen).

Every phase has its own convergence tracker and the per-phase iteration cap ``cfg.cap``; the
learners, the instructor's input source and the random stream carry over from phase to phase.
A run's ``iterations`` are all iterations executed in all phases, minus the final phase's k
verification iterations (unless ``cfg.count_verification``), so they count like a run from
scratch (whose final verification is not counted either): the verification of an earlier phase
is real work of the bootstrapped troupe and is counted.

``scratch_run``: the M-member troupe learning from scratch, exactly ``language.run_plain``'s run
(same generator, same numbers as ``socbots language table --members M``), then the replacement
case: a converged troupe in which the last follower is swapped for a newcomer with fresh tables
(a robot swapped out mid-run), iterations until converged again (``replace_follower``), and
after that the same with the leader swapped for a fresh one (``replace_leader``).

Random streams: every iteration consumes D = 3 + (M - 1) uniforms in ``language``'s order
[input, leader pair, leader signal, follower 1, ..., follower M - 1] whatever the number of
members present (absent followers' uniforms are skipped).  Scratch runs use
``language.run_generators(seed, M, k, runs)``; bootstrap runs use ``bootstrap_generators`` (spawn
key (M, k, 1, P)), the same for both schedules, so with one newcomer the two schedules are the
same run.

Two implementations with equal results run for run (tests): the plain loop over
``language.Troupe`` (``impl="plain"``) and the numba kernel ``language_kernel._advance`` on
uniforms pre-drawn from the same Generator (``impl="numba"``), where a phase with n followers
runs the kernel on views of the first n followers' tables.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from learner_nodes.language import (Config, Follower, InputSource, Leader, RunResult, Task, Troupe,
                                    UniformStream, run_generators, run_to_convergence,
                                    uniforms_per_iteration)

SCHEDULES = ("one-at-a-time", "all-at-once")


def check_args(k: int, members: int, pairs_first: int) -> None:
    if k < 2:
        raise ValueError(f"language size must be >= 2, got {k}")
    if not 2 <= pairs_first < members:
        raise ValueError(f"need 2 <= pairs_first < members (someone must join), got pairs_first={pairs_first} "
                         f"members={members}")


def join_groups(members: int, pairs_first: int, schedule: str) -> list[int]:
    """How many followers join in each phase after the first."""
    if schedule not in SCHEDULES:
        raise ValueError(f"schedule must be one of {SCHEDULES}, got {schedule!r}")
    n = members - pairs_first
    return [1] * n if schedule == "one-at-a-time" else [n]


def bootstrap_generators(seed: int, members: int, k: int, runs: int, pairs_first: int) -> list[np.random.Generator]:
    """One Generator per bootstrap run (both schedules use the same ones)."""
    ss = np.random.SeedSequence(seed, spawn_key=(members, k, 1, pairs_first))
    return [np.random.Generator(np.random.PCG64(c)) for c in ss.spawn(runs)]


@dataclass
class BootstrapResult:
    """One bootstrap run: ``iterations`` (None if a phase hit the cap), ``executed`` iterations,
    ``phases``: each phase's tracker iterations (pair phase first; None from the failed phase on)."""

    converged: bool
    iterations: int | None
    executed: int
    phases: list[int | None]


@dataclass
class ScratchResult:
    """One run from scratch, then the replacements (None: not converged, or not reached)."""

    scratch: RunResult
    replace_follower: int | None
    replace_leader: int | None


def _total(executed: int, k: int, cfg: Config) -> int:
    return executed if cfg.count_verification else executed - k


def _phases(groups: list[int], phase, k: int, cfg: Config) -> BootstrapResult:
    """The pair phase, then one phase per group of newcomers; ``phase(g)`` adds g followers and
    runs until converged (a ``RunResult``)."""
    phases: list[int | None] = []
    executed = 0
    for g in [0] + groups:
        r = phase(g)
        executed += r.executed
        phases.append(r.iterations)
        if not r.converged:
            phases += [None] * (len(groups) + 1 - len(phases))
            return BootstrapResult(False, None, executed, phases)
    return BootstrapResult(True, _total(executed, k, cfg), executed, phases)


# ------------------------------------------------------------------ plain reference loop
def bootstrap_run_plain(k: int, members: int, pairs_first: int, schedule: str, cfg: Config,
                        gen: np.random.Generator) -> BootstrapResult:
    groups = join_groups(members, pairs_first, schedule)
    troupe = Troupe(k, pairs_first, cfg)
    source = InputSource(k, cfg.inputs, cfg.max_run)
    stream = UniformStream(gen, uniforms_per_iteration(members - 1))

    def phase(g: int) -> RunResult:
        for _ in range(g):
            troupe.followers.append(Follower(k, cfg))
        troupe.members += g
        return run_to_convergence(troupe, Task.identity(k, troupe.members), source, stream, cfg)
    return _phases(groups, phase, k, cfg)


def scratch_run_plain(k: int, members: int, cfg: Config, gen: np.random.Generator) -> ScratchResult:
    troupe = Troupe(k, members, cfg)
    task = Task.identity(k, members)
    source = InputSource(k, cfg.inputs, cfg.max_run)
    stream = UniformStream(gen, uniforms_per_iteration(members - 1))
    r0 = run_to_convergence(troupe, task, source, stream, cfg)
    if not r0.converged:
        return ScratchResult(r0, None, None)
    troupe.followers[-1] = Follower(k, cfg)
    r1 = run_to_convergence(troupe, task, source, stream, cfg)
    if not r1.converged:
        return ScratchResult(r0, None, None)
    troupe.leader = Leader(k, cfg)
    r2 = run_to_convergence(troupe, task, source, stream, cfg)
    return ScratchResult(r0, r1.iterations, r2.iterations)


# ------------------------------------------------------------------ numba kernel
def _kernel_run(k: int, members: int, cfg: Config, gen: np.random.Generator):
    from learner_nodes.language_kernel import KernelRun, _Start
    start = _Start(k, members, cfg)
    kr = KernelRun(start, gen)
    kr.full_Fo, kr.full_M = kr.Fo, kr.M
    return start, kr


def _converge_with(kr, want: np.ndarray, nf: int) -> RunResult:
    """KernelRun.converge with only the first ``nf`` followers present (views of their tables)."""
    kr.Fo, kr.M = kr.full_Fo[:, :nf], kr.full_M[:, :2 + nf]
    return kr.converge(np.ascontiguousarray(want[:, :1 + nf]))


def bootstrap_run_kernel(k: int, members: int, pairs_first: int, schedule: str, cfg: Config,
                         gen: np.random.Generator) -> BootstrapResult:
    groups = join_groups(members, pairs_first, schedule)
    _, kr = _kernel_run(k, members, cfg, gen)
    want = np.array(Task.identity(k, members).actions, dtype=np.int64)
    present = [pairs_first - 1]

    def phase(g: int) -> RunResult:
        present[0] += g  # the newcomers' tables are still the fresh start tables
        return _converge_with(kr, want, present[0])
    return _phases(groups, phase, k, cfg)


def scratch_run_kernel(k: int, members: int, cfg: Config, gen: np.random.Generator) -> ScratchResult:
    start, kr = _kernel_run(k, members, cfg, gen)
    want = np.array(Task.identity(k, members).actions, dtype=np.int64)
    f = members - 1
    r0 = _converge_with(kr, want, f)
    if not r0.converged:
        return ScratchResult(r0, None, None)
    kr.full_Fo[:, f - 1] = start.Fo[:, 0]  # the last follower is swapped for a newcomer
    kr.full_M[:, 2 + f - 1] = start.M[:, 2]
    r1 = _converge_with(kr, want, f)
    if not r1.converged:
        return ScratchResult(r0, None, None)
    kr.L[...] = start.L  # now the leader is swapped
    kr.full_M[:, :2] = start.M[:, :2]
    r2 = _converge_with(kr, want, f)
    return ScratchResult(r0, r1.iterations, r2.iterations)


# ------------------------------------------------------------------ cells
def bootstrap_cell(k: int, members: int, runs: int, seed: int, cfg: Config, pairs_first: int = 2,
                   schedule: str = "one-at-a-time", impl: str = "plain", progress=None) -> list[BootstrapResult]:
    check_args(k, members, pairs_first)
    fn = bootstrap_run_kernel if impl == "numba" else bootstrap_run_plain
    out = []
    for g in bootstrap_generators(seed, members, k, runs, pairs_first):
        out.append(fn(k, members, pairs_first, schedule, cfg, g))
        if progress is not None:
            progress(1)
    return out


def scratch_cell(k: int, members: int, runs: int, seed: int, cfg: Config, impl: str = "plain",
                 progress=None) -> list[ScratchResult]:
    if members < 2 or k < 2:
        raise ValueError(f"need members >= 2 and k >= 2, got members={members} k={k}")
    fn = scratch_run_kernel if impl == "numba" else scratch_run_plain
    out = []
    for g in run_generators(seed, members, k, runs):
        out.append(fn(k, members, cfg, g))
        if progress is not None:
            progress(1)
    return out


# ------------------------------------------------------------------ summaries
def stats(values) -> dict:
    """mean/min/max/median/p90 over the converged values (None entries = not converged)."""
    its = np.array([v for v in values if v is not None], dtype=float)
    return {"runs": len(values), "converged": int(its.size), "not_converged": int(len(values) - its.size),
            "mean": float(its.mean()) if its.size else None,
            "min": int(its.min()) if its.size else None, "max": int(its.max()) if its.size else None,
            "median": float(np.median(its)) if its.size else None,
            "p90": float(np.percentile(its, 90)) if its.size else None}


def speedup(scratch, other, resamples: int = 2000, seed: int = 0) -> dict | None:
    """Ratio of means scratch / other over converged runs, with a 95 % percentile interval from
    resampling both sets of runs with replacement (a fixed resampling seed), and the ratio of
    medians.  The two sets are independent runs, so there is no per-run ratio."""
    a = np.array([v for v in scratch if v is not None], float)
    b = np.array([v for v in other if v is not None], float)
    if not a.size or not b.size:
        return None
    rng = np.random.default_rng(seed)
    ra = rng.choice(a, (resamples, a.size)).mean(axis=1)
    rb = rng.choice(b, (resamples, b.size)).mean(axis=1)
    lo, hi = np.percentile(ra / rb, [2.5, 97.5])
    return {"ratio_of_means": float(a.mean() / b.mean()), "ci95": [float(lo), float(hi)],
            "ratio_of_medians": float(np.median(a) / np.median(b))}
