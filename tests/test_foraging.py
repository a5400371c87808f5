"""Foraging controller core (robot_nodes.foraging) on synthetic sensor bundles, and the radio layouts. Seconds."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from learner_nodes.social import (BEHAVIOURS, CONDITIONS, SocialLearner, SocialLearnerParams, greedy_policy,
                                  social_policy)
from msgs_json import codec
from msgs_json.radio import RadioPacketError, layouts_table
from msgs_json import forage_radio as sr
from robot_nodes.foraging import Action, ForagingController, ForagingParams

DT = 0.1


def sensors(**kw):
    s = dict(robot=1, stamp=0.0, seq=0, ir=[0.4] * 8, ir_gripper=[0.4, 0.4], bump=[False] * 8,
             break_beam=[False, False], gripper=dict(position=1.0, height=0.0, force=[0.0, 0.0]),
             motor_current=[0.1, 0.1], wheel_speed=[0.0, 0.0], battery=dict(voltage=12.0, current=0.5))
    for k, v in kw.items():
        s[k] = v
    return s


def fix(x, y, th=0.0):
    return {"x": x, "y": y, "theta": th, "cov": [0.01, 0.01, 0.01]}


def beacon(pid, x, y, moving=True, behaviour=None):
    return (pid, sr.pack(sr.BEACON, pid, x=x, y=y, state=sr.encode_state(behaviour, moving, False, False, False),
                         seq=1, reinforcement=0))


class Recorder:
    """A Policy that records calls and answers from a mapping."""

    def __init__(self, mapping=None):
        self.mapping = mapping or {}
        self.calls = []

    def choose(self, condition, t):
        self.calls.append(("choose", condition, t))
        return self.mapping.get(condition)

    def reinforce(self, condition, behaviour, source, sign, t):
        self.calls.append(("reinforce", condition, behaviour, source, sign))
        return 5 * sign

    def observe(self, condition, behaviour, t):
        self.calls.append(("observe", condition, behaviour))


def mk(policy=None, **kw):
    p = ForagingParams(**kw)
    return ForagingController(1, p, np.random.default_rng(0), policy)


def run(c, t0, n, s, pos=None, rx=None):
    """n ticks from t0 with the same sensors; pos/rx only on the first tick. Returns (t, actions)."""
    acts = []
    t = t0
    for i in range(n):
        acts.append(c.step(t, s, pos if i == 0 else None, rx if i == 0 else None))
        t = round(t + DT, 6)
    return t, acts


# ---------------------------------------------------------------- radio layouts
@settings(max_examples=200, deadline=None)
@given(sender=st.integers(1, 15), x=st.floats(0, 12.75), y=st.floats(0, 12.75),
       beh=st.sampled_from((None,) + BEHAVIOURS), moving=st.booleans(), carrying=st.booleans(),
       home=st.booleans(), asleep=st.booleans(), px=st.floats(0, 12.75), py=st.floats(0, 12.75),
       ci=st.integers(0, 5), bi=st.integers(0, 3), r=st.integers(-128, 127), seq=st.integers(0, 255))
def test_radio_layouts_round_trip(sender, x, y, beh, moving, carrying, home, asleep, px, py, ci, bi, r, seq):
    state = sr.encode_state(beh, moving, carrying, home, asleep)
    for name, extra in ((sr.BEACON, dict(seq=seq, reinforcement=r)), (sr.PUCK, dict(puck_x=px, puck_y=py)),
                        (sr.SOCIAL, dict(episode=sr.encode_episode(CONDITIONS[ci], BEHAVIOURS[bi]),
                                         reinforcement=r)),
                        (sr.CREDIT, dict(to=sender, outcome=max(-1, min(1, r))))):
        pkt = sr.pack(name, sender, x=x, y=y, state=state, **extra)
        assert len(pkt) == 6
        got_name, got_sender, f = sr.unpack(pkt)
        assert (got_name, got_sender) == (name, sender)
        assert abs(f["x"] - x) <= 0.025 + 1e-9 and abs(f["y"] - y) <= 0.025 + 1e-9
        assert sr.decode_state(int(f["state"])) == {"behaviour": beh, "moving": moving, "carrying": carrying,
                                                     "at_home": home, "asleep": asleep}
        if name in (sr.SOCIAL, sr.BEACON):
            assert f["reinforcement"] == r
        if name == sr.SOCIAL:
            assert sr.decode_episode(int(f["episode"])) == (CONDITIONS[ci], BEHAVIOURS[bi])
        if name == sr.CREDIT:
            assert (f["to"], f["outcome"]) == (sender, max(-1, min(1, r)))
        if name == sr.PUCK:
            assert abs(f["puck_x"] - px) <= 0.025 + 1e-9


def test_radio_layouts_reject_out_of_range_and_are_documented():
    with pytest.raises(RadioPacketError):
        sr.pack(sr.BEACON, 1, x=13.0, y=0, state=0, seq=0, reinforcement=0)
    with pytest.raises(RadioPacketError):
        sr.pack(sr.SOCIAL, 1, x=0, y=0, state=0, episode=0, reinforcement=200)
    with pytest.raises(ValueError):
        sr.decode_episode(0x70)
    assert sr.clamp_pos(-1.0) == 0.0 and sr.clamp_pos(99.0) == sr.POS_MAX and sr.clamp_pos(float("nan")) == 0.0
    table = layouts_table()
    for name in (sr.BEACON, sr.PUCK, sr.SOCIAL):
        assert f"{name} (type" in table


# ------------------------------------------------------------------- FSM
def test_search_approach_pickup_home_transitions_and_finding_food():
    pol = Recorder({"finding_food": "broadcast"})
    c = mk(pol)
    t, acts = run(c, 0.0, 3, sensors(), fix(3.0, 2.0))
    assert c.state == "search" and acts[-1].v > 0
    # the tips see something the top IR does not: a puck
    t, acts = run(c, t, 1, sensors(ir_gripper=[0.12, 0.10], ir=[0.4] * 8))
    assert c.state == "approach", c.state
    t, acts = run(c, t, 1, sensors(ir_gripper=[0.05, 0.05], break_beam=[True, True]))
    assert c.state == "pickup"
    t, acts = run(c, t, 2, sensors(ir_gripper=[0.05, 0.05], break_beam=[True, True]))
    assert c.grip_cmd == {"grip": "close", "lift": "down"}  # close on the floor first
    t, acts = run(c, t, 1, sensors(break_beam=[True, True], gripper=dict(position=0.67, height=0.0, force=[3.0, 3.0])))
    assert c.grip_cmd == {"grip": "close", "lift": "up"} and c.state == "pickup"
    held = dict(position=0.67, height=1.0, force=[3.0, 3.0])
    t, acts = run(c, t, 1, sensors(break_beam=[True, True], gripper=held))
    assert c.state == "home" and c.carrying
    assert ("choose", "finding_food", pytest.approx(t - DT)) in pol.calls
    ev = [e["event"] for e in acts[0].events]
    assert "puck_grasped" in ev and "social_condition" in ev
    for e in acts[0].events:
        codec.validate("experiment_event", e)
    # the broadcast goes out in the next radio slot, ahead of the beacon
    sent = [a.radio_tx for a in run(c, t, 12, sensors(break_beam=[True, True], gripper=held))[1] if a.radio_tx]
    assert sent and sr.unpack(sent[0])[0] == sr.PUCK
    _, _, f = sr.unpack(sent[0])
    assert f["puck_x"] == pytest.approx(3.0, abs=0.06)


def test_home_drop_backoff_then_goto_stored_location():
    pol = Recorder({"receiving_message": "store"})
    c = mk(pol)
    held = dict(position=0.3, height=1.0, force=[3.0, 3.0])
    c.carrying, c.state = True, "home"
    t, _ = run(c, 0.0, 1, sensors(gripper=held, break_beam=[True, True]), fix(2.0, 2.0, math.pi))
    # a peer tells where food is
    pkt = sr.pack(sr.PUCK, 2, x=3.4, y=2.5, state=0, puck_x=3.5, puck_y=2.6)
    t, _ = run(c, t, 1, sensors(gripper=held, break_beam=[True, True]), rx=[(2, pkt)])
    assert c.stored_target == pytest.approx((3.5, 2.6), abs=0.03)
    assert c.state == "home"
    # arrive home
    t, _ = run(c, t, 1, sensors(gripper=held, break_beam=[True, True]), fix(0.6, 0.6))
    assert c.state == "drop"
    t, _ = run(c, t, 1, sensors(gripper=dict(position=1.0, height=0.0, force=[0, 0])))
    assert c.state == "backoff" and c.delivered == 1 and not c.carrying
    t, acts = run(c, t, 45, sensors())
    assert c.state == "goto" and c.goto_target == pytest.approx((3.5, 2.6), abs=0.03)
    assert c.stored_target is None


def test_too_near_moving_peer_yield_stops_until_clear():
    c = mk(social_policy())
    t, _ = run(c, 0.0, 2, sensors(), fix(2.0, 2.0))
    t, acts = run(c, t, 1, sensors(), rx=[beacon(2, 2.4, 2.0, moving=True)])
    assert c.episode is not None and c.episode["c"] == "too_near_moving" and c.episode["b"] == "yield"
    assert (acts[0].v, acts[0].w) == (0.0, 0.0)
    assert acts[0].behaviour.endswith(":yield")
    t, acts = run(c, t, 5, sensors())
    assert all((a.v, a.w) == (0.0, 0.0) for a in acts)
    # the peer moves away: the robot goes on once it has yielded yield_min_s
    t, acts = run(c, t, 2, sensors(), rx=[beacon(2, 3.5, 2.0, moving=True)])
    assert all((a.v, a.w) == (0.0, 0.0) for a in acts), "left before yield_min_s"
    t, acts = run(c, t, 15, sensors(), rx=[beacon(2, 3.5, 2.0, moving=True)])
    assert acts[-1].v > 0


@pytest.mark.parametrize("reflex", [False, True], ids=["stands-still", "bump-reflex"])
def test_a_yielder_that_is_bumped_backs_off_only_with_yield_bump_reflex(reflex):
    c = mk(social_policy(), yield_bump_reflex=reflex)
    t, _ = run(c, 0.0, 2, sensors(), fix(2.0, 2.0))
    t, acts = run(c, t, 1, sensors(), rx=[beacon(2, 2.4, 2.0, moving=True)])
    assert c.episode["b"] == "yield" and (acts[0].v, acts[0].w) == (0.0, 0.0)
    front_left = [True, True] + [False] * 6  # the peer's body presses the front-left of the strip
    t, acts = run(c, t, 1, sensors(bump=front_left))
    if reflex:
        assert acts[0].v < 0 and acts[0].w < 0, f"a bumped yielder did not back off turning right: {acts[0]}"
    else:
        assert (acts[0].v, acts[0].w) == (0.0, 0.0), f"the yielder moved although the reflex is off: {acts[0]}"
    t, acts = run(c, t, 15, sensors())  # the back-off over, the yield holds again while the peer stays near
    assert (acts[-1].v, acts[-1].w) == (0.0, 0.0) and c.episode["b"] == "yield", acts[-1]


@pytest.mark.parametrize("mode, expect", [("off", []), ("signed", [+1, -1, +1]), ("strict", [+1, -1, -1, +1])])
def test_interference_progress_rewards_getting_clear_of_the_nearest_peer(mode, expect):
    """forage.interference_progress: over each progress period begun inside sigma_interfere, the distance to the
    nearest peer grew (+, leaving the range too), shrank (-), or ("strict") stayed (-); then, out of range, nothing.
    It goes to the open social episode like any direct signal."""
    pol = Recorder({"too_near_moving": "yield"})
    c = mk(pol, interference_progress=mode)
    t, _ = run(c, 0.0, 2, sensors(), fix(2.0, 2.0))
    t, _ = run(c, t, 10, sensors(), rx=[beacon(2, 2.40, 2.0)])  # too near, moving: the robot yields in place
    assert c.episode is not None and c.episode["b"] == "yield"
    # the peer moves away, comes back, stays, leaves for beyond sigma_observe (a new condition would end the
    # episode), stays out (radio positions: 0.05 m steps)
    for x in (2.55, 2.40, 2.40, 3.30, 3.45):
        t, _ = run(c, t, 10, sensors(), rx=[beacon(2, x, 2.0)])
    direct = [x[4] for x in pol.calls if x[0] == "reinforce" and x[3] == "direct"]
    assert direct == expect, f"{mode}: direct signals {direct}, expected {expect}"
    assert all(x[1:3] == ("too_near_moving", "yield") for x in pol.calls if x[0] == "reinforce")


def test_too_near_stopped_peer_social_proceeds_and_greedy_disperses():
    for pol, expect_ep in ((social_policy(), "proceed"), (greedy_policy(), None)):
        c = mk(pol)
        t, _ = run(c, 0.0, 2, sensors(), fix(2.0, 2.0, 0.0))
        t, acts = run(c, t, 1, sensors(), rx=[beacon(2, 2.4, 2.0, moving=False)])
        if expect_ep:
            assert c.episode["b"] == expect_ep and acts[0].v > 0.1
        else:
            assert c.episode is None
            assert c.stats["conditions"]["too_near_stopped"] == 1
            assert acts[0].v < 0.1 and abs(acts[0].w) > 1.0  # turns away from the peer ahead


def test_moving_toward_counts_a_peer_as_moving_only_while_it_comes_toward_me():
    """forage.moving_toward: the peer's displacement between its last two beacons, projected on the line to me."""
    for start, then, expect in (((3.4, 2.0), (2.5, 2.0), "too_near_moving"),    # 0.9 m toward me in 1 s
                                ((1.8, 2.6), (2.5, 2.0), "too_near_stopped"),   # coming from the far side: away
                                ((2.4, 1.0), (2.4, 2.0), "too_near_stopped")):  # across my line of sight
        pol = Recorder()
        c = mk(pol, moving_toward=True, condition_refractory_s=8.0)
        t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
        t, _ = run(c, t, 1, sensors(), rx=[beacon(2, *start, moving=True)])
        t, _ = run(c, t, 9, sensors())
        t, _ = run(c, t, 1, sensors(), rx=[beacon(2, *then, moving=True)])
        fired = [x[1] for x in pol.calls if x[0] == "choose"]
        assert fired and fired[-1] == expect, f"peer {start} -> {then}: fired {fired}, expected {expect} last"
    plain = Recorder()  # the default: the peer's own moving flag alone
    c = mk(plain)
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    t, _ = run(c, t, 1, sensors(), rx=[beacon(2, 2.4, 2.4, moving=True)])
    assert [x[1] for x in plain.calls if x[0] == "choose"] == ["too_near_moving"]


