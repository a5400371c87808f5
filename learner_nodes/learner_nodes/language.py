"""Yanco & Stein 1993 adaptive communication protocol: the experiment core (plain per-run loop).

No ROS here.  The step-level objects are meant to be reused by the embodied troupe nodes:

* ``Leader(k, cfg)``: per instructor input, interval estimation over (action, signal) pairs
  (``cfg.leader="joint"``, one k*k table per input) or two separate k-option tables, one for
  the action and one for the signal (``cfg.leader="separate"``).
  ``choose(input, rng) -> (action, signal)``; ``reinforce(input, action, signal, reward)``.
* ``Follower(k, cfg)``: per received signal, interval estimation over actions.
  ``choose(signal, rng) -> action``; ``reinforce(signal, action, reward)``.
* ``InputSource(k, kind, max_run)``: the instructor's inputs. ``"biased"``: uniform over the
  inputs that would not extend a series of the same input beyond ``max_run`` (default 1: never
  the previous input; for k = 2 this alternates); ``"bag"``: shuffle bag (each input once per
  k draws, order random); ``"unbiased"``: uniform over all k.  ``next(rng) -> input``.
* ``ConvergenceTracker(k, criterion, rounds, count_verification)``: consumes
  ``record(input, success)`` once per iteration; ``test_input()`` says which input the
  verification phase presents next (``None`` while learning).  See its docstring.
* ``Task``: the appropriate action of every member for every input (``Task.identity`` = all
  members do action i on input i, the paper's "synchronous" task).

Reward is task based: 1 only if every member did its appropriate action, else 0.

Random streams: run i of an experiment (size k, M members, master seed S) uses its own
``numpy.random.Generator(PCG64(SeedSequence(S, spawn_key=(M, k)).spawn(runs)[i]))``.  Each
iteration consumes exactly ``D = 3 + F`` uniforms (F followers) in a fixed order: [input,
leader action-or-pair tie, leader signal tie, follower 1 tie, ...], even when some are unused
(verification inputs, a joint leader).  ``language_batched`` consumes the same numbers in the
same way, which is why both produce identical results (checked by tests).

Iterations are counted as the paper does: an iteration is one instructor input, the troupe's
actions and the reinforcement.  See ``ConvergenceTracker`` for the convergence criterion.
"""
from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from learner_nodes.interval_estimation import DENOMINATORS, TIE_RULES, IntervalEstimator

INPUT_KINDS = ("biased", "bag", "unbiased")
CRITERIA = ("rounds", "counts")
LEADER_KINDS = ("joint", "separate")
PRIORS = {"failure": (0.0, 1.0), "untried": (0.0, 0.0), "success": (1.0, 1.0), "half": (1.0, 2.0)}
BLOCK = 1024  # rows of uniforms drawn at once per run (any value gives the same numbers)


@dataclass(frozen=True)
class Config:
    """One variant of the learner and experiment; every field is a CLI flag.

    z: z_{alpha/2} (dimensionless, default 1.0). prior: name in PRIORS, virtual (x, n) every table
    entry starts with (default "failure" = x 0, n 1; "untried" = untried entries have bound +inf).
    denominator: "wilson" (1 + z^2/n, default) or "figure3" (1 + z^2/(2n), as printed).
    ties: "random" (default), "first", "last" (Figure 3's strict ">"). leader: "joint" (default)
    or "separate". inputs: "biased" (default), "bag", "unbiased"; max_run: longest allowed series
    of one input for "biased" (default 1). criterion: "rounds" (default) or "counts"; rounds:
    how many (default 3). count_verification: add the k verification iterations to the count
    (default False). cap: iteration cap per run (default 5,000,000); runs reaching it are
    reported as not converged.
    """

    z: float = 1.0
    prior: str = "failure"
    denominator: str = "wilson"
    ties: str = "random"
    leader: str = "joint"
    inputs: str = "biased"
    max_run: int = 1
    criterion: str = "rounds"
    rounds: int = 3
    count_verification: bool = False
    cap: int = 5_000_000

    def __post_init__(self):
        checks = [("prior", PRIORS), ("denominator", DENOMINATORS), ("ties", TIE_RULES),
                  ("leader", LEADER_KINDS), ("inputs", INPUT_KINDS), ("criterion", CRITERIA)]
        for name, allowed in checks:
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {tuple(allowed)}, got {getattr(self, name)!r}")
        if not self.z > 0:
            raise ValueError(f"z must be > 0, got {self.z}")
        if self.max_run < 1 or self.rounds < 1 or self.cap < 1:
            raise ValueError("max_run, rounds and cap must be >= 1")

    def estimator(self, n_options: int) -> IntervalEstimator:
        px, pn = PRIORS[self.prior]
        return IntervalEstimator(n_options, self.z, px, pn, self.denominator, self.ties)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def uniforms_per_iteration(n_followers: int) -> int:
    """D = 3 + F uniforms consumed per iteration (see module docstring)."""
    return 3 + n_followers


