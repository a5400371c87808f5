"""Compiled (numba ``njit``) implementation of the language experiment.

Same algorithm as ``language.run_plain`` (the reference), transcribed over plain arrays so the
inner loop (``_advance``) holds no Python objects; the tie rule, input functions, bounds (same
operation order as ``interval_estimation.upper_bound``) and convergence tracker are the plain
loop's.  Run i consumes the uniforms of its own Generator (``language.run_generators``) in the
plain loop's order, D = 3 + F per iteration, so results are equal run for run (tests check this
for every variant flag; the kernel supports all of them):

* ``run_kernel`` (table, sweep) runs a whole cell in one call, ``_cell``: it rebuilds each run's
  generator inside the kernel, numpy's SeedSequence pool mixing and PCG64 (XSL-RR, 128-bit LCG)
  with ``random()``'s double conversion, checked against numpy (tests, and at run time for each
  cell's run 0's entropy pool);
* ``adapt_kernel`` (adapt) keeps a run's state in ``KernelRun`` between the two tasks and feeds
  ``_advance`` uniforms pre-drawn in Python from the numpy Generator itself.

``available()`` says whether numba imports; without it callers fall back to ``language_batched``
(or the plain loop for adapt) and say so.  The kernels are compiled on first use and cached on
disk (``cache=True``); ``warm_up()`` compiles or loads them, so benchmarks do not time compiling.
"""
from __future__ import annotations

import numpy as np

from learner_nodes.interval_estimation import upper_bound
from learner_nodes.language import (PRIORS, Config, RunResult, Task, dialect_name, run_generators,
                                    uniforms_per_iteration)

try:  # numba is a dependency, but the experiment must still run where it cannot be installed
    import numba
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

TIES = {"random": 0, "first": 1, "last": 2}
INPUTS = {"biased": 0, "bag": 1, "unbiased": 2}
MAX_ROWS = 1 << 16  # largest buffer of pre-drawn uniform rows per KernelRun kernel call

# numpy's SeedSequence (pool size 4) and PCG64 constants, for the in-kernel generators (see _cell)
U64 = np.uint64
M32 = U64(0xFFFFFFFF)
INIT_A, MULT_A, INIT_B, MULT_B = U64(0x43b0d7e5), U64(0x931e8875), U64(0x8b51f9dd), U64(0x58f38ded)
MIX_MULT_L, MIX_MULT_R, XSHIFT = U64(0xca01f9dd), U64(0x4973f715), U64(16)
PCG_MUL_HI, PCG_MUL_LO = U64(0x2360ED051FC65DA4), U64(0x4385DF649FCCF645)
S32, S58, S63, S11, ONE = U64(32), U64(58), U64(63), U64(11), U64(1)
TRACK = 16  # rows with more options keep their maximum up to date instead of scanning for it
CELL_ROWS = 64  # uniform rows generated per _advance call inside _cell
FIRST_ROWS = 256  # KernelRun: rows drawn for its first kernel call (doubling up to MAX_ROWS)
# per-run int64 state vector ``st`` (then the F follower choices of the current iteration)
S_PREV, S_RUNLEN, S_TOTAL, S_DONE, S_VIDX, S_CONV, S_BAGN = range(7)
# per-run int64 rows ``tr[row, input]``
T_SEEN, T_COUNTS, T_DIALECT, T_BAG = range(4)
# parameter vector ``par``
P_WILSON, P_TIES, P_SEPARATE, P_INPUTS, P_MAXRUN, P_COUNTS, P_ROUNDS, P_CAP = range(8)


def available() -> bool:
    return numba is not None


def unavailable() -> str | None:
    """Why the kernel cannot run here (None: it can).  It supports every ``Config`` field, so
    only a missing numba makes callers fall back."""
    return None if available() else "numba is not installed"