@pytest.mark.parametrize("extrapolate", [False, True])
def test_peer_extrapolate_carries_a_peer_on_at_its_radio_velocity_between_packets(extrapolate):
    """forage.peer_extrapolate: a peer heard 1.0 m away, then 0.7 m a second later (0.3 m/s toward me), is inside
    sigma_interfere (0.6 m) 0.5 s after the second packet only if carried on, for peer_extrapolate_max_s at most."""
    pol = Recorder()
    c = mk(pol, peer_extrapolate=extrapolate, peer_extrapolate_max_s=1.5)
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    t, _ = run(c, t, 1, sensors(), rx=[beacon(2, 3.0, 2.0)])
    t, _ = run(c, t, 9, sensors())
    t, _ = run(c, t, 1, sensors(), rx=[beacon(2, 2.7, 2.0)])
    assert [x[1] for x in pol.calls if x[0] == "choose"] == ["near_moving"]
    t, _ = run(c, t, 5, sensors())  # 0.5 s after the second packet, no packet since
    assert c._dist_to(c.peers[2]) == pytest.approx(0.55 if extrapolate else 0.7, abs=0.02)
    fired = [x[1] for x in pol.calls if x[0] == "choose"]
    assert fired == (["near_moving", "too_near_moving"] if extrapolate else ["near_moving"]), fired
    t, _ = run(c, t, 15, sensors())  # 2.0 s after it: carried on for 1.5 s, no further
    assert c._dist_to(c.peers[2]) == pytest.approx(0.25 if extrapolate else 0.7, abs=0.02)


