"""``socbots forage encounters``: the judge's record of what a social choice does to the two robots that meet."""
from __future__ import annotations

import json
import math
import subprocess

import pytest

from socbots_tools.encounter_log import FIELDS, FORMAT, PAIR_S, EncounterLog, collision_course, lead
from socbots_tools.forage_encounters import format_joint, format_table, summarize
from socbots_tools.trial import TrialConfig


def _body(x, y, theta, v):
    return {"x": x, "y": y, "theta": theta, "v": v, "w": 0.0}


def test_collision_course_needs_closing_centres_that_come_within_the_distance_in_time():
    assert collision_course(_body(0, 0, 0.0, 0.2), _body(2, 0, math.pi, 0.2), 0.3), "head-on"
    assert not collision_course(_body(0, 0, math.pi, 0.2), _body(2, 0, 0.0, 0.2), 0.3), "moving apart"
    assert not collision_course(_body(0, 0, 0.0, 0.2), _body(0, 1, 0.0, 0.2), 0.3), "side by side, parallel"
    assert not collision_course(_body(0, 0, 0.0, 0.2), _body(2, 0.5, math.pi, 0.2), 0.3), "passing 0.5 m apart"
    assert not collision_course(_body(0, 0, 0.0, 0.05), _body(4, 0, math.pi, 0.05), 0.3), "meet after 5 s"
    assert collision_course(_body(0, 0, 0.0, 0.2), _body(1.0, 0, 0.0, 0.0), 0.3), "driving into a stopped robot"


def test_the_robot_that_reaches_the_crossing_point_of_the_two_paths_first_leads():
    me = _body(0, 0, 0.0, 0.2)                                          # along +x, 5 s from x = 1
    up = math.pi / 2
    assert lead(me, _body(1, -0.5, up, 0.2)) == "peer", "the peer crosses my path 2.5 s before I get there"
    assert lead(me, _body(1, -2.0, up, 0.2)) == "me", "the peer is 10 s from it"
    assert lead(me, _body(1, -1.0, up, 0.2)) == "neither", "both 5 s from it: a tie"
    assert lead(me, _body(1, 0.3, up, 0.2)) == "peer", "the peer has crossed my path already"
    assert lead(me, _body(-0.3, -1.0, up, 0.2)) == "me", "I have crossed the peer's path already"
    assert lead(me, _body(-0.3, 0.3, up, 0.2)) == "neither", "both past the point: diverging"
    assert lead(me, _body(2, 0.1, math.pi, 0.2)) == "neither", "head-on"
    assert lead(me, _body(0.5, 0.0, 0.0, 0.2)) == "peer" and lead(me, _body(-0.5, 0.0, 0.0, 0.2)) == "me", "one behind"
    assert lead(me, _body(0.05, 0.5, 0.0, 0.2)) == "neither", "side by side"
    assert lead(me, _body(1, -0.5, up, 0.01)) == "neither", "the peer is not going anywhere"
    assert lead(_body(0, 0, math.pi, -0.2), _body(1, -0.5, up, 0.2)) == "peer", "backing up along +x is going +x"


def test_who_leads_is_the_same_judgement_from_either_robot():
    rng = __import__("numpy").random.default_rng(7)
    mirror = {"peer": "me", "me": "peer", "neither": "neither"}
    for _ in range(20000):
        a = _body(*rng.uniform(0, 1, 2), rng.uniform(-math.pi, math.pi), rng.choice([-1, 1]) * rng.uniform(0, 0.3))
        b = _body(*rng.uniform(0, 1, 2), a["theta"] + rng.normal(0, 0.3), rng.choice([-1, 1]) * rng.uniform(0, 0.3))
        assert lead(b, a) == mirror[lead(a, b)], (a, b, lead(a, b), lead(b, a))


class _Ctrl:
    def __init__(self):
        self.stats = {"direct_plus": 0, "direct_minus": 0, "interference_s": {"avoid": 0.0, "yield": 0.0}}
        self.recent_eps: list[tuple] = []


class _World:
    def __init__(self, poses):
        self.poses = poses
        self.stats = {rid: {"robot_collisions": 0} for rid in poses}

    def ground_truth(self, rid):
        return self.poses[rid]


