"""``socbots forage branches``: one social decision branched from one state, the desired choice against each
alternative (tiny trials: one seed, under a minute, one or two onsets, short windows)."""
from __future__ import annotations

import copy
import json

import pytest

from learner_nodes.social import BEHAVIOURS, DESIRED_POLICY, SocialLearner, SocialLearnerParams
from socbots_tools import forage_branches as fb
from socbots_tools.cli import main
from socbots_tools.trial import TrialConfig

SPEC = TrialConfig(mode="fixed", policy=dict(DESIRED_POLICY), seed=0, minutes=0.5)


def _checkpoint_at_first(condition: str):
    """The main line of SPEC up to its first onset of ``condition`` at which the deciding robot is driving: (the
    state just before the controllers act at that tick, the onset). Found in one run, copied in a second."""
    def run(until=None):
        world, ctrls, tick = fb.main_line_start(SPEC)
        for k in range(fb.main_line_ticks(SPEC, world)):
            if k:
                tick = world.step()
            if until is not None and round(tick.time, 3) == until["t"]:
                return copy.deepcopy((world, ctrls, tick)), until
            speed = {rid: abs(world.ground_truth(rid)["v"]) for rid in world.robot_ids}
            found = [o for o in fb.onsets_in(fb.step_controllers(world, ctrls, tick), (condition,))
                     if speed[o["robot"]] > 0.1]
            if found and until is None:
                return run(found[0])
        pytest.fail(f"no {condition} onset in {SPEC.minutes} min")
    return run()


@pytest.fixture(scope="module")
def first_onset():
    return _checkpoint_at_first("too_near_moving")


def test_branches_of_one_onset_start_from_one_state_and_differ_only_by_the_choice(first_onset):
    ckpt, onset = first_onset
    rid = str(onset["robot"])
    y1, y2, p = (fb.run_branch(ckpt, onset, b, 3.0, trace=True) for b in ("yield", "yield", "proceed"))
    assert y1["used"] and p["used"], "the override was taken at the onset"
    assert (y1["fired"]["behaviour"], p["fired"]["behaviour"]) == ("yield", "proceed")
    assert {k: v for k, v in y1["fired"].items() if k != "behaviour"} == \
        {k: v for k, v in p["fired"].items() if k != "behaviour"}, "same onset: robot, time, peer, occurrence"
    assert y1["trace"][0] == p["trace"][0], "both branches start from the same state"
    assert y1 == y2, "two copies of one state making the same choice step identically"
    moved = [i for i, (a, b) in enumerate(zip(y1["trace"], p["trace"])) if a[rid] != b[rid]]
    assert moved and moved[0] >= 1, "the deciding robot's path parts after its choice"
    assert y1["yield_s"] > p["yield_s"], "the yielding branch stops to yield"
    assert y1["cell_choices"] >= 1 and p["cell_choices"] >= 1


def test_an_onset_whose_override_is_not_taken_is_flagged(first_onset):
    ckpt, onset = first_onset
    wrong = {**onset, "peer": 99}
    assert not fb.run_branch(ckpt, wrong, "yield", 1.0)["used"], "another peer: not the same onset"
    late = {**onset, "t": round(onset["t"] + 0.1, 3)}
    assert not fb.run_branch(ckpt, late, "yield", 1.0)["used"], "no onset at that time"


def test_the_main_line_is_the_fixed_policy_trial_and_branching_leaves_it_alone():
    from socbots_tools.forage_run import run_trial
    ref = run_trial(SPEC)
    world, ctrls, tick = fb.main_line_start(SPEC)
    for k in range(fb.main_line_ticks(SPEC, world)):
        if k:
            tick = world.step()
        if k % 50 == 0:
            ckpt = copy.deepcopy((world, ctrls, tick))
            fb.run_branch(ckpt, {"t": -1.0, "robot": 1, "condition": "too_near_moving", "occurrence": 0,
                                 "peer": 2}, "proceed", 0.5)
        fb.step_controllers(world, ctrls, tick)
    assert tick.time == ref["sim_s"]
    # the learner's numbers travel in the episode reports and count as vicarious; every other counter is the trial's
    skip = ("vicarious", "imitation_credit")
    for rid, c in ctrls.items():
        mine = {k: v for k, v in c.stats.items() if k not in skip}
        theirs = {k: v for k, v in ref["robots"][str(rid)]["stats"].items() if k not in skip}
        assert mine == theirs, rid