def test_observe_range_conditions_and_refractory():
    pol = Recorder({"near_moving": "store", "near_stopped": "proceed"})
    c = mk(pol, sigma_observe=1.2, sigma_interfere=0.6, condition_refractory_s=8.0)
    t, _ = run(c, 0.0, 1, sensors(), fix(1.0, 1.0))
    t, _ = run(c, t, 1, sensors(), rx=[beacon(3, 1.9, 1.0, moving=True)])
    assert [x[1] for x in pol.calls if x[0] == "choose"] == ["near_moving"]
    t, _ = run(c, t, 1, sensors(), rx=[beacon(3, 1.9, 1.0, moving=False)])
    assert [x[1] for x in pol.calls if x[0] == "choose"][-1] == "near_stopped"
    # back to moving within the refractory period: not fired again
    t, _ = run(c, t, 1, sensors(), rx=[beacon(3, 1.9, 1.0, moving=True)])
    assert [x[1] for x in pol.calls if x[0] == "choose"].count("near_moving") == 1
    # a far peer fires nothing
    t, _ = run(c, t, 1, sensors(), rx=[beacon(4, 3.9, 3.0, moving=True)])
    assert len([x for x in pol.calls if x[0] == "choose"]) == 2


@pytest.mark.parametrize("ranges, fired", [("exclusive", ["too_near_moving", "near_moving", "near_stopped"]),
                                            ("nested", ["too_near_moving", "near_stopped"])])
