"""Beyond Yanco & Stein 1993 (section 7): a compositional language.  No ROS here.

Actions are tuples of components, e.g. (direction, speed) with ``comps = (D, S)``; every member's
appropriate action for the instructor's input (d, s) is (d, s) (the identity task).  An utterance
is one word per component, sent as that many fields of one radio packet (``msgs_json.radio``
layout ``words``), and everything is learned per word with the paper's interval estimation:

* the leader, per component c and per value v of the input's component c, one table over the
  k_c * k_c (component action, word) pairs, option ``action * k_c + word`` (the joint leader of
  ``language.Leader``, once per component);
* each follower, per component c and per received word w of component c, one table over the k_c
  component actions.

The reward stays task based on the whole action: 1 only if every member did every component right,
else 0, and every table that took part is reinforced with it.  ``comps = (k,)`` (one component)
is exactly the flat language of ``language.py`` with k signals: same tables, same random numbers,
same results as ``language.run_plain(k, members, ...)`` (tests check this), which is how the flat
language of D x S signals is run here (``comps = (D * S,)``).

Held-out combinations (``held_out``, input indices into ``combinations(comps)``): the instructor
never presents them while the troupe learns, and the convergence test runs over the other
combinations only.  Once converged, each held-out combination is presented once, in order, with
no reinforcement: ``probes[i]`` says whether every member did the right action on that first use
("a word learned in one context ... correctly understood in a novel utterance").

Random streams: per iteration D = 2 + C + F*C uniforms, [input, leader's tie for component 0..C-1,
one unused, follower f's tie for component c at 2 + C + f*C + c]; for C = 1 this is ``language``'s
[input, leader pair, leader signal (unused by the joint leader), followers].  A probe consumes one
such row.  Run i uses ``compose_generators(seed, members, comps, held_out, runs)[i]``, spawn key
(members, *comps) without held-out combinations (= ``language.run_generators`` for C = 1), else
(members, *comps, 0, number held out).

Two implementations with equal results run for run (tests): the plain loop (``impl="plain"``) and
a numba kernel (``impl="numba"``) on uniforms pre-drawn from the same Generator; the kernel pads
every component's tables to the largest component (padded options have bound -1, never chosen).
The compositional leader is always joint per component (``cfg.leader == "separate"`` is refused).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from learner_nodes.interval_estimation import pick_max, upper_bound
from learner_nodes.language import (PRIORS, Config, ConvergenceTracker, InputSource, UniformStream)
from learner_nodes import language_kernel as lk


def combinations(comps: Sequence[int]) -> list[tuple[int, ...]]:
    """Every action (= input) in index order: ``itertools.product`` of the components' ranges."""
    return list(itertools.product(*[range(c) for c in comps]))


def check(comps: Sequence[int], members: int, cfg: Config, held_out: Sequence[int] = ()) -> None:
    if not comps or min(comps) < 1 or max(comps) < 2:
        raise ValueError(f"need components of size >= 1, at least one >= 2, got {tuple(comps)}")
    if members < 2:
        raise ValueError(f"a troupe needs at least 2 members, got {members}")
    if cfg.leader != "joint":
        raise ValueError("the compositional language has a joint leader per component; --leader separate is not supported")
    n = int(np.prod(comps))
    if len(set(held_out)) != len(held_out) or any(not 0 <= h < n for h in held_out):
        raise ValueError(f"held-out inputs must be distinct indices in 0..{n - 1}, got {list(held_out)}")
    if n - len(held_out) < 2:
        raise ValueError("at least two combinations must be left for learning")


