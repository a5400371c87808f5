"""Language experiment core: convergence criterion, input sources, plain == batched == numba kernel, CLI JSON."""
import json
import numpy as np
import pytest

from learner_nodes.language import (Config, ConvergenceTracker, Follower, InputSource, Leader, Task,
                                    run_plain, summarize)
from learner_nodes.language_batched import run_batched
from learner_nodes import language_kernel
from learner_nodes.language_kernel import adapt_kernel, run_kernel


def feed(tr, seq):
    for inp, ok in seq:
        if tr.converged:
            break
        t = tr.test_input()
        tr.record(inp if t is None else t, ok)
    return tr


def test_rounds_criterion_on_scripted_sequence():
    tr = ConvergenceTracker(2, "rounds", 3, count_verification=False)
    # fail, then A B | A A B | B A  -> 3 rounds complete at the 8th iteration
    seq = [(0, False), (0, True), (1, True), (0, True), (0, True), (1, True), (1, True), (0, True)]
    feed(tr, seq)
    assert tr.verifying and tr.test_input() == 0, "3 complete rounds must start verification"
    feed(tr, [(0, True), (1, True)])
    assert tr.converged
    assert tr.iterations == 8, "verification iterations are not counted by default"
    tr2 = feed(ConvergenceTracker(2, "rounds", 3, count_verification=True), seq + [(0, True), (1, True)])
    assert tr2.iterations == 10


def test_counts_criterion_is_per_input_successes_since_last_failure():
    tr = ConvergenceTracker(2, "counts", 3)
    feed(tr, [(0, True), (0, True), (0, True), (1, True), (1, True)])
    assert not tr.verifying
    feed(tr, [(1, True)])
    assert tr.verifying, "each input succeeded 3 times"
    # the same sequence is not yet 3 rounds: A A A B | B B
    tr_r = feed(ConvergenceTracker(2, "rounds", 3), [(0, True), (0, True), (0, True), (1, True), (1, True), (1, True)])
    assert not tr_r.verifying and tr_r.done_rounds == 1


def test_failure_resets_and_failed_verification_counts():
    tr = ConvergenceTracker(2, "rounds", 1)
    feed(tr, [(0, True), (1, True)])
    assert tr.verifying
    feed(tr, [(0, True), (1, False)])  # verification fails on input 1
    assert not tr.verifying and not tr.converged and tr.done_rounds == 0
    feed(tr, [(1, True), (0, True), (0, True), (1, True)])
    assert tr.converged and tr.iterations == 6, "failed verification iterations are counted"


def test_input_sources():
    rng = np.random.default_rng(0)
    alt = InputSource(2, "biased", 1)
    seq = [alt.next(rng) for _ in range(50)]
    assert all(a != b for a, b in zip(seq, seq[1:])), "max_run=1 on k=2 must alternate"
    src = InputSource(5, "biased", 2)
    seq = [src.next(rng) for _ in range(2000)]
    runs = max(len(list(g)) for _, g in __import__("itertools").groupby(seq))
    assert runs <= 2
    bag = InputSource(4, "bag")
    seq = [bag.next(rng) for _ in range(40)]
    assert all(sorted(seq[i:i + 4]) == [0, 1, 2, 3] for i in range(0, 40, 4))
    un = InputSource(3, "unbiased")
    counts = np.bincount([un.next(rng) for _ in range(3000)], minlength=3)
    assert counts.min() > 900


def test_step_api_learns_a_fixed_protocol():
    cfg = Config()
    rng = np.random.default_rng(3)
    lead, fol = Leader(2, cfg), Follower(2, cfg)
    task = Task.identity(2, 2)
    for it in range(400):
        inp = it % 2
        a, s = lead.choose(inp, rng)
        fa = fol.choose(s, rng)
        r = int(a == task.actions[inp][0] and fa == task.actions[inp][1])
        lead.reinforce(inp, a, s, r)
        fol.reinforce(s, fa, r)
    sigs = [lead.greedy(i) for i in range(2)]
    assert all(len(g) == 1 for g in sigs), f"leader still undecided: {sigs}"
    (a0, s0), (a1, s1) = sigs[0][0], sigs[1][0]
    assert (a0, a1) == (0, 1) and s0 != s1, f"leader must use distinct signals: {sigs}"


def test_task_change():
    t = Task.identity(2, 2).changed("leader")
    assert t.actions == ((0, 0), (0, 1)), "on 'straight' the leader spins, the follower goes straight"