def test_the_policy_counts_what_an_A_dov_learner_cell_would_receive_from_the_choice_on():
    params = SocialLearnerParams(reinforcement="A_dov")
    pol = fb.BranchPolicy(DESIRED_POLICY, params)
    lrn = SocialLearner(1, params)
    for sign, src in ((1, "direct"), (-1, "direct"), (1, "vicarious"), (-1, "vicarious")):
        assert pol.reinforce("too_near_moving", "proceed", src, sign, 0.0) == \
            lrn.reinforce("too_near_moving", "proceed", src, sign, 0.0)
    pol.override = ("too_near_moving", 5.0, 1, "proceed")
    pol.observe("too_near_moving", "proceed", 4.0)
    assert pol.choose("too_near_moving", 5.0) == "yield", "the first choice at that time is not the one overridden"
    assert pol.choose("too_near_moving", 5.0) == "proceed" and pol.hit
    assert pol.ledger["observational"] == round(params.beta * params.o), "O: the behaviour last observed"
    pol.reinforce("too_near_moving", "proceed", "direct", 1, 6.0)
    pol.reinforce("too_near_moving", "yield", "direct", 1, 6.0)   # another cell: not counted
    pol.reinforce("too_near_moving", "proceed", "vicarious", -1, 7.0)
    assert pol.ledger == {"observational": 3, "direct": 5, "vicarious": -2}
    assert pol.direct_all == 10, "every direct D from the choice on counts, the other cell's too (none before it)"
    assert pol.choose("too_near_moving", 8.0) == "yield", "later choices follow the main line"
    assert pol.cell_choices == 1 and pol.o_at_choice == 3
    assert pol.ledger_window == pol.ledger
    desired = fb.BranchPolicy(DESIRED_POLICY, params)
    desired.override = ("too_near_moving", 5.0, 0, "yield")
    desired.choose("too_near_moving", 5.0)
    desired.reinforce("too_near_moving", "yield", "direct", 1, 6.0)
    assert desired.choose("too_near_moving", 9.0) == "yield" and desired.cell_choices == 2, "the cell chosen again"
    desired.reinforce("too_near_moving", "yield", "direct", 1, 10.0)
    assert desired.ledger["direct"] == 5 and desired.ledger_window["direct"] == 10, \
        "after the cell is chosen again its credit counts for the window only"
    assert desired.direct_all == 10
    again = fb.BranchPolicy(DESIRED_POLICY, params)
    again.override = ("too_near_moving", 5.0, 0, "proceed")
    again.performed[("too_near_moving", "proceed")] = 1.0   # chosen there within self_recent_s: no O
    again.observe("too_near_moving", "proceed", 4.0)
    again.choose("too_near_moving", 5.0)
    assert again.hit and again.ledger["observational"] == 0


def test_onsets_are_chosen_evenly_spaced_and_at_most_max_onsets():
    ons = [{"t": float(i)} for i in range(10)]
    assert [o["t"] for o in fb.select(ons, 3)] == [1.0, 5.0, 8.0]
    assert fb.select(ons, 10) == ons and fb.select(ons[:2], 5) == ons[:2]


def _run(capsys, *extra) -> dict:
    argv = ["forage", "branches", "--seeds", "1", "--minutes", "0.5", "--conditions", "finding_food,too_near_moving",
            "--max-onsets", "1", "--window", "2", "--workers", "1", "--json", "--quiet", *extra]
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def _no_wall(res: dict) -> dict:
    return {k: v for k, v in res.items() if k != "wall_s"}


