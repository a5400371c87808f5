"""The social-incentive mechanisms: interference that costs in the world, behaviours that are distinct acts, credit
that flows back over the radio, and the measures built on them (ablation, control, sweep). No ROS."""
import math

import numpy as np
import pytest

from learner_nodes.social import BEHAVIOURS, CONDITIONS, DESIRED_POLICY
from msgs_json import forage_radio as sr
from msgs_json.arena import load_config
from socbots_tools.executor import code_version
from socbots_tools.forage_ablate import METRICS, knock_context, summarize, variants
from socbots_tools.forage_run import PRESETS, knock_record, preset, run_many, run_trial, summarize_control
from socbots_tools.trial import TrialConfig
from tests.test_foraging import Recorder, beacon, fix, mk, run, sensors
from tests.test_world import R, clear_pucks, quiet_world

HELD = dict(position=0.3, height=1.0, force=[3.0, 3.0])


# ------------------------------------------------------------------ the world: interference costs

def _head_on(speed, carry=True):
    w = quiet_world(n_robots=2)
    clear_pucks(w, keep=(0,))
    w.place_robot(1, 2.0, 1.8, 0.0)
    w.place_robot(2, 2.0 + 2 * R + 0.35, 1.8, math.pi)  # facing robot 1, rims 0.35 m apart
    if carry:
        w.place_puck(0, 2.0 + R + 0.05, 1.8)
        w.set_gripper(1, {"grip": "close"})
        for _ in range(15):
            w.step()
        w.set_gripper(1, {"lift": "up"})
        for _ in range(15):
            w.step()
        assert w.carrying(1) == 0
    for _ in range(40):
        w.set_cmd_vel(1, speed, 0.0)
        w.set_cmd_vel(2, speed, 0.0)
        w.step()
    return w


def test_two_robots_meeting_at_cruise_speed_knock_the_carried_puck_loose():
    w = _head_on(0.22)
    assert w.stats[1]["robot_collisions"] >= 1 and w.stats[2]["robot_collisions"] >= 1
    assert w.carrying(1) is None, "a head-on collision at cruise speed left the puck in the gripper"
    assert w.stats[1]["knocked_loose"] == 1


def _drive_at(w, cmds, ticks):
    """Command each robot's (v, w) every tick for ``ticks`` ticks; each robot's positions, one per tick."""
    track = {rid: [] for rid in cmds}
    for _ in range(ticks):
        for rid, (v, om) in cmds.items():
            w.set_cmd_vel(rid, v, om)
        w.step()
        for rid in cmds:
            g = w.ground_truth(rid)
            track[rid].append((g["x"], g["y"]))
    return track


def _pair(jam_s, speed2):
    """Robots 1 and 2 face each other 0.35 m apart; robot 1 drives at cruise speed, robot 2 at ``speed2``."""
    w = quiet_world(n_robots=2, robot={"jam_s": jam_s})
    clear_pucks(w)
    w.place_robot(1, 2.0, 1.8, 0.0)
    w.place_robot(2, 2.0 + 2 * R + 0.35, 1.8, math.pi)
    _drive_at(w, {1: (0.22, 0.0), 2: (speed2, 0.0)}, 25)  # they meet within 2.5 s
    return w


def test_two_bases_driven_into_each_other_lock_for_jam_s_whatever_they_are_commanded():
    w = quiet_world(n_robots=2, robot={"jam_s": 3.0})
    clear_pucks(w)
    w.place_robot(1, 2.0, 1.8, 0.0)
    w.place_robot(2, 2.0 + 2 * R + 0.35, 1.8, math.pi)
    for _ in range(25):
        _drive_at(w, {1: (0.22, 0.0), 2: (0.22, 0.0)}, 1)
        if w.stats[1]["robot_jams"]:
            break
    assert w.stats[1]["robot_jams"] == 1 and w.stats[2]["robot_jams"] == 1, "the head-on meeting did not jam"
    # both now try to back off and turn away: the lock holds them until 3 s after the jam began, then lets go
    track = _drive_at(w, {1: (-0.1, 1.0), 2: (-0.1, 1.0)}, 45)
    for rid in (1, 2):
        moved = [math.dist(track[rid][k], track[rid][k + 1]) for k in range(44)]
        free = next((k for k, d in enumerate(moved) if d > 1e-3), None)
        assert free is not None, f"robot {rid} never moved again in 4.5 s after a 3 s jam"
        held_s = 0.1 * (1 + free)
        assert held_s == pytest.approx(3.0, abs=0.25), f"robot {rid} moved again {held_s:.1f} s after a 3 s jam"
    assert w.stats[1]["robot_jams"] == 1, "one meeting counted as more than one jam"


def test_a_stopped_robot_that_is_run_into_does_not_lock_nor_the_robot_that_hits_it():
    w = _pair(3.0, 0.0)
    assert w.stats[1]["robot_collisions"] >= 1, "the pair never touched"
    assert w.stats[1]["robot_jams"] == 0 and w.stats[2]["robot_jams"] == 0
    track = _drive_at(w, {1: (-0.1, 0.0)}, 15)
    assert math.dist(track[1][0], track[1][-1]) > 0.02, "the robot that hit a stopped one cannot back off"