if numba is not None:
    @numba.njit(cache=True, inline="always")
    def _pick(b, u, ties, mx, m):
        """``interval_estimation.pick_max`` over one row of bounds; for rows longer than TRACK
        its maximum ``mx`` and number of maxima ``m`` are known (kept up to date by ``_upd``)."""
        n = b.shape[0]
        if n <= TRACK:  # short row: one pass finds the maximum, where it first occurs, how often
            mx = b[0]
            m = 1
            first = 0
            for i in range(1, n):
                v = b[i]
                if v > mx:
                    mx = v
                    m = 1
                    first = i
                elif v == mx:
                    m += 1
            if m == 1:
                return first
        if ties == 2 and m > 1:  # the last maximum
            for i in range(n - 1, -1, -1):
                if b[i] == mx:
                    return i
        j = 0
        if ties == 0 and m > 1:
            j = int(u * m)
            if j > m - 1:
                j = m - 1
        seen = -1
        for i in range(n):
            if b[i] == mx:
                seen += 1
                if seen == j:
                    return i
        return -1

    @numba.njit(cache=True, inline="always")
    def _bound(x, n, z, wilson):
        z2 = z * z
        p = x / n
        num = p + z2 / (2.0 * n) + (z / np.sqrt(n)) * np.sqrt(p * (1.0 - p) + z2 / (4.0 * n))
        if wilson:
            den = 1.0 + z2 / n
        else:
            den = 1.0 + z2 / (2.0 * n)
        return num / den

    @numba.njit(cache=True, inline="always")
    def _upd(X, N, B, i, j, rew, z, wilson, M, t):
        """Figure 3's update of option j of row i, its new bound, and (rows longer than TRACK)
        the row's maximum ``M[0, t, i]`` and number of maxima ``M[1, t, i]`` (t: which table)."""
        old = B[i, j]
        X[i, j] += rew
        N[i, j] += 1.0
        v = _bound(X[i, j], N[i, j], z, wilson)
        B[i, j] = v
        if B.shape[1] <= TRACK:  # short rows are scanned by _pick instead
            return
        mx = M[0, t, i]
        if v > mx:
            M[0, t, i] = v
            M[1, t, i] = 1.0
        elif v == mx:
            if old != mx:
                M[1, t, i] += 1.0
        elif old == mx:
            if M[1, t, i] > 1.0:
                M[1, t, i] -= 1.0
            else:  # the only maximum went down: find the new one
                b = B[i]
                mx = b[0]
                m = 1.0
                for jj in range(1, b.shape[0]):
                    w = b[jj]
                    if w > mx:
                        mx = w
                        m = 1.0
                    elif w == mx:
                        m += 1.0
                M[0, t, i] = mx
                M[1, t, i] = m

    @numba.njit(cache=True)
    def _advance(U, row, want, st, tr, L, Fo, M, z, par):
        """Iterate one run from buffer row ``row`` until converged, at the cap or out of rows;
        returns the next unused row.  State (``st``, ``tr``, tables ``L``, ``Fo``: x, n, bound
        stacked on the first axis; ``M``: each row's maximum bound and number of maxima, for the
        leader's tables 0, 1 and follower f's table 2 + f) is updated in place."""
        wilson, ties, separate, inputs = par[P_WILSON], par[P_TIES], par[P_SEPARATE], par[P_INPUTS]
        max_run, counts_criterion, rounds, cap = par[P_MAXRUN], par[P_COUNTS], par[P_ROUNDS], par[P_CAP]
        LX, LN, LB = L[0], L[1], L[2]
        FX, FN, FB = Fo[0], Fo[1], Fo[2]
        seen, counts, dialect, bag = tr[T_SEEN], tr[T_COUNTS], tr[T_DIALECT], tr[T_BAG]
        fas = st[7:]
        k = seen.shape[0]
        F = FX.shape[0]
        nrows = U.shape[0]
        while st[S_TOTAL] < cap and row < nrows:
            u = U[row]
            row += 1
            vidx = st[S_VIDX]
            # --- input: the verification input, else the instructor's (InputSource.next)
            if vidx >= 0:
                inp = vidx
            else:
                u0 = u[0]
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
                else:
                    if prev >= 0 and st[S_RUNLEN] >= max_run and k > 1:
                        j = min(int(u0 * (k - 1)), k - 2)
                        inp = j + (1 if j >= prev else 0)
                    else:
                        inp = min(int(u0 * k), k - 1)
                if inp == prev:
                    st[S_RUNLEN] += 1
                else:
                    st[S_RUNLEN] = 1
                st[S_PREV] = inp
            # --- leader, followers, reward
            if separate:
                a = _pick(LB[0, inp], u[1], ties, M[0, 0, inp], int(M[1, 0, inp]))
                s = _pick(LB[1, inp], u[2], ties, M[0, 1, inp], int(M[1, 1, inp]))
                jl = 0
            else:
                jl = _pick(LB[0, inp], u[1], ties, M[0, 0, inp], int(M[1, 0, inp]))
                a = jl // k
                s = jl % k
            ok = a == want[inp, 0]
            for f in range(F):  # every follower chooses before anyone is reinforced
                fa = _pick(FB[f, s], u[3 + f], ties, M[0, 2 + f, s], int(M[1, 2 + f, s]))
                if fa != want[inp, 1 + f]:
                    ok = False
                fas[f] = fa
            rew = 1.0 if ok else 0.0
            if separate:
                _upd(LX[0], LN[0], LB[0], inp, a, rew, z, wilson, M, 0)
                _upd(LX[1], LN[1], LB[1], inp, s, rew, z, wilson, M, 1)
            else:
                _upd(LX[0], LN[0], LB[0], inp, jl, rew, z, wilson, M, 0)
            for f in range(F):
                _upd(FX[f], FN[f], FB[f], s, fas[f], rew, z, wilson, M, 2 + f)
            if vidx >= 0:
                dialect[inp] = s
            # --- convergence tracker (ConvergenceTracker.record)
            st[S_TOTAL] += 1
            if not ok:
                st[S_DONE] = 0
                st[S_VIDX] = -1
                for i in range(k):
                    seen[i] = 0
                    counts[i] = 0
            elif vidx >= 0:
                st[S_VIDX] = vidx + 1
                if vidx + 1 == k:
                    st[S_CONV] = 1
                    st[S_VIDX] = -1
                    return row
            elif counts_criterion:
                counts[inp] += 1
                mn = counts[0]
                for i in range(1, k):
                    if counts[i] < mn:
                        mn = counts[i]
                if mn >= rounds:
                    st[S_VIDX] = 0
            else:
                seen[inp] = 1
                full = True
                for i in range(k):
                    if seen[i] == 0:
                        full = False
                        break
                if full:
                    st[S_DONE] += 1
                    for i in range(k):
                        seen[i] = 0
                    if st[S_DONE] >= rounds:
                        st[S_VIDX] = 0
        return row


    @numba.njit(cache=True)
    def _hashmix(value, hc):
        value = (value ^ hc[0]) & M32
        hc[0] = (hc[0] * MULT_A) & M32
        value = (value * hc[0]) & M32
        value ^= value >> XSHIFT
        return value

    @numba.njit(cache=True)
    def _mix(x, y):
        r = (MIX_MULT_L * x - MIX_MULT_R * y) & M32
        r ^= r >> XSHIFT
        return r

    @numba.njit(cache=True)
    def seed_pool(entropy):
        """numpy SeedSequence pool (pool_size 4) of an assembled entropy array (uint64 holding uint32 words)."""
        pool = np.zeros(4, np.uint64)
        hc = np.empty(1, np.uint64)
        hc[0] = INIT_A
        n = entropy.shape[0]
        for i in range(4):
            pool[i] = _hashmix(entropy[i] if i < n else U64(0), hc)
        for s in range(4):
            for d in range(4):
                if s != d:
                    pool[d] = _mix(pool[d], _hashmix(pool[s], hc))
        for s in range(4, n):
            for d in range(4):
                pool[d] = _mix(pool[d], _hashmix(entropy[s], hc))
        return pool

    @numba.njit(cache=True)
    def state4(pool):
        """SeedSequence.generate_state(4, uint64)."""
        hc = INIT_B
        w = np.zeros(8, np.uint64)
        for i in range(8):
            v = (pool[i % 4] ^ hc) & M32
            hc = (hc * MULT_B) & M32
            v = (v * hc) & M32
            v ^= v >> XSHIFT
            w[i] = v
        out = np.zeros(4, np.uint64)
        for j in range(4):
            out[j] = w[2 * j] | (w[2 * j + 1] << S32)
        return out

    @numba.njit(cache=True)
    def _mulhi(a, b):
        a0, a1, b0, b1 = a & M32, a >> S32, b & M32, b >> S32
        p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
        mid = (p00 >> S32) + (p01 & M32) + (p10 & M32)
        return p11 + (p01 >> S32) + (p10 >> S32) + (mid >> S32)

    @numba.njit(cache=True)
    def _step(rng):
        # state = state * MUL + inc (mod 2^128); rng = [state_hi, state_lo, inc_hi, inc_lo]
        shi, slo = rng[0], rng[1]
        lo = slo * PCG_MUL_LO
        hi = _mulhi(slo, PCG_MUL_LO) + shi * PCG_MUL_LO + slo * PCG_MUL_HI
        nlo = lo + rng[3]
        carry = U64(1) if nlo < lo else U64(0)
        rng[0] = hi + rng[2] + carry
        rng[1] = nlo

    @numba.njit(cache=True)
    def pcg_seed(s4):
        rng = np.zeros(4, np.uint64)
        # inc = (initseq << 1) | 1, initseq = (s4[2] hi, s4[3] lo)
        rng[2] = (s4[2] << ONE) | (s4[3] >> S63)
        rng[3] = (s4[3] << ONE) | ONE
        _step(rng)
        lo = rng[1] + s4[1]
        carry = U64(1) if lo < rng[1] else U64(0)
        rng[0] = rng[0] + s4[0] + carry
        rng[1] = lo
        _step(rng)
        return rng

    @numba.njit(cache=True)
    def next_double(rng):
        _step(rng)
        hi, lo = rng[0], rng[1]
        v = hi ^ lo
        rot = hi >> S58
        r = (v >> rot) | (v << ((U64(64) - rot) & S63))
        return float(r >> S11) * (1.0 / 9007199254740992.0)

    @numba.njit(cache=True)
    def _cell(entropy, want, L0, Fo0, M0, st0, tr0, z, par, D, conv, total, dialect):
        """Every run of a cell in one call.  Run r's generator is rebuilt here exactly as
        ``language.run_generators`` builds it (SeedSequence entropy = ``entropy`` with its last
        word set to r, then PCG64), and fills rows of D uniforms in the plain loop's order."""
        U = np.empty((CELL_ROWS, D))
        e = entropy.copy()
        for r in range(conv.shape[0]):
            e[e.shape[0] - 1] = U64(r)
            rng = pcg_seed(state4(seed_pool(e)))
            L, Fo, M, st, tr = L0.copy(), Fo0.copy(), M0.copy(), st0.copy(), tr0.copy()
            row = CELL_ROWS
            while st[S_CONV] == 0 and st[S_TOTAL] < par[P_CAP]:
                if row >= CELL_ROWS:
                    for i in range(CELL_ROWS):
                        for j in range(D):
                            U[i, j] = next_double(rng)
                    row = 0
                row = _advance(U, row, want, st, tr, L, Fo, M, z, par)
            conv[r] = st[S_CONV]
            total[r] = st[S_TOTAL]
            dialect[r] = tr[T_DIALECT]