VARIANTS = [
    Config(),
    Config(leader="separate", ties="last", inputs="bag"),
    Config(prior="untried", denominator="figure3", criterion="counts", count_verification=True, cap=400),
    Config(inputs="unbiased", z=0.5, ties="first", max_run=2, cap=2000),
]


@pytest.mark.parametrize("cfg", VARIANTS, ids=["default", "separate-last-bag", "untried-fig3-counts", "unbiased"])
@pytest.mark.parametrize("k,members", [(2, 2), (3, 2), (3, 3), (6, 2)])
def test_batched_equals_plain(cfg, k, members):
    a = run_plain(k, members, 8, 7, cfg)
    for handoff in (0, 5):
        b = run_batched(k, members, 8, 7, cfg, handoff=handoff)
        for i, (x, y) in enumerate(zip(a, b)):
            assert (x.converged, x.iterations, x.executed, x.dialect) == (y.converged, y.iterations, y.executed, y.dialect), \
                f"run {i} differs (handoff={handoff}): plain {x} batched {y}"


# every Config field the kernel reads, each value at least once (VARIANTS plus the other priors and rounds)
KERNEL_VARIANTS = VARIANTS + [
    Config(prior="half", rounds=2, z=1.96, cap=3000),
    Config(prior="success", leader="separate", criterion="counts", rounds=1, ties="first", cap=3000),
]


@pytest.mark.parametrize("cfg", KERNEL_VARIANTS, ids=["default", "separate-last-bag", "untried-fig3-counts", "unbiased",
                                                      "half-rounds2-z1.96", "success-separate-counts1-first"])
@pytest.mark.parametrize("k,members", [(2, 2), (3, 2), (3, 3), (6, 2)])
def test_kernel_equals_plain(cfg, k, members):
    # 8 runs in one _cell call; at k=6 runs outlast many CELL_ROWS blocks of in-kernel uniforms, capped runs included
    a = run_plain(k, members, 8, 7, cfg)
    b = run_kernel(k, members, 8, 7, cfg)
    for i, (x, y) in enumerate(zip(a, b)):
        assert (x.converged, x.iterations, x.executed, x.dialect) == (y.converged, y.iterations, y.executed, y.dialect), \
            f"run {i} differs: plain {x} numba kernel {y}"
    assert len(a) == len(b) == 8


@pytest.mark.parametrize("cfg", [Config(cap=1500), Config(leader="separate", ties="last", cap=1500),
                                 Config(prior="untried", ties="first", inputs="bag", cap=1500)],
                         ids=["joint-random", "separate-last", "untried-first-bag"])
@pytest.mark.parametrize("members", [2, 3])
def test_kernel_learns_the_same_tables_on_long_rows(cfg, members):
    """k = 18: every table row is longer than language_kernel.TRACK (the kernel then keeps each row's
    maximum instead of scanning it); after the same iterations every (x, n) entry must equal the plain loop's."""
    from learner_nodes.language import (InputSource, Troupe, UniformStream, run_generators, run_to_convergence,
                                        uniforms_per_iteration)
    k = 18
    assert k > language_kernel.TRACK
    task = Task.identity(k, members)
    g_plain, g_kernel = run_generators(3, members, k, 1) + run_generators(3, members, k, 1)
    troupe = Troupe(k, members, cfg)
    a = run_to_convergence(troupe, task, InputSource(k, cfg.inputs, cfg.max_run),
                           UniformStream(g_plain, uniforms_per_iteration(members - 1)), cfg)
    kr = language_kernel.KernelRun(language_kernel._Start(k, members, cfg), g_kernel)
    b = kr.converge(language_kernel._want(task))
    assert (a.converged, a.iterations, a.executed) == (b.converged, b.iterations, b.executed)
    if cfg.leader == "joint":
        lead = [(troupe.leader.tables[i], kr.L[:2, 0, i]) for i in range(k)]
    else:
        lead = [(troupe.leader.action_tables[i], kr.L[:2, 0, i]) for i in range(k)] + \
               [(troupe.leader.signal_tables[i], kr.L[:2, 1, i]) for i in range(k)]
    fol = [(f.tables[s], kr.Fo[:2, j, s]) for j, f in enumerate(troupe.followers) for s in range(k)]
    for n, (est, xn) in enumerate(lead + fol):
        assert est.x == xn[0].tolist() and est.n == xn[1].tolist(), f"table row {n} differs after {a.executed} iterations"