def test_without_jam_s_a_head_on_meeting_never_locks():
    w = _pair(0.0, 0.22)
    assert w.stats[1]["robot_collisions"] >= 1 and w.stats[1]["robot_jams"] == 0
    track = _drive_at(w, {1: (-0.1, 0.0), 2: (-0.1, 0.0)}, 15)
    assert math.dist(track[1][0], track[1][-1]) > 0.02, "without a jam the pair cannot back off"


class _Acting:
    """A controller seen only through what it is doing now (``acting_episode``)."""

    def __init__(self, episode=None):
        self.episode = episode

    def acting_episode(self):
        return self.episode


def test_a_knock_is_recorded_with_the_robot_hit_the_lead_of_the_pairs_onset_and_who_yielded():
    w = _head_on(0.22)
    assert w.stats[1]["knocked_loose"] == 1
    t = w.time
    ctrls = {1: _Acting(("too_near_moving", "proceed", 2, t - 0.3)),
             2: _Acting(("too_near_moving", "yield", 1, t - 0.4))}
    rec = knock_record(t, 1, w, ctrls, {(1, 2): t - 0.3, (2, 1): t - 0.4, (1, 9): t - 0.1})
    assert rec["carrier"] == 1 and rec["other"] == 2
    assert rec["lead_s"] == pytest.approx(0.3), "the lead is from the pair's latest too-near onset"
    assert rec["yield_s"] == {"2": pytest.approx(0.4)}, "only the robot that yielded is named"
    late = knock_record(t, 1, w, {1: _Acting(), 2: _Acting(("too_near_moving", "yield", 1, t))}, {(2, 1): t})
    assert late["lead_s"] is None and late["yield_s"] == {}, "what began at the knock's own tick came after it"


def test_knock_context_bins_knocks_by_the_lead_of_the_pairs_onset():
    ks = [{"lead_s": 0.2, "yield_s": {"1": 0.2}}, {"lead_s": 3.0, "yield_s": {}}, {"lead_s": None, "yield_s": {}},
          {"lead_s": 12.0, "yield_s": {"2": 1.0}}]
    assert knock_context(ks) == {"knocked_loose_at_onset": 1, "knocked_loose_unwarned": 2,
                                 "knocked_loose_yielding": 2}


def test_a_trial_records_every_knocked_loose_puck_in_its_context():
    tr = run_trial({"mode": "social", "seed": 0, "minutes": 3})
    n = tr["world_stats"]["knocked_loose"]
    assert n >= 1, "no puck was knocked loose in 3 minutes of seed 0 (the recorder was not exercised)"
    assert len(tr["knocks"]) == n, f"{n} pucks knocked loose, {len(tr['knocks'])} recorded"
    assert all(k["carrier"] != k["other"] and 0 < k["t"] <= 180 for k in tr["knocks"])


def test_a_gentle_touch_keeps_the_puck():
    w = _head_on(0.04)
    assert w.stats[1]["robot_collisions"] >= 1, "the robots never touched"
    assert w.carrying(1) == 0 and w.stats[1]["knocked_loose"] == 0


def test_first_deliveries_count_each_puck_once():
    w = quiet_world(n_robots=1)
    clear_pucks(w, keep=(0,))
    hx0, hy0, hx1, hy1 = w.config["arena"]["home"]
    w.place_robot(1, (hx0 + hx1) / 2 - 0.1, (hy0 + hy1) / 2, 0.0)
    w.place_puck(0, (hx0 + hx1) / 2 - 0.1 + R + 0.05, (hy0 + hy1) / 2)
    w.set_gripper(1, {"grip": "close", "lift": "up"})
    for _ in range(15):
        w.step()
    w.set_gripper(1, {"grip": "open", "lift": "down"})
    w.step()
    assert w.pucks_at_home() == 1 and w.pucks_delivered() == 1
    w.place_puck(0, 3.0, 3.0)
    w.step()
    assert w.pucks_at_home() == 0 and w.pucks_delivered() == 1, "a puck taken out of home is still delivered once"


# --------------------------------------------------------- behaviours: distinct acts

def test_yield_with_no_peer_stops_for_yield_min_s_then_goes_on():
    c = mk(Recorder({"finding_food": "yield"}), yield_min_s=2.0)
    t, _ = run(c, 0.0, 1, sensors(), fix(3.0, 3.0))
    c._fire(t, "finding_food", None)
    t, acts = run(c, t, 19, sensors())
    assert all((a.v, a.w) == (0.0, 0.0) for a in acts), "a yield ended before yield_min_s"
    t, acts = run(c, t, 3, sensors())
    assert acts[-1].v > 0, "the yield never ended"
    assert c.stats["interference_s"]["yield"] == pytest.approx(2.0, abs=0.15)