def test_a_peer_leaving_the_interference_range_fires_near_only_with_exclusive_ranges(ranges, fired):
    pol = Recorder({"too_near_moving": "yield"})
    c = mk(pol, sigma_observe=1.2, sigma_interfere=0.6, condition_refractory_s=0.0, condition_ranges=ranges)
    t, _ = run(c, 0.0, 1, sensors(), fix(1.0, 1.0))
    t, _ = run(c, t, 1, sensors(), rx=[beacon(3, 1.4, 1.0, moving=True)])  # appears too near, moving
    t, _ = run(c, t, 1, sensors(), rx=[beacon(3, 1.9, 1.0, moving=True)])  # leaves sigma_interfere, still moving
    t, _ = run(c, t, 1, sensors(), rx=[beacon(3, 1.9, 1.0, moving=False)])  # stops there: near a stopped agent
    assert [x[1] for x in pol.calls if x[0] == "choose"] == fired


def test_direct_reinforcement_goes_to_last_social_behaviour_and_social_packet_reports_it():
    pol = Recorder({"too_near_moving": "yield"})
    c = mk(pol, credit_window_s=10.0)
    c.carrying, c.state = True, "home"
    held = dict(position=0.3, height=1.0, force=[3.0, 3.0])
    s = sensors(gripper=held, break_beam=[True, True])
    t, _ = run(c, 0.0, 1, s, fix(3.0, 3.0, math.pi))
    t, _ = run(c, t, 1, s, rx=[beacon(2, 3.3, 3.0)])
    assert c.episode["b"] == "yield"
    # peer gone, robot drives home: distance shrinks each second by the fixes
    sent = []
    for k in range(1, 12):
        t, acts = run(c, t, 10, s, fix(3.0 - 0.2 * k, 3.0 - 0.2 * k, -2.35), rx=[beacon(2, 4.4, 3.0)])
        sent += [a.radio_tx for a in acts if a.radio_tx]
    rein = [x for x in pol.calls if x[0] == "reinforce"]
    assert rein and all(x[1:4] == ("too_near_moving", "yield", "direct") for x in rein)
    assert sum(x[4] for x in rein) > 0
    socials = [sr.unpack(p) for p in sent if sr.unpack(p)[0] == sr.SOCIAL]
    assert socials, "the episode end was never broadcast"
    _, _, f = socials[0]
    assert sr.decode_episode(int(f["episode"])) == ("too_near_moving", "yield") and f["reinforcement"] > 0