def test_the_json_layout_and_the_same_seed_giving_the_same_json(capsys):
    a = _run(capsys, "--out", "")
    assert a["command"].startswith("socbots") and a["conditions_run"] == ["finding_food", "too_near_moving"]
    for c in ("finding_food", "too_near_moving"):
        r = a["conditions"][c]
        assert r["desired"] == DESIRED_POLICY[c] and r["onsets"] == 1 and r["skipped"] == 0
        assert set(r["behaviours"]) == set(BEHAVIOURS)
        assert set(r["alternatives"]) == set(BEHAVIOURS) - {DESIRED_POLICY[c]}
        alt = next(iter(r["alternatives"].values()))
        for k in ("paired_diff_group_progress", "paired_se", "paired_diff_reinforcement", "reinforcement_se",
                  "ahead_on_group_progress", "ahead_on_reinforcement"):
            assert k in alt, k
        assert alt["paired_se"] is None and not alt["ahead_on_group_progress"], "one seed: no SE, no verdict"
    assert a["conditions"]["finding_food"]["behaviours"]["yield"]["peer_progress"] is None, "no peer"
    assert a["conditions"]["too_near_moving"]["behaviours"]["yield"]["peer_progress"] is not None
    assert "onsets" not in a, "the per-onset records go to the file only"
    assert _no_wall(_run(capsys, "--out", "")) == _no_wall(a)


def test_max_onsets_is_honoured_and_the_cache_makes_a_rerun_compute_nothing(capsys, tmp_path, monkeypatch):
    out = tmp_path / "out"
    first = _run(capsys, "--out", str(out), "--max-onsets", "2")
    saved = json.loads((out / "branches.json").read_text())
    records = [json.loads(line) for line in (out / "branches_onsets.jsonl").read_text().splitlines()]
    assert "onsets" not in saved and records and all(r["seed"] == 0 and set(r["branches"]) == set(BEHAVIOURS)
                                                      for r in records), "the per-onset records go to the .jsonl"
    for c in ("finding_food", "too_near_moving"):
        kept = [o for o in records if o["condition"] == c]
        assert len(kept) == min(2, saved["conditions"][c]["onsets_seen"]) == first["conditions"][c]["onsets"]
    assert len(list((out / "trials").glob("*.json"))) == 1

    def ran(job):
        raise AssertionError("a cached trial was run again")
    monkeypatch.setattr(fb, "run_branch_trial", ran)
    again = _run(capsys, "--out", str(out), "--max-onsets", "2")
    assert _no_wall(again) == _no_wall(first)


@pytest.mark.parametrize("argv, says", [
    (["--conditions", "too_near"], "argument --conditions: unknown condition(s) ['too_near']"),
    (["--conditions", "finding_food,finding_food"], "argument --conditions: a condition is listed twice"),
    (["--max-onsets", "0"], "argument --max-onsets: must be >= 1, got 0"),
    (["--window", "0"], "argument --window: must be >= 0.1, got 0"),
    (["--seeds", "0"], "argument --seeds: must be >= 1, got 0"),
])
def test_bad_arguments_are_refused_in_one_line_with_exit_2(argv, says, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["forage", "branches", *argv, "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("socbots forage branches: error: ") and says in err[-1], err
    assert not (tmp_path / "out").exists()


def test_learner_values_that_would_be_ignored_are_refused(tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["forage", "branches", "--set", "learner.p_best=0.5", "--out", str(tmp_path / "out"), "--quiet"])
    assert "learner.p_best would be ignored: the command runs the fixed desired policy" in exc.value.code
    assert "\n" not in exc.value.code and not (tmp_path / "out").exists()


def test_the_report_carries_the_branches_table_of_the_default_and_of_a_variant(capsys, tmp_path):
    from socbots_tools.forage_report import build_report
    out = tmp_path / "out"
    _run(capsys, "--out", str(out))
    _run(capsys, "--out", str(out / "variant_x"), "--preset", "interference")
    summary = build_report(str(out))
    text = (out / "report.md").read_text()
    assert "## The premise one decision at a time" in text, text[:2000]
    assert "Variant `variant_x/`" in text, "the variant's table is missing"
    assert text.count("| too_near_moving | yield | proceed |") == 2, "one paired row per table expected"
    assert set(summary["branches"]) == {"default", "variant_x"}, summary.get("branches")
    assert text.count("direct D to all the robot's cells |") == 2, "the column of all the robot's direct credit"
    old = json.loads((out / "branches.json").read_text())
    for r in old["conditions"].values():  # a result written before the column existed still renders
        for x in r["behaviours"].values():
            x.pop("reinforcement_direct_all", None)
    assert all(row.endswith("| - |") for row in fb.format_table(old).splitlines()[4:6])
