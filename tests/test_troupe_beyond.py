"""The embodied troupe beyond the paper: a bootstrapped troupe in the node graph, in lockstep."""
import json
import subprocess

from std_msgs.msg import String

from graph import SOCBOTS
from msgs_json import codec
from msgs_json.rosenv import child_env
from robot_nodes.troupe_bootstrap import BootstrapPlan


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


def test_bootstrapped_troupe_converges_in_the_graph_and_the_newcomer_waits(ros, tmp_path):
    for rid in (1, 2, 3):
        ros.subscribe(f"/robot_{rid}/behaviour/events", String)
    out = subprocess.run([SOCBOTS, "troupe", "--bootstrap", "--size", "2", "--members", "3", "--seed", "1",
                          "--max-iterations", "120", "--output", str(tmp_path), "--json", "--rtf", "8",
                          *[a for rid in (1, 2, 3) for a in ("--wait-for-subscriber", f"/robot_{rid}/behaviour/events")]],
                         capture_output=True, text=True, timeout=600, env=child_env())
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-1500:]}" for p in sorted((tmp_path / "logs").glob("*.log")))
    assert out.returncode == 0, f"bootstrapped troupe did not converge:\n{out.stdout}\n{out.stderr}\n{logs}"
    res = json.loads(out.stdout)
    phases = res["bootstrap"]["phases"]
    assert res["converged"] and [p["present"] for p in phases] == [[1, 2], [1, 2, 3]], res
    assert res["iterations"] == sum(p["executed"] for p in phases) - 2, "all but the last verification are counted"
    history = json.loads((tmp_path / "troupe.json").read_text())["history"]
    joined_at = phases[0]["t_end"]
    before = [h for h in history if h["t_ir"] < joined_at]
    after = [h for h in history if h["t_ir"] > joined_at]
    assert before and all(len(h["judged"]) == 2 for h in before) and all(len(h["judged"]) == 3 for h in after)
    events = [codec.decode("experiment_event", m.data) for m in ros.got("/robot_3/behaviour/events")]
    acted = [e for e in events if e["event"] == "action"]
    assert acted and all(e["stamp"] > joined_at for e in acted), \
        f"robot_3 acted before it joined at t={joined_at}: {[e['stamp'] for e in acted][:5]}"
    # after joining, the instructor judged from its motion exactly what robot_3 performed
    checked = 0
    for rec in after:
        started = [e["behaviour"] for e in acted if rec["t_ir"] <= e["stamp"] <= rec["t_ir"] + 0.7]
        if started:
            assert started == [rec["judged"][2]], f"iteration {rec['iteration']}: robot_3 did {started}, judged {rec['judged'][2]}"
            checked += 1
    assert checked == len(after), f"only {checked} of robot_3's {len(after)} iterations could be checked"