class _Start:
    """Initial state and parameters of every run of one (size, troupe, variant) cell."""

    def __init__(self, k: int, members: int, cfg: Config):
        if numba is None:
            raise RuntimeError("the language kernel needs numba (pip install numba)")
        self.k, self.cfg, self.D = k, cfg, uniforms_per_iteration(members - 1)
        px, pn = PRIORS[cfg.prior]
        b0 = upper_bound(px, pn, cfg.z, cfg.denominator)
        nl = k if cfg.leader == "separate" else k * k
        self.L = np.empty((3, 2, k, nl))
        self.Fo = np.empty((3, members - 1, k, k))
        for a in (self.L, self.Fo):
            a[0], a[1], a[2] = px, pn, b0
        self.M = np.empty((2, 2 + members - 1, k))  # every row: maximum b0, all options tied
        self.M[0] = b0
        self.M[1, :2], self.M[1, 2:] = nl, k
        self.st = np.zeros(7 + members - 1, np.int64)
        self.st[S_PREV] = -1
        self.st[S_BAGN] = k
        self.st[S_VIDX] = -1  # a fresh tracker: learning
        self.tr = np.zeros((4, k), np.int64)
        self.tr[T_DIALECT] = -1
        self.tr[T_BAG] = 1
        self.z = float(cfg.z)
        self.par = np.array([cfg.denominator == "wilson", TIES[cfg.ties], cfg.leader == "separate",
                             INPUTS[cfg.inputs], cfg.max_run, cfg.criterion == "counts", cfg.rounds, cfg.cap],
                            np.int64)