def run_generators(seed: int, members: int, k: int, runs: int) -> list[np.random.Generator]:
    """One independent Generator per run, spawned from (master seed, members, size)."""
    return [run_generator(seed, members, k, i) for i in range(runs)]


def run_generator(seed: int, members: int, k: int, run: int) -> np.random.Generator:
    """Run ``run``'s Generator alone, without the ones before it: child i of
    ``SeedSequence(seed, spawn_key=(members, k)).spawn(...)`` is ``SeedSequence(seed, spawn_key=(members, k, i))``."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(members, k, run))))


class UniformStream:
    """Rows of D uniforms from one run's Generator, drawn in blocks of ``block`` rows."""

    def __init__(self, gen: np.random.Generator, d: int, block: int = BLOCK):
        self.gen, self.d, self.block = gen, d, block
        self._buf: list[list[float]] = []
        self._i = 0

    def next(self) -> list[float]:
        if self._i >= len(self._buf):
            self._buf = self.gen.random((self.block, self.d)).tolist()
            self._i = 0
        row = self._buf[self._i]
        self._i += 1
        return row


def _u(rng, count: int) -> list[float]:
    """``count`` uniforms from a Generator, a float (count 1) or a sequence of floats."""
    if isinstance(rng, np.random.Generator):
        return rng.random(count).tolist()
    if isinstance(rng, (float, int)):
        return [float(rng)] * count
    vals = list(rng)
    if len(vals) < count:
        raise ValueError(f"need {count} uniforms, got {len(vals)}")
    return vals


@dataclass(frozen=True)
class Task:
    """Appropriate actions: ``actions[input] = (leader action, follower 1 action, ...)``."""

    actions: tuple[tuple[int, ...], ...]

    @staticmethod
    def identity(k: int, members: int) -> "Task":
        return Task(tuple(tuple([i] * members) for i in range(k)))

    @property
    def k(self) -> int:
        return len(self.actions)

    @property
    def members(self) -> int:
        return len(self.actions[0])

    def changed(self, change: str = "leader", which: int | None = None) -> "Task":
        """A new task differing on one input (default the last).  "leader": the leader's
        appropriate action becomes the next action (mod k), the followers' stay (for k = 2 and
        input "straight": leader spins, follower goes straight, as in the paper's section 6.2);
        "follower": the followers' action changes instead; "all": every member's changes."""
        i = self.k - 1 if which is None else which
        acts = [list(a) for a in self.actions]
        if change == "leader":
            acts[i][0] = (acts[i][0] + 1) % self.k
        elif change == "follower":
            acts[i][1:] = [(a + 1) % self.k for a in acts[i][1:]]
        elif change == "all":
            acts[i] = [(a + 1) % self.k for a in acts[i]]
        else:
            raise ValueError(f"change must be leader|follower|all, got {change!r}")
        return Task(tuple(tuple(a) for a in acts))