def test_broadcast_sends_the_robots_own_position():
    c = mk(Recorder({"near_stopped": "broadcast"}))
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 1.5))
    c.food_seen = (3.5, 2.5, t)  # the "food" reading would send this instead
    t, acts = run(c, t, 15, sensors(), rx=[beacon(2, 2.9, 1.5, moving=False)])
    pucks = [sr.unpack(a.radio_tx) for a in acts if a.radio_tx and sr.unpack(a.radio_tx)[0] == sr.PUCK]
    assert pucks, "broadcast sent no puck-location packet"
    f = pucks[0][2]
    assert abs(f["puck_x"] - 2.0) < 0.1 and abs(f["puck_y"] - 1.5) < 0.1


def test_observations_are_recorded_only_by_a_chosen_store():
    pkt = sr.pack(sr.SOCIAL, 2, x=2.5, y=2.0, state=8, episode=sr.encode_episode("too_near_moving", "yield"),
                  reinforcement=4)
    heard = Recorder({"near_moving": "proceed"})
    c = mk(heard)
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    t, _ = run(c, t, 2, sensors(), rx=[(2, pkt)])
    t, _ = run(c, t, 2, sensors(), rx=[beacon(2, 2.9, 2.0, moving=True)])
    assert not [x for x in heard.calls if x[0] == "observe"], "a report was recorded without a store"
    stored = Recorder({"near_moving": "store"})
    c = mk(stored)
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    t, _ = run(c, t, 2, sensors(), rx=[(2, pkt)])
    t, _ = run(c, t, 2, sensors(), rx=[beacon(2, 2.9, 2.0, moving=True)])
    assert ("observe", "too_near_moving", "yield") in stored.calls


def test_store_keeps_a_received_puck_location_and_goes_there_after_the_next_drop():
    pol = Recorder({"receiving_message": "store"})
    c = mk(pol)
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    pk = sr.pack(sr.PUCK, 3, x=2.3, y=2.0, state=8, puck_x=3.5, puck_y=2.6)
    t, _ = run(c, t, 1, sensors(), rx=[(3, pk)])
    assert c.stored_target == pytest.approx((3.5, 2.6), abs=0.03) and c.stored_meta == ("receiving_message", 3)
    ignore = mk(Recorder({"receiving_message": "proceed"}))
    t2, _ = run(ignore, 0.0, 1, sensors(), fix(2.0, 2.0))
    run(ignore, t2, 1, sensors(), rx=[(3, pk)])
    assert ignore.stored_target is None, "proceed kept the location"


# ------------------------------------------------------------------ credit over the radio

def test_vicarious_reinforcement_is_the_progress_of_the_peer_i_interact_with():
    pol = Recorder({"too_near_moving": "yield"})
    c = mk(pol)
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    t, _ = run(c, t, 1, sensors(), rx=[beacon(2, 2.4, 2.0, moving=True)])
    good = (2, sr.pack(sr.BEACON, 2, x=2.4, y=2.0, state=8, seq=2, reinforcement=3))
    stranger = (3, sr.pack(sr.BEACON, 3, x=3.9, y=3.0, state=8, seq=2, reinforcement=-5))
    t, _ = run(c, t, 1, sensors(), rx=[good, stranger])
    v = [x for x in pol.calls if x[0] == "reinforce" and x[3] == "vicarious"]
    assert v == [("reinforce", "too_near_moving", "yield", "vicarious", 1)], v
    assert c.stats["peer_plus"] == 1 and c.stats["peer_minus"] == 0


@pytest.mark.parametrize("per, n", [("beacon", 1), ("signal", 3)])
def test_vicarious_per_signal_gives_one_v_per_net_signal_the_peers_beacon_reports(per, n):
    pol = Recorder({"too_near_moving": "yield"})
    c = mk(pol, vicarious_per=per)
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    t, _ = run(c, t, 1, sensors(), rx=[beacon(2, 2.4, 2.0, moving=True)])
    t, _ = run(c, t, 1, sensors(), rx=[(2, sr.pack(sr.BEACON, 2, x=2.4, y=2.0, state=8, seq=2, reinforcement=3))])
    t, _ = run(c, t, 1, sensors(), rx=[(2, sr.pack(sr.BEACON, 2, x=2.4, y=2.0, state=8, seq=3, reinforcement=-2))])
    v = [x[4] for x in pol.calls if x[0] == "reinforce" and x[3] == "vicarious"]
    assert v == [+1] * n + [-1] * (1 if per == "beacon" else 2), f"vicarious_per {per}: V signs {v}"
    assert all(x[1:3] == ("too_near_moving", "yield") for x in pol.calls if x[0] == "reinforce")


def test_the_beacon_carries_my_net_direct_reinforcement_since_the_last_beacon():
    c = mk(Recorder({}))
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    for _ in range(3):
        c._direct(t, +1, "test")
    c._direct(t, -1, "test")
    t, acts = run(c, t, 12, sensors())
    beacons = [sr.unpack(a.radio_tx)[2] for a in acts if a.radio_tx and sr.unpack(a.radio_tx)[0] == sr.BEACON]
    assert beacons and beacons[0]["reinforcement"] == 2
    assert all(b["reinforcement"] == 0 for b in beacons[1:])