class KernelRun:
    """One run's learners, input source and uniform stream as arrays, advanced by the kernel.

    ``converge(want)`` plays ``language.run_to_convergence`` (a fresh tracker, the same learners,
    source and stream), so ``adapt`` can continue a run on a changed task; ``want`` is
    ``np.array(task.actions)``."""

    def __init__(self, start: _Start, gen: np.random.Generator):
        self.s, self.gen = start, gen
        self.L, self.Fo, self.M = start.L.copy(), start.Fo.copy(), start.M.copy()
        self.st, self.tr = start.st.copy(), start.tr.copy()
        self.U = np.zeros((0, start.D))
        self.row = 0
        self.rows = FIRST_ROWS

    def converge(self, want: np.ndarray) -> RunResult:
        """A fresh convergence tracker, then ``resume``."""
        st, tr = self.st, self.tr
        st[S_TOTAL] = st[S_DONE] = st[S_CONV] = 0
        st[S_VIDX] = -1
        tr[T_SEEN] = tr[T_COUNTS] = 0
        tr[T_DIALECT] = -1
        return self.resume(want)

    def result(self) -> RunResult | None:
        """The run's result if it converged or reached the cap, else None."""
        total = int(self.st[S_TOTAL])
        if self.st[S_CONV]:
            its = total if self.s.cfg.count_verification else total - self.s.k
            return RunResult(True, its, total, tuple(self.tr[T_DIALECT].tolist()))
        if total >= self.s.cfg.cap:
            return RunResult(False, None, total, None)
        return None

    def resume(self, want: np.ndarray) -> RunResult:
        """Iterate (drawing more uniforms as needed) until converged or at the cap."""
        s = self.s
        while True:
            res = self.result()
            if res is not None:
                return res
            if self.row >= self.U.shape[0]:
                self.U = self.gen.random((self.rows, s.D))
                self.row = 0
                self.rows = min(2 * self.rows, MAX_ROWS)
            self.row = _advance(self.U, self.row, want, self.st, self.tr, self.L, self.Fo, self.M, s.z, s.par)