def _onset(log, t, rid, peer, b, condition="too_near_moving"):
    log.onset(t, rid, {"event": "social_condition", "condition": condition, "behaviour": b,
                       "detail": {"peer": peer}})


def test_an_encounter_pairs_the_peers_choice_and_sums_both_robots_progress_over_the_window():
    world = _World({1: _body(0, 0, 0.0, 0.2), 2: _body(0.5, 0, math.pi, 0.2)})
    ctrls = {1: _Ctrl(), 2: _Ctrl()}
    log = EncounterLog(world, ctrls, window_s=10.0, within_m=0.3)
    _onset(log, 5.0, 1, 2, "yield")
    _onset(log, 5.0, 1, None, "yield")                              # no peer: not an encounter
    _onset(log, 5.0, 1, 2, "store", condition="finding_food")       # not a condition with a peer
    ctrls[2].recent_eps.append(("too_near_moving", "proceed", 1, 5.3))  # the peer's own choice about robot 1
    ctrls[2].recent_eps.append(("near_moving", "store", 3, 5.3))        # ... and one about another robot
    ctrls[1].stats["direct_minus"] += 1                             # the yielder: one regress
    ctrls[2].stats["direct_plus"] += 4                              # the peer passes: four progress events
    ctrls[1].stats["interference_s"]["yield"] += 2.0
    world.stats[1]["robot_collisions"] += 1
    log.tick(5.0 + PAIR_S)
    log.tick(14.9)
    assert log.records == [], "closed before its window ended"
    log.tick(15.0)
    ctrls[2].stats["direct_plus"] += 100                            # after the window: not counted
    log.tick(16.0)
    assert [dict(zip(FIELDS, r)) for r in log.records] == [
        {"key": "too_near_moving|yield|proceed|1|neither", "cluster": 0, "me": -1, "peer": 4, "collisions": 1,
         "interference_me": 2.0, "interference_peer": 0.0}]


def test_a_peer_that_chose_nothing_about_me_near_the_onset_counts_as_none():
    world = _World({1: _body(0, 0, 0.0, 0.2), 2: _body(0, 0.5, 0.0, 0.2)})
    ctrls = {1: _Ctrl(), 2: _Ctrl()}
    log = EncounterLog(world, ctrls, window_s=2.0, within_m=0.3)
    _onset(log, 10.0, 1, 2, "proceed")
    ctrls[2].recent_eps.append(("too_near_moving", "yield", 1, 10.0 - PAIR_S - 0.5))  # too early to answer it
    log.tick(10.0 + PAIR_S)
    log.tick(12.0)
    assert [r[0] for r in log.records] == ["too_near_moving|proceed|none|0|neither"], \
        "parallel robots side by side are not on a collision course, and neither leads"


def test_both_robots_onsets_of_one_encounter_and_a_pairs_overlapping_onsets_share_a_cluster():
    world = _World({1: _body(0, 0, 0.0, 0.2), 2: _body(0.5, 0, math.pi, 0.2), 3: _body(3, 3, 0.0, 0.2)})
    ctrls = {1: _Ctrl(), 2: _Ctrl(), 3: _Ctrl()}
    log = EncounterLog(world, ctrls, window_s=10.0, within_m=0.3)
    _onset(log, 5.0, 1, 2, "yield")
    _onset(log, 5.1, 2, 1, "proceed")                                 # the peer's record of the same encounter
    _onset(log, 9.0, 1, 2, "store", condition="near_moving")          # the same two, 4 s later: overlapping windows
    _onset(log, 9.5, 1, 3, "proceed")                                 # another pair
    _onset(log, 19.5, 2, 1, "yield")                                  # the first pair again, 10.5 s after 9.0
    log.tick(40.0)
    assert {r[0].split("|")[0] + ":" + str(r[1]) for r in log.records} == {
        "too_near_moving:0", "near_moving:0", "too_near_moving:1", "too_near_moving:2"}
    assert sorted(r[1] for r in log.records) == [0, 0, 0, 1, 2]