class Leader:
    """The troupe leader: hears the instructor's input, acts and signals the followers.

    ``cfg.leader == "joint"``: per input one estimator over the k*k (action, signal) pairs,
    option index ``action * k + signal``.  ``"separate"``: per input an action estimator and a
    signal estimator, both reinforced with the task reward.
    """

    def __init__(self, k: int, cfg: Config):
        self.k, self.cfg = k, cfg
        if cfg.leader == "joint":
            self.tables = [cfg.estimator(k * k) for _ in range(k)]
        else:
            self.action_tables = [cfg.estimator(k) for _ in range(k)]
            self.signal_tables = [cfg.estimator(k) for _ in range(k)]

    def choose(self, inp: int, rng) -> tuple[int, int]:
        """(action, signal) for instructor input ``inp``; ``rng``: Generator or 2 uniforms."""
        u = _u(rng, 2)
        if self.cfg.leader == "joint":
            j = self.tables[inp].choose(u[0])
            return j // self.k, j % self.k
        return self.action_tables[inp].choose(u[0]), self.signal_tables[inp].choose(u[1])

    def reinforce(self, inp: int, action: int, signal: int, reward: int) -> None:
        if self.cfg.leader == "joint":
            self.tables[inp].update(action * self.k + signal, reward)
        else:
            self.action_tables[inp].update(action, reward)
            self.signal_tables[inp].update(signal, reward)

    def greedy(self, inp: int) -> list[tuple[int, int]]:
        """All (action, signal) pairs currently greedy for ``inp`` (ties included)."""
        if self.cfg.leader == "joint":
            return [(j // self.k, j % self.k) for j in self.tables[inp].greedy_set()]
        return [(a, s) for a in self.action_tables[inp].greedy_set()
                for s in self.signal_tables[inp].greedy_set()]


class Follower:
    """A follower: per received signal, one estimator over the k actions."""

    def __init__(self, k: int, cfg: Config):
        self.k = k
        self.tables = [cfg.estimator(k) for _ in range(k)]

    def choose(self, signal: int, rng) -> int:
        """Action for ``signal``; ``rng``: Generator or one uniform."""
        return self.tables[signal].choose(_u(rng, 1)[0])

    def reinforce(self, signal: int, action: int, reward: int) -> None:
        self.tables[signal].update(action, reward)


class InputSource:
    """The instructor's input function (see module docstring for the kinds).

    ``next(rng)`` uses one uniform u: biased -> the floor(u*m)-th of the m allowed inputs;
    bag -> the floor(u*m)-th of the m inputs left in the bag (refilled when empty);
    unbiased -> floor(u*k).
    """

    def __init__(self, k: int, kind: str = "biased", max_run: int = 1):
        if kind not in INPUT_KINDS:
            raise ValueError(f"inputs must be one of {INPUT_KINDS}, got {kind!r}")
        self.k, self.kind, self.max_run = k, kind, max_run
        self.prev: int | None = None
        self.run_len = 0
        self.bag = list(range(k))

    def next(self, rng) -> int:
        u = _u(rng, 1)[0]
        k = self.k
        if self.kind == "unbiased":
            i = min(int(u * k), k - 1)
        elif self.kind == "bag":
            j = min(int(u * len(self.bag)), len(self.bag) - 1)
            i = self.bag.pop(j)
            if not self.bag:
                self.bag = list(range(k))
        else:
            if self.prev is not None and self.run_len >= self.max_run and k > 1:
                j = min(int(u * (k - 1)), k - 2)
                i = j + (j >= self.prev)
            else:
                i = min(int(u * k), k - 1)
        self.run_len = self.run_len + 1 if i == self.prev else 1
        self.prev = i
        return i


class ConvergenceTracker:
    """The paper's convergence test, fed ``record(input, success)`` once per iteration.

    Learning phase, ``criterion="rounds"`` (default): a round begins after a failure (or at the
    start, or when the previous round ends) and is complete once every input has succeeded since
    it began; after ``rounds`` (3) complete rounds without a failure the tracker enters the
    verification phase.  ``criterion="counts"``: verification starts once every input has
    succeeded ``rounds`` times since the last failure.  A failure resets the learning phase.

    Verification phase: inputs 0..k-1 are presented once each, in order (``test_input()``
    returns the next one, ``None`` while learning); the learners keep learning as usual.  A
    failure goes back to learning; k successes make ``converged`` true.

    ``iterations``: all iterations recorded up to convergence, minus the k final verification
    iterations unless ``count_verification`` (failed verifications always count).
    """

    def __init__(self, k: int, criterion: str = "rounds", rounds: int = 3,
                 count_verification: bool = False):
        if criterion not in CRITERIA:
            raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
        self.k, self.criterion, self.rounds, self.count_verification = k, criterion, rounds, count_verification
        self.total = 0
        self.converged = False
        self.verify_idx: int | None = None
        self._reset()

    def _reset(self) -> None:
        self.done_rounds = 0
        self.seen = [False] * self.k
        self.counts = [0] * self.k
        self.verify_idx = None

    @property
    def verifying(self) -> bool:
        return self.verify_idx is not None

    def test_input(self) -> int | None:
        return self.verify_idx

    @property
    def iterations(self) -> int | None:
        if not self.converged:
            return None
        return self.total if self.count_verification else self.total - self.k

    def record(self, inp: int, success: bool) -> None:
        if self.converged:
            raise RuntimeError("tracker already converged")
        self.total += 1
        if not success:
            self._reset()
            return
        if self.verify_idx is not None:
            if inp != self.verify_idx:
                raise ValueError(f"verification expected input {self.verify_idx}, got {inp}")
            self.verify_idx += 1
            if self.verify_idx == self.k:
                self.converged = True
                self.verify_idx = None
            return
        if self.criterion == "rounds":
            self.seen[inp] = True
            if all(self.seen):
                self.done_rounds += 1
                self.seen = [False] * self.k
                if self.done_rounds >= self.rounds:
                    self.verify_idx = 0
        else:
            self.counts[inp] += 1
            if min(self.counts) >= self.rounds:
                self.verify_idx = 0


@dataclass
class RunResult:
    """One run: ``iterations`` to convergence (None if the cap was reached), ``executed``
    iterations, ``dialect[input] = signal`` the leader used for it in the final verification."""

    converged: bool
    iterations: int | None
    executed: int
    dialect: tuple[int, ...] | None
    trace: list[dict] | None = None


def describe_state(troupe: "Troupe") -> dict:
    """The troupe's learned tables, for diagnosis: per input the leader's greedy (action, signal)
    pairs with their (x, n, bound); per follower and signal the greedy actions with theirs."""
    k, cfg = troupe.k, troupe.cfg
    lead = []
    for i in range(k):
        if cfg.leader == "joint":
            t = troupe.leader.tables[i]
            lead.append([{"action": j // k, "signal": j % k, "x": t.x[j], "n": t.n[j], "bound": t.bounds[j]}
                         for j in t.greedy_set()])
        else:
            ta, ts = troupe.leader.action_tables[i], troupe.leader.signal_tables[i]
            lead.append({"actions": [{"action": a, "x": ta.x[a], "n": ta.n[a], "bound": ta.bounds[a]} for a in ta.greedy_set()],
                         "signals": [{"signal": s, "x": ts.x[s], "n": ts.n[s], "bound": ts.bounds[s]} for s in ts.greedy_set()]})
    fol = [[[{"action": a, "x": t.x[a], "n": t.n[a], "bound": t.bounds[a]} for a in t.greedy_set()]
            for t in f.tables] for f in troupe.followers]
    return {"leader_greedy_per_input": lead, "follower_greedy_per_signal": fol}


class Troupe:
    """A leader and F followers with the step API used by the plain loop (and by nodes)."""

    def __init__(self, k: int, members: int, cfg: Config):
        if members < 2:
            raise ValueError(f"a troupe needs at least 2 members, got {members}")
        if k < 2:
            raise ValueError(f"language size must be >= 2, got {k}")
        self.k, self.members, self.cfg = k, members, cfg
        self.leader = Leader(k, cfg)
        self.followers = [Follower(k, cfg) for _ in range(members - 1)]

    def step(self, inp: int, task: Task, row: Sequence[float]) -> dict:
        """One iteration given input and the D uniforms of this iteration; returns a record."""
        a, s = self.leader.choose(inp, row[1:3])
        fa = [f.choose(s, row[3 + j]) for j, f in enumerate(self.followers)]
        want = task.actions[inp]
        reward = int(a == want[0] and all(x == w for x, w in zip(fa, want[1:])))
        self.leader.reinforce(inp, a, s, reward)
        for f, x in zip(self.followers, fa):
            f.reinforce(s, x, reward)
        return {"input": inp, "want": list(want), "leader_action": a, "signal": s,
                "follower_actions": fa, "reward": reward}


def run_to_convergence(troupe: Troupe, task: Task, source: InputSource, stream: UniformStream,
                       cfg: Config, trace: bool = False, cap: int | None = None) -> RunResult:
    """Iterate until the tracker says converged or ``cap`` iterations were executed."""
    k = troupe.k
    tracker = ConvergenceTracker(k, cfg.criterion, cfg.rounds, cfg.count_verification)
    cap = cfg.cap if cap is None else cap
    rec: list[dict] | None = [] if trace else None
    dialect = [None] * k
    while tracker.total < cap:
        row = stream.next()
        t_in = tracker.test_input()
        inp = source.next(row[0]) if t_in is None else t_in
        phase = "verify" if t_in is not None else "learn"
        r = troupe.step(inp, task, row)
        if t_in is not None:
            dialect[inp] = r["signal"]
        tracker.record(inp, bool(r["reward"]))
        if rec is not None:
            r.update(iteration=tracker.total, phase=phase, rounds_done=tracker.done_rounds)
            rec.append(r)
        if tracker.converged:
            return RunResult(True, tracker.iterations, tracker.total, tuple(dialect), rec)
    return RunResult(False, None, tracker.total, None, rec)


def run_plain(k: int, members: int, runs: int, seed: int, cfg: Config,
              progress=None) -> list[RunResult]:
    """The plain per-run loop: ``runs`` independent runs, run i on its own generator."""
    gens = run_generators(seed, members, k, runs)
    d = uniforms_per_iteration(members - 1)
    task = Task.identity(k, members)
    out = []
    for g in gens:
        out.append(run_to_convergence(Troupe(k, members, cfg), task, InputSource(k, cfg.inputs, cfg.max_run),
                                      UniformStream(g, d), cfg))
        if progress is not None:
            progress(1)
    return out


def dialect_name(dialect: Sequence[int], k: int) -> str:
    """Readable dialect: which signal is used for (means the action of) each input."""
    if k == 2:
        sig, act = ("low", "high"), ("spin", "straight")
        return ", ".join(f"{sig[s]}={act[i]}" for i, s in sorted(enumerate(dialect), key=lambda t: t[1]))
    return " ".join(f"s{s}=a{i}" for i, s in sorted(enumerate(dialect), key=lambda t: t[1]))


def summarize(results: Sequence[RunResult], k: int, top: int = 10) -> dict:
    """Mean/min/max/median over converged runs, not-converged count, dialect counts."""
    its = np.array([r.iterations for r in results if r.converged], dtype=float)
    dialects = Counter(dialect_name(r.dialect, k) for r in results if r.converged)
    out = {
        "runs": len(results),
        "converged": int(its.size),
        "not_converged": int(len(results) - its.size),
        "mean": float(its.mean()) if its.size else None,
        "min": int(its.min()) if its.size else None,
        "max": int(its.max()) if its.size else None,
        "median": float(np.median(its)) if its.size else None,
        "p90": float(np.percentile(its, 90)) if its.size else None,
        "executed_iterations": int(sum(r.executed for r in results)),
        "distinct_dialects": len(dialects),
        "dialects": dict(dialects.most_common(top)),
        "iterations": [r.iterations for r in results],
    }
    return out


def adapt_runs(k: int, members: int, runs: int, seed: int, cfg: Config, change: str = "leader",
               which: int | None = None) -> list[dict]:
    """Converge on the identity task, change it on one input (``Task.changed``) and continue
    with the same learners, input source and random stream until converged again.  Per run:
    first-learning and relearning iterations (None if a phase hit the cap) and both dialects."""
    gens = run_generators(seed, members, k, runs)
    d = uniforms_per_iteration(members - 1)
    task0 = Task.identity(k, members)
    task1 = task0.changed(change, which)
    out = []
    for g in gens:
        troupe = Troupe(k, members, cfg)
        source = InputSource(k, cfg.inputs, cfg.max_run)
        stream = UniformStream(g, d)
        r0 = run_to_convergence(troupe, task0, source, stream, cfg)
        r1 = run_to_convergence(troupe, task1, source, stream, cfg) if r0.converged else None
        out.append({"first": r0.iterations, "relearn": None if r1 is None else r1.iterations,
                    "dialect_first": None if r0.dialect is None else dialect_name(r0.dialect, k),
                    "dialect_after": None if r1 is None or r1.dialect is None else dialect_name(r1.dialect, k),
                    "signals_changed": None if r1 is None or r1.dialect is None or r0.dialect is None
                    else int(sum(a != b for a, b in zip(r0.dialect, r1.dialect)))})
    return out
