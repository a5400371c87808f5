"""The embodied troupe beyond the paper: a bootstrapped troupe and a compositional troupe in the node graph,
in lockstep; the compositional motions' judge."""
import json
import subprocess

import pytest
from std_msgs.msg import String

from graph import SOCBOTS
from msgs_json.rosenv import child_env
from robot_nodes.troupe_bootstrap import BootstrapPlan
from robot_nodes.troupe_compose import judge_compose, motions
from test_troupe import judged_as_performed, trajectory


def _troupe(tmp_path, robots, *args):
    out = subprocess.run([SOCBOTS, "troupe", *args, "--output", str(tmp_path), "--json", "--rtf", "max",
                          *[a for rid in robots for a in ("--wait-for-subscriber", f"/robot_{rid}/behaviour/events")]],
                         capture_output=True, text=True, timeout=600, env=child_env())
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-1500:]}" for p in sorted((tmp_path / "logs").glob("*.log")))
    assert out.returncode == 0, f"troupe {' '.join(args)} did not converge:\n{out.stdout}\n{out.stderr}\n{logs}"
    return json.loads(out.stdout), json.loads((tmp_path / "troupe.json").read_text())["history"]


def test_bootstrap_plan_phases():
    plan = BootstrapPlan([1, 2, 3, 4], 2, "one-at-a-time")
    assert plan.present == [1, 2] and not plan.done
    plan.end_phase(10, 12, 50.0)
    assert plan.join() == [3] and plan.present == [1, 2, 3]
    plan.end_phase(5, 7, 80.0)
    assert plan.join() == [4] and plan.done and plan.join() == []
    allr = BootstrapPlan([1, 2, 3, 4], 2, "all-at-once")
    allr.end_phase(10, 12, 50.0)
    assert allr.join() == [3, 4] and allr.done


def test_bootstrapped_troupe_converges_in_the_graph_and_the_newcomer_waits(spawns, ros, tmp_path):
    for rid in (1, 2, 3):
        ros.subscribe(f"/robot_{rid}/behaviour/events", String)
    res, history = _troupe(tmp_path, (1, 2, 3), "--bootstrap", "--size", "2", "--members", "3", "--seed", "1",
                           "--max-iterations", "120")
    phases = res["bootstrap"]["phases"]
    assert res["converged"] and [p["present"] for p in phases] == [[1, 2], [1, 2, 3]], res
    assert res["iterations"] == sum(p["executed"] for p in phases) - 2, "all but the last verification are counted"
    joined_at = phases[0]["t_end"]
    before = [h for h in history if h["t_ir"] < joined_at]
    after = [h for h in history if h["t_ir"] > joined_at]
    assert before and all(len(h["judged"]) == 2 for h in before) and all(len(h["judged"]) == 3 for h in after)
    acted, checked = judged_as_performed(ros, 3, 2, after)
    assert acted and all(e["stamp"] > joined_at for e in acted), \
        f"robot_3 acted before it joined at t={joined_at}: {[e['stamp'] for e in acted][:5]}"
    assert checked == len(after), f"only {checked} of robot_3's {len(after)} iterations could be checked"


@pytest.mark.parametrize("d,s", [(2, 2), (4, 3)])
def test_judge_compose_recognises_every_direction_and_speed_band(d, s):
    for i, (name, v, w) in enumerate(motions(d, s)):
        assert judge_compose(trajectory(v, w), d, s) == i, name
    assert judge_compose(trajectory(0.0, 0.0), d, s) is None


def test_compositional_troupe_converges_in_the_graph_with_a_factored_dialect(spawns, ros, tmp_path):
    for rid in (1, 2):
        ros.subscribe(f"/robot_{rid}/behaviour/events", String)
    res, history = _troupe(tmp_path, (1, 2), "--compose", "2,2", "--members", "2", "--seed", "1",
                           "--max-iterations", "200")
    assert res["converged"] and res["compose"] == [2, 2], res
    words = {int(i): w for i, w in res["dialect"].items()}  # input d*2+s -> [direction word, speed word]
    assert sorted(words) == [0, 1, 2, 3] and all(len(w) == 2 for w in words.values()), words
    # learned per word: one direction word per direction, one speed word per speed band, whatever the other part
    for d in (0, 1):
        assert words[2 * d][0] == words[2 * d + 1][0], f"direction {d} has two words: {words}"
    for s in (0, 1):
        assert words[s][1] == words[2 + s][1], f"speed band {s} has two words: {words}"
    assert {words[0][0], words[2][0]} == {0, 1} and {words[0][1], words[1][1]} == {0, 1}, f"words not distinct: {words}"
    for j, rid in enumerate((1, 2)):
        _, checked = judged_as_performed(ros, rid, j, history)
        assert checked >= len(history) // 2, \
            f"robot_{rid}: its events were heard for only {checked} of {len(history)} iterations"