def _using_stored_location(c, t):
    c.stored_target, c.stored_meta = (3.0, 3.0), ("receiving_message", 4)
    c.state, c.backoff_until = "backoff", t - 10.0
    return run(c, t, 1, sensors(), fix(1.0, 1.0))


def test_a_used_location_that_pays_credits_store_and_tells_the_broadcaster():
    pol = Recorder({})
    c = mk(pol)
    t, _ = run(c, 0.0, 1, sensors(), fix(1.0, 1.0))
    t, _ = _using_stored_location(c, t)
    assert c.state == "goto" and c.goto_meta is not None
    c.x, c.y, c.state = 3.1, 3.0, "pickup"
    c.t_state = t
    t, acts = run(c, t, 1, sensors(gripper=HELD, break_beam=[True, True]))
    assert ("reinforce", "receiving_message", "store", "direct", 1) in pol.calls
    t, acts = run(c, t, 25, sensors(gripper=HELD, break_beam=[True, True]))
    credits = [sr.unpack(a.radio_tx)[2] for a in acts if a.radio_tx and sr.unpack(a.radio_tx)[0] == sr.CREDIT]
    assert credits and (credits[0]["to"], credits[0]["outcome"]) == (4, 1)
    assert c.stats["info_paid"] == 1


def test_a_used_location_that_fails_punishes_store():
    pol = Recorder({})
    c = mk(pol, goto_timeout_s=2.0)
    t, _ = run(c, 0.0, 1, sensors(), fix(1.0, 1.0))
    t, _ = _using_stored_location(c, t)
    t, acts = run(c, t, 30, sensors())
    assert ("reinforce", "receiving_message", "store", "direct", -1) in pol.calls
    assert c.goto_meta is None


def test_a_credit_packet_is_vicarious_reinforcement_for_my_broadcast():
    pol = Recorder({"finding_food": "broadcast"})
    c = mk(pol)
    t, _ = run(c, 0.0, 1, sensors(), fix(3.0, 3.0))
    c._fire(t, "finding_food", None)
    for to, n in ((1, 1), (2, 1)):  # addressed to me, then to robot 2 (not mine)
        pkt = sr.pack(sr.CREDIT, 3, x=1.0, y=1.0, state=0, to=to, outcome=1)
        t, _ = run(c, t, 1, sensors(), rx=[(3, pkt)])
    v = [x for x in pol.calls if x[0] == "reinforce" and x[3] == "vicarious"]
    assert v == [("reinforce", "finding_food", "broadcast", "vicarious", 1)]


def test_an_imitated_behaviour_that_pays_credits_the_store_that_recorded_it():
    pol = Recorder({"near_moving": "store", "too_near_moving": "yield"})
    c = mk(pol)
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    pkt = sr.pack(sr.SOCIAL, 2, x=2.9, y=2.0, state=8, episode=sr.encode_episode("too_near_moving", "yield"),
                  reinforcement=4)
    t, _ = run(c, t, 1, sensors(), rx=[(2, pkt)])
    t, _ = run(c, t, 1, sensors(), rx=[beacon(2, 2.9, 2.0, moving=True)])  # near_moving -> store records it
    assert c.imitation_src.get("too_near_moving", (None,))[0] == "yield"
    t, _ = run(c, t, 1, sensors(), rx=[beacon(3, 2.3, 2.0, moving=True)])  # too_near_moving -> yield (imitated)
    c.episode["R"] = 5  # it paid
    c._end_episode(t, "test")
    assert ("reinforce", "near_moving", "store", "direct", 1) in pol.calls


# --------------------------------------------------------------------- measures

def test_presets_name_every_changed_default_and_refuse_unknown_names():
    assert set(PRESETS) >= {"default", "stop7"}
    from robot_nodes.foraging import ForagingParams
    fp = ForagingParams(**preset("stop7")["forage"])
    assert (fp.ir_latency_s, fp.avoid_commit_s, fp.bump_backoff_m) == (0.0, 0.0, 0.0)
    assert (fp.vicarious_target, fp.store_records, fp.broadcast_location, fp.info_credit) == \
        ("peer", "heard", "food", False)
    with pytest.raises(ValueError, match="unknown preset"):
        preset("nope")


def test_ablation_variants_swap_one_rule_at_a_time():
    vs = variants()
    assert vs[0][0] == "desired" and len(vs) == 1 + len(CONDITIONS) * (len(BEHAVIOURS) - 1)
    for name, c, b, pol in vs[1:]:
        assert pol[c] == b != DESIRED_POLICY[c]
        assert all(pol[k] == DESIRED_POLICY[k] for k in CONDITIONS if k != c)


def test_ablation_counts_each_jam_once_though_both_robots_count_it():
    from socbots_tools.forage_ablate import trial_metrics
    tr = {"robots": {"1": {"stats": {"direct_plus": 0, "direct_minus": 0}}}, "drops": 3, "sim_s": 60.0,
          "pucks_delivered": 3, "interference_s": {"avoid": 1.0, "disperse": 0.0, "backoff": 0.0, "contact": 0.0},
          "world_stats": {"robot_collisions": 8, "robot_jams": 6, "knocked_loose": 1}, "knocks": []}
    m = trial_metrics(tr)
    assert m["jams"] == 3.0 and m["collisions"] == 4.0
    assert trial_metrics({**tr, "world_stats": {}})["jams"] == 0.0, "a trial without the count has no jams"