@pytest.mark.parametrize("seed,key", [(0, (2, 3)), (7, (3, 10)), (2 ** 40 + 3, (2, 2)), (2 ** 64 + 1, (5, 20))])
def test_kernel_generators_are_numpys(seed, key):
    from learner_nodes.language import run_generators
    e = language_kernel._entropy(seed, *key)
    for r, g in enumerate(run_generators(seed, *key, 3)):
        e[-1] = r
        rng = language_kernel.pcg_seed(language_kernel.state4(language_kernel.seed_pool(e)))
        mine = [language_kernel.next_double(rng) for _ in range(500)]
        assert mine == g.random(500).tolist(), f"seed {seed} key {key} run {r}: in-kernel uniforms differ from numpy's"


def test_kernel_equals_plain_for_a_multiword_seed():
    a, b = run_plain(3, 2, 4, 2 ** 40 + 3, Config()), run_kernel(3, 2, 4, 2 ** 40 + 3, Config())
    assert [(x.iterations, x.dialect) for x in a] == [(y.iterations, y.dialect) for y in b]


@pytest.mark.parametrize("change", ["leader", "follower", "all"])
@pytest.mark.parametrize("cfg", [Config(), Config(leader="separate", inputs="bag", cap=3000)], ids=["default", "separate-bag"])
def test_kernel_adapt_equals_plain(cfg, change):
    from learner_nodes.language import adapt_runs
    a, b = adapt_runs(3, 2, 6, 5, cfg, change), adapt_kernel(3, 2, 6, 5, cfg, change)
    assert a == b, f"adapt differs: plain {a} numba kernel {b}"


def test_without_numba_the_cli_falls_back_and_says_so(monkeypatch, capsys):
    from socbots_tools.language_cli import resolve_impl
    monkeypatch.setattr(language_kernel, "numba", None)
    assert language_kernel.unavailable() == "numba is not installed"
    assert resolve_impl("auto") == "batched" and capsys.readouterr().err == "", "auto falls back silently"
    assert resolve_impl("numba") == "batched"
    assert "numba kernel unavailable" in capsys.readouterr().err, "an explicit --impl numba must say it fell back"
    assert resolve_impl("auto", fallback="plain") == "plain"
    from socbots_tools.cli import main
    assert main(["language", "bench", "--sizes", "2", "--runs", "2", "--plain-runs", "1", "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["impls"] == ["plain", "batched"] and "not timed" in cap.err, \
        "bench without numba must time the others and say the kernel was not timed"


def test_seed_determinism_and_run_independence():
    a = run_batched(3, 2, 6, 11, Config())
    b = run_batched(3, 2, 10, 11, Config())
    assert [r.iterations for r in a] == [r.iterations for r in b[:6]], "run i must not depend on the number of runs"
    c = run_batched(3, 2, 6, 12, Config())
    assert [r.iterations for r in a] != [r.iterations for r in c]


def test_cap_reports_not_converged():
    res = run_plain(4, 2, 5, 0, Config(cap=20))
    s = summarize(res, 4)
    assert s["not_converged"] == 5 and s["runs"] == 5 and all(r.executed == 20 for r in res)


def test_cli_json_outputs_parse(capsys):
    from socbots_tools.cli import main

    def _cli(*args):
        rc = main(["language", *args])
        out = capsys.readouterr().out
        assert rc == 0, f"socbots language {' '.join(args)} exited {rc}"
        return json.loads(out)

    tr = _cli("trace", "--size", "2", "--seed", "1", "--json")
    assert tr["converged"] and tr["trace"][-1]["phase"] == "verify"
    tb = _cli("table", "--sizes", "2,3", "--runs", "5", "--seed", "1", "--json", "--quiet")
    assert set(tb["sizes"]) == {"2", "3"} and tb["sizes"]["2"]["runs"] == 5 and "wall_s" in tb
    ad = _cli("adapt", "--size", "2", "--runs", "3", "--json", "--quiet")
    assert ad["first"] is not None and len(ad["per_run"]) == 3
    bn = _cli("bench", "--sizes", "2", "--runs", "4", "--plain-runs", "2", "--json")
    assert bn["sizes"]["2"]["first_runs_identical"] is True
    assert bn["sizes"]["2"]["first_runs_identical_numba"] is True and bn["sizes"]["2"]["speedup_numba"] > 0
    assert bn["impls"] == ["plain", "batched", "numba"]
    sw = _cli("sweep", "--sizes", "2", "--runs", "3", "--cap", "300", "--json", "--quiet")
    assert sw["variants"]["untried"]["config"]["prior"] == "untried" and sw["variants"]["default"]["sizes"]["2"]["runs"] == 3
    assert tb["impl"] == "numba" and ad["impl"] == "numba" and sw["impl"] == "numba", "numba is the default when installed"