LEGACY_V = dict(store_records="heard", vicarious_target="peer")  # the stop-7 reading (preset "stop7")


def test_peer_social_packet_gives_observation_and_vicarious_reinforcement():
    lrn = SocialLearner(1, SocialLearnerParams(reinforcement="A_dov"), np.random.default_rng(0))
    c = ForagingController(1, ForagingParams(**LEGACY_V), np.random.default_rng(0), lrn)
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    pkt = sr.pack(sr.SOCIAL, 2, x=2.8, y=2.0, state=0, episode=sr.encode_episode("too_near_moving", "yield"),
                  reinforcement=15)
    run(c, t, 1, sensors(), rx=[(2, pkt)])
    assert lrn.observed["too_near_moving"][0] == "yield"
    assert lrn.matrix[CONDITIONS.index("too_near_moving"), BEHAVIOURS.index("yield")] == 2  # gamma 0.2 * v 10
    # a far peer's report is neither observed nor shared
    lrn2 = SocialLearner(1, SocialLearnerParams(reinforcement="A_dov"), np.random.default_rng(0))
    c2 = ForagingController(1, ForagingParams(**LEGACY_V), np.random.default_rng(0), lrn2)
    t, _ = run(c2, 0.0, 1, sensors(), fix(0.5, 0.5))
    run(c2, t, 1, sensors(), rx=[(2, pkt)])
    assert not lrn2.observed and not lrn2.matrix.any()