def test_ablation_summary_is_desired_minus_alternative_paired_by_seed():
    rng = np.random.default_rng(1)
    zero = {m: 0.0 for m in METRICS if m != "deliveries_per_min"}
    base = [dict(zero, deliveries_per_min=2.0 + s) for s in range(5)]  # seed effects are large
    res = {"desired": base}
    for name, c, b, _ in variants()[1:]:
        lose = 0.3 if c == "too_near_moving" else 0.0
        res[name] = [dict(x, deliveries_per_min=x["deliveries_per_min"] - lose + rng.normal(0, 0.01)) for x in base]
    s = summarize(res)
    a = s["rules"]["too_near_moving"]["alternatives"]["proceed"]
    assert a["paired_diff_deliveries_per_min"] == pytest.approx(0.3, abs=0.02) and a["paired_se"] < 0.02
    assert s["rules"]["too_near_moving"]["holds"] and not s["rules"]["near_stopped"]["holds"]
    assert s["rules_holding"] == 1


def _ctrl(mode, seed, t80, minutes=30.0):
    return {"mode": mode, "seed": seed, "minutes": minutes, "t80_first_s": t80, "t80_s": t80, "sim_s": 60 * minutes,
            "robots": {"1": {"delivered": 10}}}


def test_control_censors_runs_that_never_reach_80_percent_instead_of_dropping_them():
    # greedy reaches 80 % in every seed at 1000 s; social twice at 500 s and never in three seeds
    trials = [_ctrl("greedy", k, 1000.0) for k in range(5)]
    trials += [_ctrl("social", k, 500.0 if k < 2 else None) for k in range(5)]
    s = summarize_control(trials)
    fd = s["first_delivery"]
    assert fd["social"]["reached_80"] == 2 and fd["social_faster_seeds"] == 2
    assert fd["social"]["t80_censored_mean_s"] == pytest.approx((2 * 500 + 3 * 1800) / 5)
    assert s["social_beats_greedy"] is False, "a mean over the runs that reached 80 % alone would say True"


def test_rule_effects_remove_one_rule_from_the_social_policy_or_add_it_alone_to_greedy_foraging():
    from learner_nodes.social import CONDITIONS
    from socbots_tools.forage_run import rule_effect_policies
    desired = {c: f"b_{c}" for c in CONDITIONS}
    pols = rule_effect_policies(desired)
    assert len(pols) == 2 * len(CONDITIONS)
    for c in CONDITIONS:
        assert pols[f"social_without:{c}"] == {k: v for k, v in desired.items() if k != c}
        assert pols[f"greedy_plus:{c}"] == {c: desired[c]}


def test_rule_effects_are_paired_by_seed_against_their_base_and_censored():
    from socbots_tools.forage_run import summarize_rule_effects
    control = [_ctrl("greedy", k, 1000.0) for k in range(3)] + [_ctrl("social", k, 1200.0) for k in range(3)]
    variants = {"social_without:too_near_moving": [_ctrl("fixed", k, 900.0 + k) for k in range(3)],
                "greedy_plus:too_near_moving": [_ctrl("fixed", k, None if k == 0 else 1100.0) for k in range(3)]}
    e = summarize_rule_effects(control, variants)
    w = e["social_without:too_near_moving"]
    assert w["base"] == "social" and w["paired_seeds"] == 3 and w["faster_than_base_in"] == "3/3 seeds"
    assert w["paired_diff_s"] == pytest.approx(np.mean([900 - 1200, 901 - 1200, 902 - 1200]))
    g = e["greedy_plus:too_near_moving"]
    assert g["base"] == "greedy" and g["faster_than_base_in"] == "0/3 seeds"
    # the run that never reached 80 % counts as the trial length (60 s x minutes), never as missing
    assert g["paired_diff_s"] == pytest.approx(np.mean([1800 - 1000, 100, 100]))


def test_trial_cache_resumes_with_only_the_missing_trials(tmp_path):
    specs = [TrialConfig(mode="greedy", seed=k, minutes=0.05) for k in range(3)]
    first = run_many(specs[:2], workers=1, progress=False, cache_dir=str(tmp_path))
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == sorted(f"{s.key()}.{code_version()}.json" for s in specs[:2])
    mtimes = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    again = run_many(specs, workers=1, progress=False, cache_dir=str(tmp_path))
    assert [a["drops"] for a in again[:2]] == [f["drops"] for f in first]
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir() if p.name in mtimes} == mtimes, \
        "a finished trial was computed again"
    assert len(list(tmp_path.iterdir())) == 3


