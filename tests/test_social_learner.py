"""Unit tests of the Mataric (1997) social learner (learner_nodes.social). No ROS, seconds."""
import json

import numpy as np
import pytest

from learner_nodes.social import (BEHAVIOURS, CONDITIONS, DESIRED_POLICY, SocialLearner, SocialLearnerParams,
                                  greedy_policy, social_policy)
from msgs_json import codec


def mk(fn="A_dov", seed=0, **kw):
    return SocialLearner(1, SocialLearnerParams(reinforcement=fn, **kw), np.random.default_rng(seed))


def cell(lrn, c, b):
    return int(lrn.matrix[CONDITIONS.index(c), BEHAVIOURS.index(b)])


def test_weight_constraints_are_enforced():
    for fn in ("A_d", "A_do", "A_dov"):
        p = SocialLearnerParams(reinforcement=fn)
        assert p.alpha > p.beta >= p.gamma
    with pytest.raises(ValueError, match="alpha > beta"):
        SocialLearnerParams(reinforcement="A_dov", alpha=0.3, beta=0.4, gamma=0.3)
    with pytest.raises(ValueError, match="alpha \\+ beta = 1"):
        SocialLearnerParams(reinforcement="A_do", alpha=0.7, beta=0.4)
    with pytest.raises(ValueError, match="D only"):
        SocialLearnerParams(reinforcement="A_d", beta=0.2)
    with pytest.raises(ValueError, match="m > 0"):
        SocialLearnerParams(n=5)
    with pytest.raises(ValueError, match="reinforcement must be"):
        SocialLearnerParams(reinforcement="A_x")


@pytest.mark.parametrize("fn,dplus,dminus,vplus,vminus", [
    ("A_d", 10, -10, 0, 0), ("A_do", 6, -6, 0, 0), ("A_dov", 5, -5, 2, -2)])
def test_direct_and_vicarious_magnitudes(fn, dplus, dminus, vplus, vminus):
    lrn = mk(fn)
    assert lrn.reinforce("too_near_moving", "yield", "direct", +1, 1.0) == dplus
    assert lrn.reinforce("too_near_moving", "yield", "direct", -1, 2.0) == dminus
    assert lrn.reinforce("too_near_moving", "proceed", "vicarious", +1, 3.0) == vplus
    assert lrn.reinforce("too_near_moving", "proceed", "vicarious", -1, 4.0) == vminus
    assert lrn.reinforce("too_near_moving", "proceed", "direct", 0, 5.0) == 0
    assert cell(lrn, "too_near_moving", "yield") == 0
    assert cell(lrn, "too_near_moving", "proceed") == vplus + vminus
    assert lrn.matrix.dtype.kind == "i"
    with pytest.raises(ValueError, match="source"):
        lrn.reinforce("too_near_moving", "yield", "bogus", 1, 6.0)
    with pytest.raises(ValueError, match="unknown social condition"):
        lrn.reinforce("nowhere", "yield", "direct", 1, 6.0)


def _choose_until(lrn, c, b, t, max_tries=500):
    """Choose under c until b comes up (observed choice is 30%)."""
    for _ in range(max_tries):
        if lrn.choose(c, t) == b:
            return True
    return False


def test_observational_reinforcement_given_for_repeating_observed_behaviour():
    lrn = mk("A_do", p_observed=1.0, p_untried=0.0, p_best=0.0, p_random=0.0, self_recent_s=30.0)
    lrn.observe("near_moving", "store", 10.0)
    assert lrn.choose("near_moving", 12.0) == "store"
    assert cell(lrn, "near_moving", "store") == 4  # beta 0.4 * o 10
    # performed it itself recently: no O the second time
    assert lrn.choose("near_moving", 20.0) == "store"
    assert cell(lrn, "near_moving", "store") == 4
    # not recently any more (and the observation refreshed): O again
    lrn.observe("near_moving", "store", 55.0)
    assert lrn.choose("near_moving", 56.0) == "store"
    assert cell(lrn, "near_moving", "store") == 8


def test_observation_expires():
    lrn = mk("A_dov", p_observed=1.0, p_untried=0.0, p_best=0.0, p_random=0.0, observation_expiry_s=60.0)
    lrn.observe("near_stopped", "broadcast", 0.0)
    lrn.matrix[CONDITIONS.index("near_stopped"), BEHAVIOURS.index("proceed")] = 50  # best is proceed
    b = lrn.choose("near_stopped", 61.0)  # expired: falls through to best, no O
    assert b == "proceed"
    assert cell(lrn, "near_stopped", "broadcast") == 0
    lrn.observe("near_stopped", "broadcast", 100.0)
    assert lrn.choose("near_stopped", 159.0) == "broadcast"
    assert cell(lrn, "near_stopped", "broadcast") == 3


def test_a_d_ignores_observation_and_vicarious():
    lrn = mk("A_d", p_observed=1.0, p_untried=0.0, p_best=0.0, p_random=0.0)
    lrn.observe("near_moving", "store", 0.0)
    assert lrn.choose("near_moving", 1.0) == "store"
    assert lrn.reinforce("near_moving", "store", "vicarious", 1, 2.0) == 0
    assert not lrn.matrix.any()