def test_night_goes_home_sleeps_and_resumes_at_day():
    c = mk(social_policy(), day_length_s=100.0, night_length_s=50.0)
    t, _ = run(c, 99.5, 7, sensors(), fix(3.0, 3.0))
    assert c.state == "night_home"
    t, _ = run(c, t, 1, sensors(), fix(0.6, 0.6))
    assert c.state == "sleep"
    t, acts = run(c, t, 10, sensors())
    assert all((a.v, a.w) == (0.0, 0.0) for a in acts)
    # no social conditions at night
    t, _ = run(c, t, 1, sensors(), rx=[beacon(2, 0.8, 0.6, moving=False)])
    assert c.stats["conditions"]["too_near_stopped"] == 0
    t, acts = run(c, 150.0, 2, sensors())
    assert c.state == "search" and acts[-1].v > 0


def test_radio_rate_limit_and_bad_packets_never_crash():
    c = mk(Recorder({c: "broadcast" for c in CONDITIONS}))
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    sends = []
    bad = [(2, b"\x00\x01"), (2, b"\xf1\x00\x00\x00\x00\x00"), (2, "nonsense"),
           (2, sr.pack(sr.SOCIAL, 2, x=1, y=1, state=0, episode=0x70, reinforcement=0))]
    for k in range(100):
        rx = bad if k % 10 == 0 else [beacon(2 + k % 3, 2.3, 2.0, moving=bool(k % 2))]
        a = c.step(t, sensors(), None, rx)
        if a.radio_tx:
            sends.append(t)
            assert len(a.radio_tx) == 6
        t = round(t + DT, 6)
    assert c.stats["radio_bad"] >= 30
    assert len(sends) >= 9
    assert all(b - a >= 1.0 - 1e-6 for a, b in zip(sends, sends[1:]))


def test_no_pose_yet_is_safe():
    c = mk(social_policy())
    a = c.step(0.0, sensors(), None, [beacon(2, 0.5, 0.5)])
    assert isinstance(a, Action) and a.radio_tx is None and math.isfinite(a.v)


def test_vicarious_own_variant_credits_my_behaviour_with_that_peer():
    pol = Recorder({"too_near_moving": "yield"})
    c = mk(pol, vicarious_target="own")
    t, _ = run(c, 0.0, 1, sensors(), fix(2.0, 2.0))
    t, _ = run(c, t, 1, sensors(), rx=[beacon(2, 2.4, 2.0, moving=True)])
    pkt = sr.pack(sr.SOCIAL, 2, x=2.4, y=2.0, state=0, episode=sr.encode_episode("too_near_moving", "proceed"),
                  reinforcement=-7)
    run(c, t, 1, sensors(), rx=[(2, pkt)])
    assert ("reinforce", "too_near_moving", "yield", "vicarious", -1) in pol.calls
    # a report from a robot I had no episode with is not shared
    pkt3 = sr.pack(sr.SOCIAL, 3, x=2.4, y=2.2, state=0, episode=sr.encode_episode("near_moving", "store"),
                   reinforcement=9)
    run(c, t + 1, 1, sensors(), rx=[(3, pkt3)])
    assert not [x for x in pol.calls if x[0] == "reinforce" and x[4] == 1 and x[3] == "vicarious"]
    with pytest.raises(ValueError, match="vicarious_target"):
        ForagingParams(vicarious_target="all")


def test_headless_trial_is_deterministic_and_reports_what_the_cli_needs():
    from socbots_tools.forage_run import run_trial, summarize_learning
    from socbots_tools.trial import TrialConfig
    spec = dict(mode="A_dov", seed=3, minutes=0.5, record_every_s=5.0)
    a, b = run_trial(TrialConfig(**spec)), run_trial(TrialConfig(**spec))
    for k in ("curve", "rule_learned_s", "policy_fraction", "events", "episode_direct"):
        assert a[k] == b[k], f"{k} differs between two runs with the same seed"
    assert [a["robots"][r]["matrix"] for r in a["robots"]] == [b["robots"][r]["matrix"] for r in b["robots"]]
    assert set(a["rule_learned_s"]) == set(CONDITIONS) and isinstance(a["converged"], bool)
    assert a["world_stats"]["radio_dropped_rate"] == 0, "the controller broke the 1 Hz radio budget"
    assert a["world_stats"]["radio_sent"] > 0
    s = summarize_learning([a, b])
    assert 0.0 <= s["converged_fraction"] <= 1.0