def test_store_any_keeps_the_stopped_peers_position_as_the_next_trip_goal():
    pol = Recorder({"near_stopped": "store"})
    c = mk(pol, store_locations="any")
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    t, _ = run(c, t, 1, sensors(), rx=[beacon(2, 2.9, 2.0, moving=False)])
    assert c.stored_target == pytest.approx((2.9, 2.0), abs=0.03)
    assert c.stored_meta == ("near_stopped", None), "a beacon has no broadcaster to credit"
    assert mk(Recorder({"near_stopped": "store"})).p.store_locations == "puck"


def _signal_trials(direct_sum) -> list[dict]:
    """Three synthetic trials, 10 choices per cell; ``direct_sum(k, c, b)`` is trial k's summed D of cell (c, b)."""
    return [{"robots": {"1": {"counts": [[10] * 4 for _ in CONDITIONS]}},
             "matrix_by_source": {"direct": {f"{c}:{b}": direct_sum(k, c, b) for c in CONDITIONS for b in BEHAVIOURS}}}
            for k in range(3)]


def test_signals_summary_flags_where_the_desired_choice_earns_most_and_the_rest_earn_nothing():
    from socbots_tools.forage_signals import summarize as sig
    s = sig(_signal_trials(lambda k, c, b: (20 + k) if b == DESIRED_POLICY[c]
                           else (-5 if c == "too_near_moving" else 5)))
    tnm = s["conditions"]["too_near_moving"]
    assert tnm["behaviours"]["yield"]["total"] == pytest.approx(2.1) and tnm["behaviours"]["yield"]["total_se"] > 0
    assert tnm["desired_is_best"] and tnm["alternatives_negative"]
    assert s["desired_best_in"] == 6 and s["alternatives_negative_in"] == 1


def test_new_epoch_restarts_the_timers_and_keeps_the_learning():
    pol = Recorder({"too_near_moving": "yield"})
    c = mk(pol)
    t, _ = run(c, 100.0, 12, sensors(), fix(2.0, 2.0), rx=[beacon(2, 2.4, 2.0, moving=True)])
    assert c.peers and c.episode is not None
    c.new_epoch(0.0)  # a restarted simulator: the clock is back at 0
    assert not c.peers and c.episode is None and c.t_tx < 0
    t, acts = run(c, 0.0, 12, sensors(), fix(2.0, 2.0))
    assert any(a.radio_tx for a in acts), "no radio within 1.2 s of the new clock"


def test_sweep_reports_a_variant_the_parameters_refuse_instead_of_crashing(tmp_path):
    from socbots_tools.forage_sweep import region_grid, run_sweep
    grid = region_grid()
    names = [v["name"] for v in grid["variants"]]
    assert names[0] == "default" and any(n.startswith("sigma_interfere double") for n in names)
    bad = {"variants": [{"name": "too wide", "set": {"forage.sigma_interfere": 1.2}}]}
    out = run_sweep(bad, trials=1, workers=1, progress=False, cache_dir=str(tmp_path), functions=["A_dov"],
                    minutes=0.05)
    assert out["rows"] == [] and "sigma_interfere" in out["invalid"]["too wide"]
    assert not list(tmp_path.iterdir()), "a refused variant was run"


def test_sweep_signals_row_gives_the_margin_of_the_desired_behaviour_over_the_best_alternative():
    from socbots_tools.forage_sweep import signals_row

    def direct(k, c, b):
        if b == DESIRED_POLICY[c]:
            return 20 + k  # desired: 2.0-2.2 per choice
        if c == "too_near_moving" and b == "proceed":
            return 40 - k  # the one condition where an alternative earns more
        return 5
    row = signals_row({"name": "x"}, "A_dov", _signal_trials(direct))
    assert row["desired_best_in"] == 5 and row["trials"] == 3
    tnm = row["margins"]["too_near_moving"]
    assert tnm["best_alternative"] == "proceed" and tnm["diff"] == pytest.approx(2.1 - 3.9) and tnm["z"] < 0
    nm = row["margins"]["near_moving"]
    assert nm["diff"] == pytest.approx(2.1 - 0.5) and nm["z"] > 0


def test_sweep_signals_measure_runs_every_variant_with_uniform_choices(tmp_path):
    from socbots_tools.forage_sweep import format_table, region, run_sweep
    grid = {"variants": [{"name": "default"}, {"name": "act_s 2.5", "set": {"forage.act_s": 2.5}}]}
    out = run_sweep(grid, trials=2, workers=1, progress=False, cache_dir=str(tmp_path), functions=["A_dov"],
                    minutes=1.0, measure="signals")
    assert out["measure"] == "signals" and [r["variant"] for r in out["rows"]] == ["default", "act_s 2.5"]
    for r in out["rows"]:
        assert r["trials"] == 2 and set(r["margins"]) == set(CONDITIONS) and 0 <= r["desired_best_in"] <= 6
        # the exact search under every magnitude, on the row's own trials
        assert set(r["magnitudes"]) == {"A_d", "A_do", "A_dov"}, r.get("magnitudes")
        assert all(0 <= m["most_at_once"] <= 6 and len(m["conditions"]) == m["most_at_once"]
                   for m in r["magnitudes"].values()), r["magnitudes"]
    from socbots_tools.forage_signals import UNIFORM
    want = {f"{TrialConfig(mode='A_dov', seed=i, minutes=1.0, forage=f, learner=dict(UNIFORM)).key()}.{code_version()}.json"
            for f in ({}, {"act_s": 2.5}) for i in range(2)}
    cached = {f.name for f in tmp_path.iterdir()}
    assert cached == want, f"the trials run were not the 2 x 2 uniform-choice trials: missing {want - cached}"
    assert "desired earns the most" in format_table(out) and "criterion" in region(out)
    assert "under any magnitudes: at most" in format_table(out)
    with pytest.raises(ValueError, match="measure"):
        run_sweep(grid, trials=1, functions=["A_dov"], measure="nonsense")


