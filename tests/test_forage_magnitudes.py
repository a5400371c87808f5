"""The learning premise under every magnitude at once (socbots_tools.forage_magnitudes).

With random choices the robots' trials do not depend on m, n, o, v, w or the weights, so a trial's signal counts
say what every choice would earn under any of them. Checked on real trials (the counts predict a rerun under
other magnitudes exactly) and on made-up counts whose answer is known.
"""
from __future__ import annotations

import numpy as np
import pytest

from learner_nodes.social import BEHAVIOURS, CONDITIONS, DESIRED_POLICY
from socbots_tools import forage_magnitudes as fm
from socbots_tools.forage_run import run_many
from socbots_tools.forage_signals import UNIFORM, summarize
from socbots_tools.trial import TrialConfig


def _made_up(desired_rates, other_rates, choices=100, imitations=()):
    """One trial: every cell chosen ``choices`` times; the desired behaviour's choices bring ``desired_rates``
    signals each (a dict of KEYS), every alternative's ``other_rates``."""
    counts = [[choices] * len(BEHAVIOURS) for _ in CONDITIONS]
    sc = {k: {} for k in fm.KEYS}
    for c in CONDITIONS:
        for b in BEHAVIOURS:
            rates = desired_rates if b == DESIRED_POLICY[c] else other_rates
            for k, r in rates.items():
                sc[k][f"{c}:{b}"] = int(round(r * choices))
    return {"seed": 0, "robots": {"1": {"counts": counts}}, "signal_counts": sc, "imitations": list(imitations)}


def test_magnitudes_that_exist_only_with_a_large_punishment_are_found():
    """The desired behaviour brings 1 progress signal per choice, each alternative 2 progress and 0.9 regress: at
    the default (a 5, b -5) an alternative earns 5.5 against 5, and only |b| > a / 0.9 puts the desired first."""
    trial = _made_up({"direct+": 1.0}, {"direct+": 2.0, "direct-": 0.9})
    ex = fm.exact(fm.signal_tables([trial]), "A_d")
    assert ex["largest_joint"]["conditions"] == list(CONDITIONS), ex["largest_joint"]
    u = ex["largest_joint"]["units"]
    assert -u["b"] > u["a"] / 0.9, f"the direction found, {u}, does not put the desired behaviour first"
    x = np.array([[u[k] for k in "abcde"]])
    assert (fm.evaluate(fm.signal_tables([trial]), x)["margin"] > 0).all(), "the found direction's margins"
    assert (fm.evaluate(fm.signal_tables([trial]), fm.default_units("A_d")[None])["margin"] < 0).all(), \
        "at the default units the alternatives should lead"


def test_when_every_alternative_brings_more_of_everything_no_magnitudes_help():
    trial = _made_up({"direct+": 1.0, "vicarious+": 0.5}, {"direct+": 2.0, "vicarious+": 1.0})
    tables = fm.signal_tables([trial])
    for fn in ("A_d", "A_do", "A_dov"):
        ex = fm.exact(tables, fn)
        assert ex["never_first"] == list(CONDITIONS) and ex["largest_joint"]["conditions"] == [], (fn, ex)
    grid = fm.search([trial])
    assert all(r["max_desired_first"] == 0 for r in grid["functions"].values()), grid["functions"]


def test_an_imitation_credit_is_replayed_with_the_sign_each_direction_gives_its_episode():
    """One record, two imitating episodes: the first with 1 progress and 2 regress signals, the second with 3
    progress. Where 2|b| > a the first episode's sum is negative and it is credited (-); where a > 2|b| positive
    (+); where a = 2|b| it is 0, so the record waits and the second episode credits it (+)."""
    rec = "1:near_moving:5.0"
    trial = _made_up({}, {})
    trial["imitations"] = [["near_moving", rec, -1, 1, 2], ["near_moving", rec, 0, 3, 0]]
    trial["signal_counts"]["direct-"]["near_moving:store"] = 1  # the credit the run gave (its sign: -1)
    tables = fm.signal_tables([trial])
    X = np.array([[1.0, -1.0, 0, 0, 0], [4.0, -1.0, 0, 0, 0], [2.0, -1.0, 0, 0, 0]])
    tot = fm.totals(tables, X)[:, 0, CONDITIONS.index("near_moving"), BEHAVIOURS.index("store")]
    assert tot.tolist() == [-1.0, 4.0, 2.0], f"store's credit under the three directions: {tot.tolist()}"


