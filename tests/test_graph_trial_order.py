"""A graph trial's measures do not depend on the order in which its robots' results came in: the robots'
learner states are taken in robot order, so the same run gives the same sums, bit for bit, and the same JSON
(a graph trial of the committed Fig. 4 over ROS once came out 0.375 against its headless 0.37499999999999994)."""
import argparse
import json
from pathlib import Path

from test_monitor_rejects import good_state

from socbots_tools.forage_graph import _trial
from msgs_json.topics import robot_order
from socbots_tools.forage_run import group_learning

COMMITTED = Path(__file__).resolve().parents[1] / "results" / "forage"


def test_group_measures_are_the_same_bits_whatever_order_the_robots_came_in():
    t = json.loads((COMMITTED / "ros" / "learn_ros_A_dov.json").read_text())["trials"][0]
    learned = {r: v["learned"] for r, v in t["robots"].items()}
    fractions = {r: v["policy_fraction"] for r, v in t["robots"].items()}
    got = {}
    for order in (["robot_1", "robot_2", "robot_3", "robot_4"], ["robot_3", "robot_1", "robot_4", "robot_2"]):
        got[tuple(order)] = group_learning({r: learned[r] for r in order}, {r: fractions[r] for r in order})
    a, b = got.values()
    assert a == b, f"the arrival order changed the group measures: {a['policy_fraction']!r}, {b['policy_fraction']!r}"
    assert a["policy_fraction"] == t["policy_fraction"], (a["policy_fraction"], t["policy_fraction"])


def test_a_graph_trial_is_the_same_json_whatever_order_its_learner_states_came_in():
    states = {f"robot_{r}": good_state(r) for r in range(1, 5)}
    for r, f in zip(states, (0.5, 1 / 6, 0.5, 1 / 3)):  # the fractions of the trial that came out differently
        states[r]["detail"]["policy_fraction"] = f
    args = argparse.Namespace(minutes=1.0, record_every=10.0)
    out = []
    for order in (["robot_1", "robot_2", "robot_3", "robot_4"], ["robot_3", "robot_1", "robot_4", "robot_2"]):
        summ = {"sim_seconds": 60.0, "wall_seconds": 5.0, "real_time_factor": 12.0, "pucks_at_home": 1, "pucks": 8,
                "learner_states": {r: states[r] for r in order}}
        out.append(json.dumps(_trial("A_dov", 0, args, summ, group_learning)))
    assert out[0] == out[1], "the order the learner states came in changed the trial's JSON"
    assert list(json.loads(out[1])["robots"]) == ["robot_1", "robot_2", "robot_3", "robot_4"]


def test_robots_are_ordered_by_their_number_whatever_the_id_looks_like():
    assert sorted(["robot_10", "robot_2", "robot_1"], key=robot_order) == ["robot_1", "robot_2", "robot_10"]
    assert sorted(["10", "2", "1"], key=robot_order) == ["1", "2", "10"] and sorted([3, 1, 2], key=robot_order) == [1, 2, 3]


def test_the_monitor_gives_its_learner_states_in_robot_order_whatever_order_they_came_in():
    from std_msgs.msg import String
    from msgs_json import codec
    from socbots_tools.monitor import Monitor
    mon = Monitor(3)
    try:
        for rid in (3, 1, 2):  # as the robots' latched states may come in
            mon._on_learner(rid, String(data=codec.encode("learner_state", good_state(rid))))
        assert list(mon.learner_states()) == ["robot_1", "robot_2", "robot_3"], list(mon.learner_states())
        assert list(mon.learner_summary()) == ["robot_1", "robot_2", "robot_3"]
    finally:
        mon.close()