@pytest.mark.parametrize("name", ["mechanisms", "combinations", "hardware", "collisions", "near_misses", "jams"])
def test_built_in_grids_list_only_variants_the_parameters_and_the_arena_schema_accept(name):
    from learner_nodes.social import SocialLearnerParams
    from robot_nodes.foraging import ForagingParams
    from socbots_tools.forage_run import deep_merge
    from socbots_tools.forage_sweep import load_grid, variant_overrides
    grid = load_grid(name)
    names = [v["name"] for v in grid["variants"]]
    assert names[0] == "default" and len(names) == len(set(names)), "variant names must be unique"
    for v in grid["variants"]:
        forage, learner, cfg = variant_overrides(v)
        ForagingParams(**forage)
        SocialLearnerParams(reinforcement="A_dov", **learner)
        load_config(deep_merge(load_config(None), cfg))


def test_combination_grid_is_drawn_from_its_seed_and_combines_disjoint_choices():
    from socbots_tools.forage_sweep import MECHANISM_VARIANTS, combination_grid, region_grid
    a, b = combination_grid(), combination_grid()
    assert a == b, "the same seed drew different combinations"
    assert combination_grid(seed=2)["variants"] != a["variants"]
    singles = {v["name"]: v["set"] for v in [*MECHANISM_VARIANTS, *region_grid()["variants"]] if v.get("set")}
    assert len(a["variants"]) == 41
    for v in a["variants"][1:]:
        parts = v["name"].split(" + ")
        assert 2 <= len(parts) <= 4 and all(p in singles for p in parts), v["name"]
        merged = {}
        for p in parts:
            assert not set(singles[p]) & set(merged), f"{v['name']}: two choices set the same key"
            merged.update(singles[p])
        assert v["set"] == merged and "learner.stability_window_s" not in merged


def test_near_miss_grid_is_every_pair_of_the_near_misses_with_both_settings():
    from socbots_tools.forage_sweep import NEAR_MISSES, near_miss_grid
    grid = near_miss_grid()
    singles = {v["name"]: v["set"] for v in NEAR_MISSES}
    pairs = grid["variants"][1:]
    assert len(pairs) == len(NEAR_MISSES) * (len(NEAR_MISSES) - 1) // 2 == 45
    seen = set()
    for v in pairs:
        a, b = (n for n in singles if v["name"].startswith(n + " + ") or v["name"].endswith(" + " + n))
        assert v["name"] == f"{a} + {b}" or v["name"] == f"{b} + {a}", v["name"]
        assert v["set"] == {**singles[a], **singles[b]}, f"{v['name']}: not both settings"
        seen.add(frozenset((a, b)))
    assert len(seen) == 45, "a pair is missing or repeated"
    assert not any(k.startswith("learner.") for s in singles.values() for k in s), \
        "a learner value in a near miss: the exact search already covers every magnitude"


# ------------------------------------------- interference between two robots, in the world and the basis behaviours

STOP7_AVOID = {k: preset("stop7")["forage"][k] for k in ("ir_latency_s", "avoid_commit_s")}
INTERFERENCE = preset("interference")["forage"]  # the mechanisms on (the default leaves them off)


def _crossing(seed, forage=None, pairing="both_go_on"):
    """A head-on run of ``socbots forage crossings`` (robots 1 and 2 drive 2.4 m through each other's start; with
    ``pairing="parked2"`` robot 2 is stopped halfway instead: robot 1 must get round it), noise-free, the
    interference mechanisms on (preset "interference"), ``forage`` overriding them.
    Returns (the driving robots' arrival times, ``limit_s`` if never; robot-robot collisions)."""
    from socbots_tools.forage_crossings import run_crossing
    cfg = load_config(None)
    cfg["ir"]["noise_sd"], cfg["gripper"]["force_noise"], cfg["robot"]["wheel_speed_noise"] = 0.0, 0.0, 0.0
    r = run_crossing({"cfg": cfg, "forage": {**INTERFERENCE, **(forage or {})}, "angle": 180.0, "offset": 0.0,
                      "leg": 1.2, "limit_s": 60.0, "seed": seed, "pairing": pairing})
    return [t for t in r["arrive_s"] if t is not None], r["collisions"]