def test_credits_whose_sign_no_ratio_changes_are_counted_once_each_in_the_exact_search():
    """Imitating episodes with only progress (always +), only regress (always -) or neither (never credited): the
    exact search has one range of a / |b|, and its margins agree with the grid's evaluation of the same direction."""
    trial = _made_up({"direct+": 1.0}, {"direct+": 1.0})
    trial["imitations"] = [["near_moving", "1:near_moving:1.0", 1, 2, 0], ["near_moving", "1:near_moving:9.0", -1, 0, 3],
                           ["near_moving", "1:near_moving:20.0", 0, 0, 0]]
    trial["signal_counts"]["direct+"]["near_moving:store"] += 1
    trial["signal_counts"].setdefault("direct-", {})["near_moving:store"] = 1
    tables = fm.signal_tables([trial])
    assert fm._ratio_pieces(tables["credits"]) == [(0.0, float("inf"))]
    coef = fm._piece_coefficients(tables, 0.0, float("inf"))
    ci, si = CONDITIONS.index("near_moving"), BEHAVIOURS.index("store")
    assert coef[ci, si, :2].tolist() == pytest.approx([101 / 100, 1 / 100]), \
        f"store's per-choice direct +/- with the credits the run gave: {coef[ci, si, :2].tolist()}"
    r = fm.sup_margin(tables, "A_d", ["near_moving"])
    x = np.array([[r["units"][k] for k in "abcde"]])
    got = fm.evaluate(tables, x)["margin"][0, CONDITIONS.index("near_moving")]
    assert np.isfinite(r["margin"]) and got == pytest.approx(r["margin"], abs=1e-9), (r, got)


@pytest.mark.timeout(300)
def test_the_counts_of_real_trials_predict_a_rerun_under_other_magnitudes_exactly(tmp_path):
    """Two 6-minute random-choice trials, then the same seeds under other magnitudes and weights: every cell's
    mean reinforcement per choice is what the first run's counts give for those units."""
    def run(learner):
        specs = [TrialConfig(mode="A_dov", seed=7 + i, minutes=6, learner={**UNIFORM, **learner}) for i in range(2)]
        return run_many(specs, workers=2, progress=False)
    base = run({})
    tables = fm.signal_tables(base)
    assert fm.default_check(base) == 0.0, "the counts do not give back the run's own sums"
    assert len(tables["credits"]) > 0, "no imitating episode in the trials: the replay is not exercised"
    units = {"a": 1 / 30, "b": -5 / 30, "c": 2 / 30, "d": 6 / 30, "e": -16 / 30}
    mags = fm.example_magnitudes(units, 30)
    assert mags == {"m": 2, "n": -10, "o": 7, "v": 30, "w": -80}, mags
    other = run(mags)
    got = summarize(other)["conditions"]
    pred = fm.totals(tables, np.array([[1, -5, 2, 6, -16]], float))[0].sum(0) / np.maximum(tables["choices"].sum(0), 1)
    for ci, c in enumerate(CONDITIONS):
        for bi, b in enumerate(BEHAVIOURS):
            g = got[c]["behaviours"][b]["total"]
            if g is not None:
                assert g == pytest.approx(pred[ci, bi], abs=1e-9), f"{c}/{b}: rerun {g}, predicted {pred[ci, bi]}"


def test_a_trial_without_counts_or_a_world_the_counts_do_not_describe_gets_no_search():
    trial = _made_up({"direct+": 1.0}, {"direct+": 1.0})
    bare = {k: v for k, v in trial.items() if k != "signal_counts"}
    assert fm.magnitude_search([bare], "A_dov") is None
    with pytest.raises(ValueError, match="no signal counts"):
        fm.signal_tables([bare])
    assert fm.magnitude_search([trial], "A_dov", {"vicarious_target": "peer"}) is None
    assert "vicarious_target" in fm.inexact({"vicarious_target": "own"})
    assert fm.usable_functions("A_d") == ("A_d",) and fm.usable_functions("A_dov") == ("A_d", "A_do", "A_dov")


def test_forage_signals_prints_the_search_beside_its_table(tmp_path, capsys):
    """The command's text output: the learning-premise table, then the search's two tables."""
    from socbots_tools.cli import main
    assert main(["forage", "signals", "--trials", "1", "--minutes", "2", "--workers", "1", "--quiet",
                 "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "under every magnitude and weighting at once" in text, text[-2000:]
    assert "the most conditions at once (exact)" in text and "largest margin over the best alternative" in text
    import json
    saved = json.loads((tmp_path / "signals.json").read_text())
    assert saved["magnitudes"]["default_check"] == 0.0 and set(saved["magnitudes"]["functions"]) == {"A_d", "A_do",
                                                                                                  "A_dov"}