def diagonal_holdout(comps: Sequence[int], count: int) -> list[tuple[int, ...]]:
    """``count`` combinations along the wrapped diagonal (i mod k_0, i mod k_1, ...), i = 0, 1, ...
    (skipping repeats; then shifted diagonals), so that held-out combinations share no component value while they can;
    refused if some component value would then never be heard during learning."""
    out: list[tuple[int, ...]] = []
    total = int(np.prod(comps))
    for i in range(total * total):  # diagonal i, then shifted by one per component every ``total`` steps
        if len(out) == count:
            break
        c = tuple((i + (i // total) * ci) % k for ci, k in enumerate(comps))
        if c not in out:
            out.append(c)
    if len(out) < count:
        raise ValueError(f"cannot hold out {count} of {total} combinations")
    train = [c for c in combinations(comps) if c not in out]
    for ci, k in enumerate(comps):
        missing = sorted(set(range(k)) - {c[ci] for c in train})
        if missing:
            raise ValueError(f"holding out {count} combinations leaves value(s) {missing} of component {ci} unheard")
    return out


def flat_index(combo: Sequence[int], comps: Sequence[int]) -> int:
    """Index of ``combo`` in ``combinations(comps)`` (= its input index in the flat language)."""
    return int(np.ravel_multi_index(tuple(combo), tuple(comps)))


def table_entries(comps: Sequence[int], members: int, cues: int = 1) -> dict:
    """Learned (x, n) entries: leader sum_c k_c * k_c^2, each follower sum_c k_c * k_c (times the
    number of cue values when the followers see a cue of their own)."""
    lead = sum(k * k * k for k in comps)
    fol = sum(k * k for k in comps) * cues
    return {"leader": lead, "per_follower": fol, "total": lead + (members - 1) * fol}


def uniforms_per_iteration(n_comps: int, n_followers: int) -> int:
    return 2 + n_comps + n_followers * n_comps


def compose_generators(seed: int, members: int, comps: Sequence[int], held_out: Sequence[int],
                       runs: int) -> list[np.random.Generator]:
    key = (members, *comps) if not held_out else (members, *comps, 0, len(held_out))
    ss = np.random.SeedSequence(seed, spawn_key=key)
    return [np.random.Generator(np.random.PCG64(c)) for c in ss.spawn(runs)]


@dataclass
class ComposeResult:
    """One run: ``iterations`` to convergence on the learned combinations (None at the cap),
    ``executed`` learning iterations, ``probes``: first-use success per held-out combination."""

    converged: bool
    iterations: int | None
    executed: int
    probes: tuple[bool, ...] | None


# ------------------------------------------------------------------ plain reference loop
class ComposeLeader:
    def __init__(self, comps: Sequence[int], cfg: Config):
        self.comps = tuple(comps)
        self.tables = [[cfg.estimator(k * k) for _ in range(k)] for k in self.comps]

    def choose(self, combo, us) -> tuple[list[int], list[int]]:
        """(actions, words) for the input ``combo``; ``us``: one uniform per component."""
        js = [self.tables[c][v].choose(us[c]) for c, v in enumerate(combo)]
        return [j // k for j, k in zip(js, self.comps)], [j % k for j, k in zip(js, self.comps)]

    def reinforce(self, combo, actions, words, reward: int) -> None:
        for c, (v, a, w) in enumerate(zip(combo, actions, words)):
            self.tables[c][v].update(a * self.comps[c] + w, reward)


class ComposeFollower:
    """Per component, one table per received word, or with its own cue (``cues`` > 1 values) one per
    (word, cue value), row ``word * cues + cue``."""

    def __init__(self, comps: Sequence[int], cfg: Config, cues: int = 1):
        self.m = cues
        self.tables = [[cfg.estimator(k) for _ in range(k * cues)] for k in comps]

    def choose(self, words, us, cue: int = 0) -> list[int]:
        return [self.tables[c][w * self.m + cue].choose(us[c]) for c, w in enumerate(words)]

    def reinforce(self, words, actions, reward: int, cue: int = 0) -> None:
        for c, (w, a) in enumerate(zip(words, actions)):
            self.tables[c][w * self.m + cue].update(a, reward)


class ComposeTroupe:
    def __init__(self, comps: Sequence[int], members: int, cfg: Config, cues: int = 1):
        self.comps, self.C, self.F = tuple(comps), len(comps), members - 1
        self.leader = ComposeLeader(comps, cfg)
        self.followers = [ComposeFollower(comps, cfg, cues) for _ in range(members - 1)]

    def step(self, combo, row: Sequence[float], learn: bool = True, cue: int = 0) -> bool:
        """One utterance for ``combo`` with this iteration's uniforms; reinforced if ``learn``.
        ``cue``: what the followers see of the input themselves (0 without a cue)."""
        C = self.C
        acts, words = self.leader.choose(combo, row[1:1 + C])
        fas = [f.choose(words, row[2 + C + j * C: 2 + C + (j + 1) * C], cue) for j, f in enumerate(self.followers)]
        ok = list(combo) == acts and all(list(combo) == fa for fa in fas)
        if learn:
            self.leader.reinforce(combo, acts, words, int(ok))
            for f, fa in zip(self.followers, fas):
                f.reinforce(words, fa, int(ok), cue)
        return ok


def n_cues(cues: Sequence[int] | None) -> int:
    """How many cue values ``cues`` (one per combination index, or None) has."""
    return 1 if cues is None else max(cues) + 1


def compose_run_plain(comps: Sequence[int], members: int, cfg: Config, gen: np.random.Generator,
                      held_out: Sequence[int] = (), cues: Sequence[int] | None = None) -> ComposeResult:
    allc = combinations(comps)
    train = [i for i in range(len(allc)) if i not in set(held_out)]
    cue = [0] * len(allc) if cues is None else list(cues)
    troupe = ComposeTroupe(comps, members, cfg, n_cues(cues))
    source = InputSource(len(train), cfg.inputs, cfg.max_run)
    tracker = ConvergenceTracker(len(train), cfg.criterion, cfg.rounds, cfg.count_verification)
    stream = UniformStream(gen, uniforms_per_iteration(len(comps), members - 1))
    while not tracker.converged:
        if tracker.total >= cfg.cap:
            return ComposeResult(False, None, tracker.total, None)
        row = stream.next()
        t_in = tracker.test_input()
        inp = source.next(row[0]) if t_in is None else t_in
        tracker.record(inp, troupe.step(allc[train[inp]], row, cue=cue[train[inp]]))
    probes = tuple(troupe.step(allc[h], stream.next(), learn=False, cue=cue[h]) for h in held_out)
    return ComposeResult(True, tracker.iterations, tracker.total, probes)


# ------------------------------------------------------------------ numba kernel
if lk.numba is not None:
    from numba import njit

    from learner_nodes.language_kernel import (P_CAP, P_COUNTS, P_INPUTS, P_MAXRUN, P_ROUNDS, P_TIES,
                                               P_WILSON, S_BAGN, S_CONV, S_DONE, S_PREV, S_RUNLEN, S_TOTAL,
                                               S_VIDX, T_BAG, T_COUNTS, T_SEEN, _pick, _upd)

    @njit(cache=True, inline="always")
    def _input(u0, k, st, bag, inputs, max_run):
        """``language.InputSource.next`` (as in ``language_kernel._advance``, where it stays inline)."""
        prev = st[S_PREV]
        if inputs == 2:
            inp = min(int(u0 * k), k - 1)
        elif inputs == 1:
            cnt = st[S_BAGN]
            j = min(int(u0 * cnt), cnt - 1)
            seenj = -1
            inp = -1
            for i in range(k):
                if bag[i]:
                    seenj += 1
                    if seenj == j:
                        inp = i
                        break
            bag[inp] = 0
            st[S_BAGN] = cnt - 1
            if cnt == 1:
                for i in range(k):
                    bag[i] = 1
                st[S_BAGN] = k
        elif prev >= 0 and st[S_RUNLEN] >= max_run and k > 1:
            j = min(int(u0 * (k - 1)), k - 2)
            inp = j + (1 if j >= prev else 0)
        else:
            inp = min(int(u0 * k), k - 1)
        st[S_RUNLEN] = st[S_RUNLEN] + 1 if inp == prev else 1
        st[S_PREV] = inp
        return inp

    @njit(cache=True, inline="always")
    def _record(ok, vidx, inp, st, seen, counts, counts_criterion, rounds):
        """``language.ConvergenceTracker.record``; True when the troupe just converged."""
        k = seen.shape[0]
        st[S_TOTAL] += 1
        if not ok:
            st[S_DONE] = 0
            st[S_VIDX] = -1
            seen[:] = 0
            counts[:] = 0
        elif vidx >= 0:
            st[S_VIDX] = vidx + 1
            if vidx + 1 == k:
                st[S_CONV] = 1
                st[S_VIDX] = -1
                return True
        elif counts_criterion:
            counts[inp] += 1
            if counts.min() >= rounds:
                st[S_VIDX] = 0
        else:
            seen[inp] = 1
            if seen.min() == 1:
                st[S_DONE] += 1
                seen[:] = 0
                if st[S_DONE] >= rounds:
                    st[S_VIDX] = 0
        return False

    @njit(cache=True)
    def _advance_compose(U, row, want, cue, m, kmax, st, tr, L, Fo, M, z, par):
        """Iterate one run from buffer row ``row`` until converged, at the cap or out of rows.
        ``want[input] = combination``; tables padded to ``kmax``: leader ``L[:, c]`` rows of
        kmax*kmax (action * kmax + word), follower ``Fo[:, f, c]`` rows of kmax, row
        ``word * m + cue[input]``; ``M``: rows' maxima for table c (leader) and C + f*C + c
        (followers); ``st[7:7+C]`` the leader's picks, ``st[7+C:]`` the followers' actions."""
        wilson, ties, inputs, max_run = par[P_WILSON], par[P_TIES], par[P_INPUTS], par[P_MAXRUN]
        counts_criterion, rounds, cap = par[P_COUNTS], par[P_ROUNDS], par[P_CAP]
        LX, LN, LB = L[0], L[1], L[2]
        FX, FN, FB = Fo[0], Fo[1], Fo[2]
        seen, counts, bag = tr[T_SEEN], tr[T_COUNTS], tr[T_BAG]
        n, C, F = seen.shape[0], want.shape[1], FX.shape[0]
        while st[S_TOTAL] < cap and row < U.shape[0]:
            u = U[row]
            row += 1
            vidx = st[S_VIDX]
            inp = vidx if vidx >= 0 else _input(u[0], n, st, bag, inputs, max_run)
            ok = True
            for c in range(C):  # everybody chooses before anybody is reinforced
                d = want[inp, c]
                j = _pick(LB[c, d], u[1 + c], ties, M[0, c, d], int(M[1, c, d]))
                st[7 + c] = j
                w = (j % kmax) * m + cue[inp]
                if j // kmax != d:
                    ok = False
                for f in range(F):
                    t = C + f * C + c
                    fa = _pick(FB[f, c, w], u[2 + C + f * C + c], ties, M[0, t, w], int(M[1, t, w]))
                    st[7 + C + f * C + c] = fa
                    if fa != d:
                        ok = False
            rew = 1.0 if ok else 0.0
            for c in range(C):
                j = st[7 + c]
                _upd(LX[c], LN[c], LB[c], want[inp, c], j, rew, z, wilson, M, c)
                for f in range(F):
                    _upd(FX[f, c], FN[f, c], FB[f, c], (j % kmax) * m + cue[inp], st[7 + C + f * C + c], rew, z,
                         wilson, M, C + f * C + c)
            if _record(ok, vidx, inp, st, seen, counts, counts_criterion, rounds):
                return row
        return row


def _params(cfg: Config) -> np.ndarray:
    """``language_kernel``'s parameter vector for ``cfg``."""
    p = np.zeros(8, np.int64)
    p[lk.P_WILSON], p[lk.P_TIES], p[lk.P_INPUTS] = cfg.denominator == "wilson", lk.TIES[cfg.ties], lk.INPUTS[cfg.inputs]
    p[lk.P_MAXRUN], p[lk.P_COUNTS], p[lk.P_ROUNDS], p[lk.P_CAP] = cfg.max_run, cfg.criterion == "counts", cfg.rounds, cfg.cap
    return p


class ComposeKernelRun:
    """One run's padded tables and state, advanced by ``_advance_compose``."""

    def __init__(self, comps: Sequence[int], members: int, cfg: Config, gen: np.random.Generator,
                 held_out: Sequence[int] = (), cues: Sequence[int] | None = None):
        if lk.numba is None:
            raise RuntimeError("the compose kernel needs numba (pip install numba)")
        self.comps, self.cfg, self.gen = tuple(comps), cfg, gen
        C, F, km = len(comps), members - 1, max(comps)
        self.kmax = km
        allc = combinations(comps)
        self.held_out = list(held_out)
        train = [i for i in range(len(allc)) if i not in set(held_out)]
        self.want = np.array([allc[i] for i in train], np.int64)
        self.cue = np.zeros(len(allc), np.int64) if cues is None else np.array(cues, np.int64)
        self.cue_train, self.m = np.ascontiguousarray(self.cue[train]), n_cues(cues)
        m = self.m
        px, pn = PRIORS[cfg.prior]
        b0 = upper_bound(px, pn, cfg.z, cfg.denominator)
        self.L = np.empty((3, C, km, km * km))
        self.Fo = np.empty((3, F, C, km * m, km))
        self.L[0], self.L[1], self.L[2] = 0.0, 1.0, -1.0  # padding: never chosen
        self.Fo[0], self.Fo[1], self.Fo[2] = 0.0, 1.0, -1.0
        self.M = np.empty((2, C + F * C, km * m))
        self.M[0] = b0
        for c, k in enumerate(comps):
            real = (np.arange(km) < k)[:, None] & (np.arange(km) < k)[None, :]
            for tab, v in ((0, px), (1, pn), (2, b0)):
                self.L[tab, c, :k][:, real.ravel()] = v
                self.Fo[tab, :, c, :k * m, :k] = v
            self.M[1, c] = k * k
            self.M[1, C + np.arange(F) * C + c] = k
        self.st = np.zeros(7 + C + F * C, np.int64)
        self.st[lk.S_PREV], self.st[lk.S_VIDX], self.st[lk.S_BAGN] = -1, -1, len(self.want)
        self.tr = np.zeros((4, len(self.want)), np.int64)
        self.tr[lk.T_BAG] = 1
        self.par, self.z = _params(cfg), float(cfg.z)
        self.D = uniforms_per_iteration(C, F)
        self.U, self.row, self.rows = np.zeros((0, self.D)), 0, lk.FIRST_ROWS

    def _refill(self) -> None:
        if self.row >= self.U.shape[0]:
            self.U = self.gen.random((self.rows, self.D))
            self.row = 0
            self.rows = min(2 * self.rows, lk.MAX_ROWS)

    def run(self) -> ComposeResult:
        st = self.st
        while not st[lk.S_CONV] and st[lk.S_TOTAL] < self.cfg.cap:
            self._refill()
            self.row = _advance_compose(self.U, self.row, self.want, self.cue_train, self.m, self.kmax, st, self.tr,
                                        self.L, self.Fo, self.M, self.z, self.par)
        total = int(st[lk.S_TOTAL])
        if not st[lk.S_CONV]:
            return ComposeResult(False, None, total, None)
        its = total if self.cfg.count_verification else total - len(self.want)
        return ComposeResult(True, its, total, tuple(self._probe(h) for h in self.held_out))

    def _probe(self, h: int) -> bool:
        """The plain loop's ``ComposeTroupe.step(..., learn=False)`` on the kernel's tables."""
        self._refill()
        u = self.U[self.row].tolist()
        self.row += 1
        combo = combinations(self.comps)[h]
        C, km, ties = len(self.comps), self.kmax, self.cfg.ties
        ok = True
        for c, d in enumerate(combo):
            j = pick_max(self.L[2, c, d].tolist(), u[1 + c], ties)
            w = (j % km) * self.m + int(self.cue[h])
            ok &= j // km == d
            for f in range(self.Fo.shape[1]):
                ok &= pick_max(self.Fo[2, f, c, w].tolist(), u[2 + C + f * C + c], ties) == d
        return bool(ok)


def compose_cell(comps: Sequence[int], members: int, runs: int, seed: int, cfg: Config,
                 held_out: Sequence[int] = (), impl: str = "plain", progress=None,
                 cues: Sequence[int] | None = None) -> list[ComposeResult]:
    """``runs`` runs; ``cues``: the followers' own cue, one value per combination index (None: no cue)."""
    check(comps, members, cfg, held_out)
    if cues is not None and (len(cues) != int(np.prod(comps)) or min(cues) < 0):
        raise ValueError(f"need one cue value >= 0 per combination ({int(np.prod(comps))}), got {list(cues)}")
    out = []
    for g in compose_generators(seed, members, comps, held_out, runs):
        if impl == "numba":
            out.append(ComposeKernelRun(comps, members, cfg, g, held_out, cues).run())
        else:
            out.append(compose_run_plain(comps, members, cfg, g, held_out, cues))
        if progress is not None:
            progress(1)
    return out


def warm_up() -> None:
    """Compile the compositional kernel (or load it from numba's cache) outside any timing, as
    :func:`learner_nodes.language_kernel.warm_up` does for the flat one."""
    if lk.numba is not None:
        compose_cell((2, 2), 2, 1, 0, Config(cap=50), (), "numba")
