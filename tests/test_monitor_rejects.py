"""The monitor keeps only usable learner states, and `forage learn --ros` survives a trial whose states are not.

A schema-valid learner_state (``learned`` and ``detail`` are optional in the schema) forged on
``/robot_1/learner/state`` used to be taken as robot 1's and crashed ``forage learn --ros`` with a KeyError, with
no result written and the later trials never run. The monitor now checks the robot against the topic, the
algorithm, and the fields its consumer reads, and counts and throttle-logs what it rejects; ``forage_graph``
reports a trial with unusable states as failed and goes on.
"""
from __future__ import annotations

import json
import subprocess
import threading
import time

import numpy as np
from std_msgs.msg import String

from graph import SOCBOTS, wait_until
from learner_nodes.social import ALGORITHM, SocialLearner, SocialLearnerParams
from msgs_json import codec, qos, topics
from msgs_json.rosenv import child_env
from socbots_tools.monitor import Monitor

FORGED = {"robot": 1, "stamp": 0, "algorithm": "forged", "matrix": []}  # schema-valid (the auditor's)


def good_state(rid: int, t: float = 60.0) -> dict:
    """A real learner's state, as it comes out of JSON."""
    lrn = SocialLearner(rid, SocialLearnerParams(reinforcement="A_dov"), np.random.default_rng(rid))
    for i in range(50):
        b = lrn.choose("too_near_moving", float(i))
        lrn.reinforce("too_near_moving", b, "direct", 1 if b == "yield" else -1, float(i))
    return json.loads(codec.encode("learner_state", lrn.state_dict(t)))


def test_learner_state_problem_names_what_makes_a_state_unusable():
    from socbots_tools.monitor import expected_algorithm, learner_state_problem
    ok = good_state(1)
    assert learner_state_problem(ok, 1) is None and learner_state_problem(ok, 1, ALGORITHM) is None, \
        learner_state_problem(ok, 1)
    codec.decode("learner_state", json.dumps(FORGED))  # the schema takes it
    cases = {
        "forged algorithm": (FORGED, "algorithm 'forged'"),
        "another robot's": (good_state(2), "names robot 2"),
        "no learned": ({k: v for k, v in ok.items() if k != "learned"}, "'learned'"),
        "no policy fraction": ({**ok, "detail": {k: v for k, v in ok["detail"].items() if k != "policy_fraction"}},
                               "policy_fraction"),
        "no window": ({**ok, "detail": {**ok["detail"], "params": {}}}, "stability_window_s"),
        "a matrix of another shape": ({**ok, "matrix": [[0]]}, "matrix"),
    }
    for name, (state, says) in cases.items():
        why = learner_state_problem(state, 1)
        assert why and says in why, f"{name}: {why!r} does not say {says!r}"
    policy = {"robot": 1, "stamp": 3.0, "algorithm": "social", "matrix": [], "detail": {"policy": {}}}
    assert learner_state_problem(policy, 1) is None, "a hand-written policy's state was refused"
    assert "runs 'mataric97_social'" in learner_state_problem(policy, 1, expected_algorithm("A_dov"))
    assert expected_algorithm("greedy") == "greedy" and expected_algorithm("A_d") == ALGORITHM


def test_the_monitor_keeps_only_usable_learner_states_and_counts_and_throttles_the_rest(ros, capfd):
    pub = ros.publisher(topics.robot_topic(1, topics.LEARNER_STATE), String, qos.LATCHED)
    mon = Monitor(2)  # as `socbots run` makes it: not told the algorithm
    try:
        wait_until(lambda: pub.get_subscription_count() >= 1, 20, "the monitor's subscription to robot 1's state")
        good = good_state(1)
        bad = [FORGED, good_state(2), {k: v for k, v in good.items() if k != "learned"}]
        pub.publish(String(data=codec.encode("learner_state", good)))
        wait_until(lambda: mon.spin(0.05) or "robot_1" in mon.learners, 20, "robot 1's real state at the monitor")
        t0, k = time.monotonic(), 0
        deadline = t0 + 20.0
        # a flood of unusable states for 2 wall s at least, until 60 are rejected
        while (mon.rejected < 60 or time.monotonic() - t0 < 2.0) and time.monotonic() < deadline:
            pub.publish(String(data=json.dumps(bad[k % len(bad)])))
            k += 1
            mon.spin(0.01)
        elapsed = time.monotonic() - t0
        assert mon.learners["robot_1"] == good, \
            f"an unusable state replaced robot 1's real one: {json.dumps(mon.learners['robot_1'])[:200]}"
        assert mon.rejected >= 60, f"{mon.rejected} of {k} unusable states counted as rejected in {elapsed:.1f} s"
        assert mon.rejected_learner_states == {"robot_1": mon.rejected, "robot_2": 0}, mon.rejected_learner_states
    finally:
        mon.close()
    logged = [ln for ln in capfd.readouterr().err.splitlines() if "learner state on robot 1's topic rejected" in ln]
    assert 1 <= len(logged) <= elapsed + 1, f"{len(logged)} rejection warnings in {elapsed:.1f} s"