def test_selection_proportions_statistically():
    lrn = mk("A_dov", seed=123)
    c = "too_near_moving"
    lrn.matrix[CONDITIONS.index(c)] = [5, 1, 1, 1]  # best is yield
    lrn.tried[CONDITIONS.index(c)] = [True, True, False, True]  # broadcast untried (stays untried? no: tried once chosen)
    n, counts = 20000, {b: 0 for b in BEHAVIOURS}
    for i in range(n):
        lrn.observe(c, "store", float(i))
        lrn.tried[CONDITIONS.index(c), BEHAVIOURS.index("broadcast")] = False  # keep one behaviour untried
        counts[lrn.choose(c, float(i))] += 1
        lrn.matrix[CONDITIONS.index(c)] = [5, 1, 1, 1]  # undo O so "best" stays yield
    frac = {b: counts[b] / n for b in BEHAVIOURS}
    # store: observed 30% + random 5%/4; broadcast: untried 30% + 1.25%; yield: best 35% + 1.25%
    assert frac["store"] == pytest.approx(0.3125, abs=0.015), frac
    assert frac["broadcast"] == pytest.approx(0.3125, abs=0.015), frac
    assert frac["yield"] == pytest.approx(0.3625, abs=0.015), frac
    assert frac["proceed"] == pytest.approx(0.0125, abs=0.005), frac
    sc = lrn.selection_counts
    assert sc["observed"] / n == pytest.approx(0.30, abs=0.015)
    assert sc["random"] / n == pytest.approx(0.05, abs=0.006)


def test_selection_falls_through_to_best_when_nothing_observed_or_untried():
    lrn = mk("A_dov", seed=5)
    c = "near_stopped"
    lrn.tried[CONDITIONS.index(c)] = True
    lrn.matrix[CONDITIONS.index(c)] = [0, 9, 0, 0]
    picks = [lrn.choose(c, float(i)) for i in range(4000)]
    assert picks.count("proceed") / len(picks) == pytest.approx(0.95 + 0.0125, abs=0.015)


def test_rule_learned_after_stability_window_and_unlearned_on_flip():
    lrn = mk("A_d", stability_window_s=100.0)
    assert lrn.policy_fraction(0.0) == 0.0
    lrn.reinforce("too_near_moving", "yield", "direct", +1, 10.0)
    assert lrn.greedy("too_near_moving") == "yield"
    assert lrn.learned(109.0)["too_near_moving"] is None
    assert lrn.learned(110.0)["too_near_moving"] == 10.0
    assert lrn.policy_fraction(110.0) == pytest.approx(1 / 6)
    ev = [e["event"] for e in lrn.drain_events()]
    assert "reinforcement" in ev
    lrn.reinforce("too_near_moving", "yield", "direct", +1, 120.0)
    assert any(e["event"] == "rule_learned" for e in lrn.drain_events())
    # a tie is not a rule; a flip un-learns
    lrn.reinforce("too_near_moving", "proceed", "direct", +1, 130.0)
    lrn.reinforce("too_near_moving", "proceed", "direct", +1, 131.0)
    assert lrn.greedy("too_near_moving") is None  # 20 vs 20
    lrn.reinforce("too_near_moving", "proceed", "direct", +1, 132.0)
    assert lrn.greedy("too_near_moving") == "proceed"
    assert lrn.learned(500.0)["too_near_moving"] is None
    assert any(e["event"] == "rule_unlearned" for e in lrn.drain_events())