def test_with_the_reaction_latency_two_robots_head_on_touch_before_their_avoidance_turns():
    """Reaction latency (``ir_latency_s``): closing at twice the cruise speed, two robots that both go on meet
    before their IR avoidance reacts, and touch more often than without it (stop 7's avoidance). They do not jam:
    both arrive within 40 s either way (before stop 24 this scenario's harness froze robots that read the other's
    fingers as a puck, and the test asserted the 60 s jam that froze them)."""
    mech, stop7 = [], []
    for seed in (0, 1, 2, 3):
        (t_mech, c_mech), (t_stop7, c_stop7) = _crossing(seed), _crossing(seed, forage=STOP7_AVOID)
        mech.append(c_mech)
        stop7.append(c_stop7)
        assert max(t_mech) < 40.0 and max(t_stop7) < 40.0, f"seed {seed}: {t_mech} s, {t_stop7} s: a jam"
    assert min(mech) >= 1 and sum(mech) > sum(stop7) + 4, f"collisions by seed: {mech} with the latency, {stop7} without"


def test_going_round_a_parked_robot_needs_the_avoidance_to_commit():
    """``avoid_commit_s``: after the IR turn the robot drives clear before steering back to its goal; without it,
    a goal straight behind a stopped robot pulls it back into the robot, and it takes more than twice as long to
    get past (in these two seeds it is not past within the minute; alone on the path it takes 10 s)."""
    commit = [_crossing(s, pairing="parked2")[0][0] for s in (0, 1)]
    steer_back = [_crossing(s, forage={"avoid_commit_s": 0.0}, pairing="parked2")[0][0] for s in (0, 1)]
    assert max(commit) < 30.0, f"going round a parked robot took {commit} s"
    assert all(b > 2 * a for a, b in zip(commit, steer_back)), f"{commit} s committed, {steer_back} s steering back"


def test_avoidance_reacts_to_the_ir_reading_of_ir_latency_s_ago():
    clear, wall = sensors(), sensors(ir=[0.1] + [0.4] * 7)
    for lat, ticks in ((0.0, 0), (0.3, 3)):
        c = mk(None, ir_latency_s=lat)
        t, _ = run(c, 0.0, 5, clear, fix(2.0, 2.0))
        t, acts = run(c, t, 6, wall)
        first = next(i for i, a in enumerate(acts) if a.v == 0.0 and a.w != 0.0)
        assert first == ticks, f"latency {lat} s: the avoidance turn began {first} ticks after the obstacle"


def test_avoidance_drives_clear_for_avoid_commit_s_after_its_turn():
    c = mk(None, avoid_commit_s=1.0, ir_latency_s=0.0)
    t, _ = run(c, 0.0, 5, sensors(), fix(2.0, 2.0))
    t, turn = run(c, t, 3, sensors(ir=[0.1] + [0.4] * 7))
    t, after = run(c, t, 12, sensors())
    assert all(a.w != 0.0 and a.v == 0.0 for a in turn)
    assert all(a.w == 0.0 and a.v > 0.0 for a in after[:9]), "the robot steered back before avoid_commit_s"
    assert c.stats["interference_s"]["avoid"] == pytest.approx(1.3, abs=0.15)


def test_a_front_bump_backs_off_bump_backoff_m():
    c = mk(None, bump_backoff_m=0.18, ir_latency_s=0.0)
    t, _ = run(c, 0.0, 5, sensors(), fix(2.0, 2.0))
    t, acts = run(c, t, 1, sensors(bump=[True] + [False] * 7))
    t, more = run(c, t, 30, sensors())
    back = 1 + sum(1 for a in more if a.v < 0)
    assert back * 0.1 * 1.5 * c.p.v_slow == pytest.approx(0.18, abs=0.02), f"backed off for {back} ticks"


def test_part_differences_take_each_source_per_variant_and_count_variants_on_the_same_trials_once():
    from socbots_tools.forage_signals import part_differences

    def conds(dy, vy, dp, vp):
        cell = lambda d, v: {"direct": d, "observational": 0.0, "vicarious": v, "total": d + v}  # noqa: E731
        return {"too_near_moving": {"behaviours": {"yield": cell(dy, vy), "proceed": cell(dp, vp)}}}
    rows = [("default", conds(0.3, 0.3, 1.4, 0.3)), ("grid/default", conds(0.3, 0.3, 1.4, 0.3)),
            ("grid/a", conds(1.0, 0.9, 1.2, 0.1)), ("grid/b", conds(0.2, 0.0, 0.4, 0.5))]
    d = part_differences(rows, "too_near_moving", "yield", "proceed")
    assert d["n"] == 3, f"the two rows of the same trials were not counted once: {d['rows']}"
    assert [r["variant"] for r in d["rows"]] == ["default", "grid/a", "grid/b"]
    assert d["direct"] == {"median": pytest.approx(-0.2), "min": pytest.approx(-1.1), "max": pytest.approx(-0.2)}
    assert d["vicarious"]["median"] == pytest.approx(0.0) and d["vicarious"]["max"] == pytest.approx(0.8)
    assert d["a_ahead_on_direct_plus_vicarious"] == 1, "only grid/a has yield ahead on D + V (-0.2 + 0.8)"