def _summary(tmp_path, seed: int, states: dict) -> dict:
    out = tmp_path / f"trial{seed}"
    out.mkdir()
    return {"ok": True, "state": "done", "output": str(out), "sim_seconds": 60.0, "wall_seconds": 5.0,
            "real_time_factor": 12.0, "pucks_at_home": 1, "pucks": 8, "learner_states": states}


def test_forage_learn_ros_reports_a_trial_with_unusable_states_as_failed_and_runs_the_others(tmp_path, monkeypatch,
                                                                                               capsys):
    from socbots_tools import run_cli
    from socbots_tools.cli import main
    seen = []

    def graph_trial(cfg, quiet=False):  # seed 0: robot 1's state is the forged one, robot 4 published none
        seen.append(cfg.seed)
        states = {f"robot_{r}": good_state(r) for r in range(1, 5)}
        if cfg.seed == 0:
            states["robot_1"] = dict(FORGED)
            del states["robot_4"]
        return _summary(tmp_path, cfg.seed, states), None
    monkeypatch.setattr(run_cli, "graph_trial", graph_trial)
    out = tmp_path / "out"
    rc = main(["forage", "learn", "--ros", "--trials", "2", "--seed", "0", "--minutes", "1", "--out", str(out),
               "--quiet", "--json"])
    err = capsys.readouterr().err
    assert rc == 1, f"a failed trial, yet exit {rc}"
    assert seen == [0, 1], f"trials run: {seen}"
    line = next((ln for ln in err.splitlines() if "trial A_dov seed 0 failed" in ln), None)
    assert line and "robot_1" in line and "algorithm 'forged'" in line and "robot_4: no learner state" in line, err
    res = json.loads((out / "learn_ros_A_dov.json").read_text())
    assert [t["seed"] for t in res["trials"]] == [1], "the good trial is not the result's only trial"
    assert [f["seed"] for f in res["failed_trials"]] == [0] and "unusable" in res["failed_trials"][0]["reason"], res


def test_a_forged_learner_state_flood_does_not_break_forage_learn_over_the_graph(ros, spawns, tmp_path):
    pub = ros.publisher(topics.robot_topic(1, topics.LEARNER_STATE), String, qos.LATCHED)
    forged = String(data=json.dumps(FORGED))
    stop = threading.Event()

    def flood():  # 50 Hz, for the whole run
        while not stop.wait(0.02):
            pub.publish(forged)
    th = threading.Thread(target=flood, daemon=True)
    th.start()
    out = tmp_path / "out"
    t0 = time.monotonic()
    try:
        run = subprocess.run([SOCBOTS, "forage", "learn", "--ros", "--trials", "1", "--minutes", "0.5",
                              "--reinforcement", "A_dov", "--quiet", "--json", "--out", str(out)],
                             capture_output=True, text=True, timeout=300, env=child_env())
    finally:
        stop.set()
        th.join(5)
    wall = time.monotonic() - t0
    assert run.returncode == 0, f"forage learn --ros exited {run.returncode}:\n{run.stderr[-3000:]}"
    res = json.loads((out / "learn_ros_A_dov.json").read_text())
    robot_1 = res["trials"][0]["robots"]["robot_1"]
    assert set(robot_1["learned"]) and len(robot_1["matrix"]) == 6, f"robot 1's result is not its learner's: {robot_1}"
    logged = [ln for ln in run.stderr.splitlines() if "learner state on robot 1's topic rejected" in ln]
    assert 1 <= len(logged) <= wall + 2, f"{len(logged)} rejection warnings in {wall:.0f} s (the flood was not seen, " \
        "or not throttled)"