def test_an_encounter_window_shorter_than_the_peers_answer_time_is_refused():
    with pytest.raises(ValueError, match="at least 1 s"):
        EncounterLog(_World({}), {}, window_s=0.5, within_m=0.3)


def _trial(rows: dict[str, tuple]) -> dict:
    """A trial result whose encounter records hold, per key, n onsets with the same (me, peer) each, every one
    its own cluster."""
    recs, c = [], 0
    for key, (n, me, peer) in rows.items():
        for _ in range(n):
            recs.append([key, c, me, peer, 0, 0.0, 0.0])
            c += 1
    return {"seed": 0, "encounters": {"format": FORMAT, "window_s": 10.0, "within_m": 0.3, "fields": list(FIELDS),
                                      "records": recs}}


def test_summary_pools_trials_by_my_choice_and_judges_the_desired_behaviour_for_the_pair_and_for_me():
    t = _trial({"too_near_moving|yield|proceed|1|neither": (10, 0.0, 3.0),      # my yield lets the peer through
                "too_near_moving|proceed|proceed|1|neither": (10, 1.0, 0.0),    # both going on: the peer is held up
                "too_near_moving|store|none|0|neither": (4, 1.5, 0.0),
                "too_near_moving|broadcast|yield|0|neither": (4, 0.5, 0.5),
                "near_moving|yield|none|0|neither": (5, 0.0, 0.0)})
    res = summarize([t, t])
    r = res["conditions"]["too_near_moving"]
    assert r["by_choice"]["yield"]["n"] == 20 and r["by_choice"]["yield"]["pair"] == pytest.approx(3.0)
    assert r["by_choice"]["yield"]["pair_se"] == pytest.approx(0.0)
    assert r["desired_best_for_pair"] and not r["desired_best_for_me"], "yield costs me, pays the pair"
    assert r["margin_for_me"]["best_alternative"] == "store"
    assert r["margin_for_pair"] == {"best_alternative": "store", "diff": pytest.approx(1.5), "se": pytest.approx(0.0)}
    assert r["peer_goes_on"]["yield"]["pair"] == pytest.approx(3.0) and r["peer_goes_on"]["go_on"]["n"] == 20
    assert r["collision_course"]["store"] is None and r["collision_course"]["proceed"]["n"] == 20
    assert res["conditions"]["near_moving"]["by_choice"]["proceed"] is None
    assert res["desired_best_for_pair_in"] == 1
    assert "| too_near_moving | yield (desired) | 20 |" in format_table(res)
    assert "+3.00 ±0.00 (20)" in format_joint(res, "too_near_moving")


def test_summary_splits_a_yield_against_going_on_by_who_leads():
    t = _trial({"too_near_moving|yield|proceed|0|peer": (6, 0.0, 4.0),   # the peer is ahead: my stop lets it pass
                "too_near_moving|proceed|proceed|0|peer": (6, 1.0, 1.0),
                "too_near_moving|yield|store|0|me": (6, 0.0, 1.0),       # I am ahead: my stop only costs
                "too_near_moving|broadcast|proceed|0|me": (6, 2.0, 1.0),
                "too_near_moving|yield|yield|0|me": (6, 0.0, 0.0)})      # the peer yields too: not counted
    by = summarize([t])["conditions"]["too_near_moving"]["peer_goes_on_by_lead"]
    assert by["peer"]["pair_margin"] == pytest.approx(2.0) and by["peer"]["yield"]["n"] == 6
    assert by["me"]["pair_margin"] == pytest.approx(-2.0) and by["me"]["go_on"]["n"] == 6
    assert by["neither"] == {"yield": None, "go_on": None, "pair_margin": None, "pair_margin_se": None}
    assert "| the peer (it reaches the crossing point first) | +4.00 ±0.00 (6) | +2.00 ±0.00 (6) | +2.00 ±0.00 |" in \
        format_joint(summarize([t]), "too_near_moving")


def test_summary_refuses_a_trial_without_an_encounter_record_or_with_an_older_one():
    with pytest.raises(ValueError, match="no encounter record"):
        summarize([{"seed": 3, "robots": {}}])
    with pytest.raises(ValueError, match="another format .*delete its cached trial"):
        summarize([{"seed": 3, "encounters": {"window_s": 10.0, "sums": {}}}])