def test_forage_control_cli_reports_time_to_80_percent_per_seed_censored(spawns):
    """`socbots forage control --json`: per policy and seed the time to 80 % (or None), censored means, paired wins."""
    import json
    import subprocess
    from graph import SOCBOTS
    from msgs_json.rosenv import child_env
    out = subprocess.run([SOCBOTS, "forage", "control", "--seeds", "2", "--minutes", "1", "--seed", "3", "--out", "",
                          "--json", "--quiet", "--workers", "1"], capture_output=True, text=True, timeout=300,
                         env=child_env())
    assert out.returncode == 0, out.stderr[-2000:]
    s = json.loads(out.stdout)["summary"]
    for label in ("first_delivery", "at_home"):
        for policy in ("greedy", "social"):
            g = s[label][policy]
            assert g["n"] == 2 and g["seeds"] == [3, 4] and len(g["t80_s"]) == 2, (label, policy, g)
            reached = [x for x in g["t80_s"] if x is not None]
            assert g["reached_80"] == len(reached)
            # a run that never got to 80 % counts as the trial length (60 s), never as missing
            expect = (sum(reached) + 60.0 * (2 - len(reached))) / 2
            assert abs(g["t80_censored_mean_s"] - expect) < 1e-6, (g, expect)
        assert s[label]["paired_seeds"] == 2 and s[label]["social_faster_in"].endswith("/2 seeds")


def test_forage_control_cli_rule_effects_give_every_rule_removed_and_added_alone(spawns, tmp_path):
    """`socbots forage control --rule-effects`: per condition, the social policy without it and greedy foraging
    with it alone, each paired by seed against its base; and a table in the report."""
    import json
    import subprocess
    from graph import SOCBOTS
    from learner_nodes.social import CONDITIONS
    from msgs_json.rosenv import child_env
    out = subprocess.run([SOCBOTS, "forage", "control", "--seeds", "2", "--minutes", "0.5", "--seed", "3", "--out",
                          str(tmp_path), "--json", "--quiet", "--workers", "2", "--rule-effects"],
                         capture_output=True, text=True, timeout=300, env=child_env())
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout)
    e = res["summary"]["rule_effects"]
    assert sorted(e) == sorted([f"social_without:{c}" for c in CONDITIONS] + [f"greedy_plus:{c}" for c in CONDITIONS])
    for name, v in e.items():
        assert v["paired_seeds"] == 2 and v["base"] == ("social" if name.startswith("social_") else "greedy"), v
        assert v["paired_diff_s"] is not None and v["paired_se_s"] is not None, (name, v)
    assert {t["mode"] for t in res["trials"]} == {"greedy", "social"}, "the variants' trials mixed into the control's"
    assert "Rule by rule (`--rule-effects`)" in (tmp_path / "report.md").read_text()


def test_forage_ablate_cli_reports_each_alternative_paired_by_seed(spawns, tmp_path):
    """`socbots forage ablate --json`: per swapped rule, every alternative with its paired difference and SE."""
    import json
    import subprocess
    from graph import SOCBOTS
    from msgs_json.rosenv import child_env
    out = subprocess.run([SOCBOTS, "forage", "ablate", "--seeds", "2", "--minutes", "0.3", "--conditions",
                          "too_near_moving", "--out", str(tmp_path / "ab"), "--json", "--quiet", "--workers", "1"],
                         capture_output=True, text=True, timeout=300, env=child_env())
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout)
    assert list(res["rules"]) == ["too_near_moving"], "only the swapped rule is reported"
    r = res["rules"]["too_near_moving"]
    assert r["desired"] == "yield" and sorted(r["alternatives"]) == ["broadcast", "proceed", "store"]
    for a in r["alternatives"].values():
        assert isinstance(a["paired_diff_deliveries_per_min"], float) and a["paired_se"] >= 0
    assert len(list((tmp_path / "ab" / "trials").iterdir())) == 2 * 4, "every variant x seed trial is kept"