def test_policy_fraction_at_a_past_time_equals_what_the_learner_held_then():
    """The learning curve of a graph trial is computed afterwards from the learner's correct stretches: it must
    give, for every past time, the policy fraction the live learner reported at that time."""
    from learner_nodes.social import policy_fraction_at
    lrn = mk("A_dov", seed=3, stability_window_s=20.0)
    rng = np.random.default_rng(11)
    live = {}
    for i in range(2000):
        t = i * 0.5
        c = CONDITIONS[int(rng.integers(6))]
        # each condition's phases of random length favour the desired behaviour, then another: rules are
        # learned, lost and learned again at times no two conditions share
        want, other = DESIRED_POLICY[c], next(b for b in BEHAVIOURS if b != DESIRED_POLICY[c])
        favoured = want if int((t + 7.0 * CONDITIONS.index(c)) // 45.0) % 2 == 0 else other
        lrn.reinforce(c, favoured, "direct", +1, t)
        lrn.reinforce(c, other if favoured == want else want, "direct", -1, t)
        if i % 7 == 0:
            live[t] = lrn.policy_fraction(t)
    flips = sum(len(v) for v in lrn.correct_intervals.values())
    assert flips > 20, f"the drive flipped the rules only {flips} times: too few to test the history"
    assert len(set(live.values())) > 2, "the policy fraction hardly changed: too little to test"
    for t, f in live.items():
        assert lrn.policy_fraction_at(t) == pytest.approx(f), f"at t={t}"
    det = json.loads(json.dumps(lrn.state_dict(1000.0)))["detail"]  # what a graph trial reads back
    for t, f in live.items():
        assert policy_fraction_at(det["correct_since"], det["correct_intervals"],
                                  det["params"]["stability_window_s"], t) == pytest.approx(f), f"at t={t}"
    back = SocialLearner.from_state(lrn.state_dict(1000.0))
    assert back.correct_intervals == lrn.correct_intervals


def test_correct_history_keeps_only_stretches_longer_than_the_window():
    """A rule that flips every few seconds for a long run must not grow the learner's history (it is published in
    every learner_state): stretches too short to count as learned are not kept, and the curve is unchanged."""
    lrn = mk("A_d", stability_window_s=20.0)
    c = "too_near_moving"
    for i in range(5000):  # yield and proceed take the lead in turn, every 2 s
        lrn.reinforce(c, "yield" if i % 2 == 0 else "proceed", "direct", +2, 2.0 * i)
        lrn.reinforce(c, "proceed" if i % 2 == 0 else "yield", "direct", -1, 2.0 * i)
    assert lrn.correct_intervals[c] == [], f"{len(lrn.correct_intervals[c])} short stretches kept"
    lrn.reinforce(c, "yield", "direct", +50, 10000.0)      # correct from t=10000 ...
    lrn.reinforce(c, "proceed", "direct", +100, 10030.0)   # ... for 30 s, longer than the window: kept
    assert lrn.correct_intervals[c] == [[10000.0, 10030.0]]
    assert lrn.policy_fraction_at(10025.0) == pytest.approx(1 / 6)
    assert lrn.policy_fraction_at(10015.0) == 0.0


def test_all_rules_desired_gives_full_policy():
    lrn = mk("A_dov", stability_window_s=10.0)
    for c, b in DESIRED_POLICY.items():
        lrn.reinforce(c, b, "direct", +1, 1.0)
    assert lrn.policy_fraction(11.0) == 1.0


def test_checkpoint_round_trip_resumes_identically(tmp_path):
    a = mk("A_dov", seed=42)
    rng = np.random.default_rng(7)
    for i in range(300):
        c = CONDITIONS[int(rng.integers(6))]
        b = a.choose(c, float(i))
        a.reinforce(c, b, "direct", int(rng.choice([-1, 1])), float(i) + 0.5)
        a.observe(c, BEHAVIOURS[int(rng.integers(4))], float(i) + 0.7)
    state = a.state_dict(300.0)
    codec.validate("learner_state", state)
    path = tmp_path / "ckpt.json"
    path.write_text(json.dumps(state))
    b = SocialLearner.from_state(json.loads(path.read_text()))
    assert np.array_equal(a.matrix, b.matrix)
    assert b.learned(300.0) == a.learned(300.0)
    # both continue identically (same rng state, same memories)
    for i in range(300, 400):
        c = CONDITIONS[i % 6]
        assert a.choose(c, float(i)) == b.choose(c, float(i))
        a.reinforce(c, "yield", "vicarious", 1, float(i))
        b.reinforce(c, "yield", "vicarious", 1, float(i))
    assert np.array_equal(a.matrix, b.matrix)


def test_checkpoint_rejects_foreign_state():
    st = mk().state_dict(0.0)
    st["algorithm"] = "yanco_stein"
    with pytest.raises(ValueError, match="algorithm"):
        SocialLearner.from_state(st)
    st = mk().state_dict(0.0)
    st["matrix"] = [[0, 0]]
    with pytest.raises(ValueError, match="shape"):
        SocialLearner.from_state(st)


def test_fixed_policies():
    g, s = greedy_policy(), social_policy()
    for c in CONDITIONS:
        assert g.choose(c, 0.0) is None
        assert s.choose(c, 0.0) == DESIRED_POLICY[c]
        assert s.reinforce(c, "yield", "direct", 1, 0.0) == 0


def test_graph_learning_curve_is_computed_from_the_final_states_at_fixed_times():
    from socbots_tools.forage_graph import learning_curve
    none = {c: None for c in CONDITIONS}
    det1 = {"correct_since": {**none, "too_near_moving": 10.0}, "correct_intervals": {"finding_food": [[0.0, 50.0]]},
            "params": {"stability_window_s": 20.0}}
    det2 = {"correct_since": none, "correct_intervals": {}, "params": {"stability_window_s": 20.0}}
    curve = learning_curve({"1": {"detail": det1}, "2": {"detail": det2}}, sim_s=60.0, every=10.0)
    assert curve["t"] == [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
    assert [round(6 * f) for f in curve["policy_fraction_robot"]["1"]] == [0, 0, 1, 2, 2, 1, 1]
    assert curve["policy_fraction_robot"]["2"] == [0.0] * 7
    assert curve["policy_fraction"] == pytest.approx([f / 2 for f in curve["policy_fraction_robot"]["1"]])