def _want(task: Task) -> np.ndarray:
    return np.array(task.actions, dtype=np.int64)


def _words(n: int) -> list[int]:
    """numpy's ``_int_to_uint32_array``: a non-negative int as little-endian 32-bit words."""
    if n < 0:
        raise ValueError(f"seed must be >= 0, got {n}")
    out = [] if n else [0]
    while n:
        out.append(n & 0xFFFFFFFF)
        n >>= 32
    return out


def _entropy(seed: int, members: int, k: int) -> np.ndarray:
    """SeedSequence(seed, spawn_key=(members, k, r)) entropy as numpy assembles it (run entropy
    padded to the pool size 4, then the spawn key's words); the last word is r, set per run.
    Checked against numpy's own pool for run 0."""
    run = _words(seed)
    run += [0] * (4 - len(run))
    e = np.array(run + _words(members) + _words(k) + [0], np.uint64)
    if not np.array_equal(seed_pool(e), np.random.SeedSequence(seed, spawn_key=(members, k, 0)).pool):
        raise AssertionError("in-kernel SeedSequence differs from numpy's")  # a numpy change; never seen
    return e


def run_kernel(k: int, members: int, runs: int, seed: int, cfg: Config, progress=None) -> list[RunResult]:
    """The compiled loop: same arguments and results as ``language.run_plain``; all runs in one
    kernel call (``_cell``), generators included."""
    if members < 2 or k < 2:
        raise ValueError(f"need members >= 2 and k >= 2, got members={members} k={k}")
    if not 0 < runs < 2 ** 32:
        raise ValueError(f"runs must be in 1..2^32-1, got {runs}")
    start, want = _Start(k, members, cfg), _want(Task.identity(k, members))
    conv, total = np.zeros(runs, np.int64), np.zeros(runs, np.int64)
    dialect = np.zeros((runs, k), np.int64)
    _cell(_entropy(seed, members, k), want, start.L, start.Fo, start.M, start.st, start.tr, start.z, start.par,
          start.D, conv, total, dialect)
    its = total if cfg.count_verification else total - k
    out = [RunResult(True, i, t, tuple(d)) if c else RunResult(False, None, t, None)
           for c, i, t, d in zip(conv.tolist(), its.tolist(), total.tolist(), dialect.tolist())]
    if progress is not None:
        progress(runs)
    return out


def adapt_kernel(k: int, members: int, runs: int, seed: int, cfg: Config, change: str = "leader",
                 which: int | None = None) -> list[dict]:
    """``language.adapt_runs`` with the compiled loop (same results)."""
    task0 = Task.identity(k, members)
    want0, want1 = _want(task0), _want(task0.changed(change, which))
    start = _Start(k, members, cfg)
    out = []
    for g in run_generators(seed, members, k, runs):
        kr = KernelRun(start, g)
        r0 = kr.converge(want0)
        r1 = kr.converge(want1) if r0.converged else None
        d0 = r0.dialect
        d1 = None if r1 is None else r1.dialect
        out.append({"first": r0.iterations, "relearn": None if r1 is None else r1.iterations,
                    "dialect_first": None if d0 is None else dialect_name(d0, k),
                    "dialect_after": None if d1 is None else dialect_name(d1, k),
                    "signals_changed": None if d0 is None or d1 is None
                    else int(sum(a != b for a, b in zip(d0, d1)))})
    return out


def warm_up() -> None:
    """Compile the kernel (or load it from numba's cache) outside any timing; the variant flags
    are run-time arguments, so one compilation serves every variant and size."""
    if numba is not None:
        run_kernel(2, 2, 1, 0, Config(cap=50))  # the whole-cell kernel
        adapt_kernel(2, 2, 1, 0, Config(cap=50))  # the per-run kernel on pre-drawn uniforms