def test_standard_errors_are_clustered_by_encounter():
    """Two records of one encounter are one sample: pair values 0, 0 (one encounter) and 2, 2 (another) give the
    standard error of two samples, 1.0, not the 0.58 of four independent ones; singletons give s / sqrt(n)."""
    def trial(clusters):
        recs = [["too_near_moving|yield|proceed|1|neither", c, x, 0, 0, 0.0, 0.0] for c, x in zip(clusters, (0, 0, 2, 2))]
        return {"seed": 0, "encounters": {"format": FORMAT, "window_s": 10.0, "records": recs}}
    paired = summarize([trial([0, 0, 1, 1])])["conditions"]["too_near_moving"]["by_choice"]["yield"]
    single = summarize([trial([0, 1, 2, 3])])["conditions"]["too_near_moving"]["by_choice"]["yield"]
    assert paired["clusters"] == 2 and paired["pair"] == pytest.approx(1.0) and paired["pair_se"] == pytest.approx(1.0)
    assert single["clusters"] == 4 and single["pair_se"] == pytest.approx(math.sqrt(4 / 3) / 2)
    # the same cluster number in two trials is two clusters
    two = summarize([trial([0, 0, 0, 0]), trial([0, 0, 0, 0])])["conditions"]["too_near_moving"]["by_choice"]["yield"]
    assert two["clusters"] == 2


def test_encounter_window_changes_the_trial_key_and_its_default_keeps_the_old_keys():
    """The key a trial had before encounters_s existed (commit fcc66cc) stays its key, so caches stay valid."""
    assert TrialConfig(mode="A_dov", seed=1).key() == "A_dov_seed1_ad83c4303aa6010f"
    assert TrialConfig(mode="A_dov", seed=1, encounters_s=10.0).key() != TrialConfig(mode="A_dov", seed=1).key()


def test_forage_encounters_cli_measures_every_condition_with_a_peer(spawns, tmp_path):
    from graph import SOCBOTS
    from msgs_json.rosenv import child_env
    out = subprocess.run([SOCBOTS, "forage", "encounters", "--trials", "1", "--minutes", "2", "--window", "5",
                          "--out", str(tmp_path / "en"), "--json", "--quiet", "--workers", "1"],
                         capture_output=True, text=True, timeout=300, env=child_env())
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout)
    assert sorted(res["conditions"]) == ["near_moving", "near_stopped", "too_near_moving", "too_near_stopped"]
    assert res["window_s"] == [5.0]
    onsets = sum(x["n"] for r in res["conditions"].values() for x in r["by_choice"].values() if x)
    assert onsets > 0, "two minutes of four robots choosing at random met no peer"
    assert (tmp_path / "en" / "encounters.json").exists() and len(list((tmp_path / "en" / "trials").iterdir())) == 1
    bad = subprocess.run([SOCBOTS, "forage", "encounters", "--window", "0.5", "--out", ""], capture_output=True,
                         text=True, timeout=60, env=child_env())
    assert bad.returncode == 2 and "argument --window: must be >= 1, got 0.5" in bad.stderr, bad.stderr[-500:]



@pytest.mark.parametrize("command", ["signals", "encounters"])
def test_forage_signals_and_encounters_run_the_arena_config_they_are_given(command, tmp_path):
    """--config reaches the trials (signals and encounters once ran the default arena whatever it said)."""
    from msgs_json.arena import load_config
    cfg = load_config(None)
    cfg["pucks"]["count"] = 3
    path = tmp_path / "arena.json"
    path.write_text(json.dumps(cfg))
    from socbots_tools.cli import main
    assert main(["forage", command, "--config", str(path), "--trials", "1", "--minutes", "0.05", "--workers", "1",
                 "--out", str(tmp_path / "sg"), "--quiet", "--json"]) == 0
    trial = json.loads(next((tmp_path / "sg" / "trials").iterdir()).read_text())
    assert trial["n_pucks"] == 3, f"the trial ran {trial['n_pucks']} pucks, not the config's 3"
