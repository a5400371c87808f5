"""The embodied troupe: the judge and motion plans (unit), and a two-member troupe converging in the graph."""
import json
import math
import subprocess

import pytest
from std_msgs.msg import String

from graph import SOCBOTS
from msgs_json import codec
from msgs_json.rosenv import child_env
from robot_nodes.troupe import MOTIONS, InstructorSchedule, MotionPlan, judge


def judged_as_performed(ros, rid, j, history):
    """Robot ``rid`` (column j of the judgements) judged as what it performed, in every iteration of ``history``
    from the first action event the test heard from it. Returns (its action events, the iterations checked).

    Matched by simulated time: exactly one action starts between the IR signal and the reinforcement. (Not by
    the judging window's start: the IR -> leader -> radio -> follower -> behaviour chain is outside the
    lockstep, so a follower's action starts 0.1-0.3 simulated s after the IR here at 8x real time beside two
    CPU hogs, and once later than 0.7 s in a loaded fresh-clone CI run, where the instructor still judged it
    right.) The test's subscription may match a robot's publisher a little after the first iterations (the
    events are volatile), hence "from the first event heard".
    """
    events = [codec.decode("experiment_event", m.data) for m in ros.got(f"/robot_{rid}/behaviour/events")]
    acted = [e for e in events if e["event"] == "action"]
    heard_from = acted[0]["stamp"] if acted else float("inf")
    window = InstructorSchedule().reinforce_at
    checked = 0
    for rec in history:
        if rec["t_ir"] + window <= heard_from:
            continue
        started = [e["behaviour"] for e in acted if rec["t_ir"] <= e["stamp"] < rec["t_ir"] + window]
        near = [(round(e["stamp"] - rec["t_ir"], 2), e["behaviour"]) for e in acted if abs(e["stamp"] - rec["t_ir"]) < 5]
        assert started == [rec["judged"][j]], \
            (f"iteration {rec['iteration']}: robot_{rid} performed {started} in the {window} s after the IR signal, "
             f"judged {rec['judged'][j]}; its actions within 5 s (s after the IR, motion): {near}")
        checked += 1
    return acted, checked

def trajectory(v, w, seconds=1.2, dt=0.1, noise=0.0):
    x = y = th = 0.0
    out = [(0.0, x, y, th)]
    for i in range(1, int(round(seconds / dt)) + 1):
        th += w * dt
        x += v * dt * math.cos(th)
        y += v * dt * math.sin(th)
        out.append((i * dt, x + noise * ((-1) ** i), y, th))
    return out


@pytest.mark.parametrize("k", [2, 3, 6])
def test_judge_recognises_every_motion(k):
    for a in range(k):
        _, v, w = MOTIONS[a]
        assert judge(trajectory(v, w), k) == a, MOTIONS[a]


def test_judge_says_none_when_barely_moving():
    assert judge(trajectory(0.0, 0.0), 2) is None
    assert judge(trajectory(0.01, 0.05), 2) is None
    assert judge([(0.0, 0, 0, 0)], 2) is None


def test_judge_handles_heading_wrap():
    # spinning through +-pi must still read as a steady turn
    samples = [(i * 0.1, 0.0, 0.0, math.remainder(3.0 + 1.2 * i * 0.1, 2 * math.pi)) for i in range(13)]
    assert judge(samples, 2) == 0


def test_motion_plan_acts_then_undoes():
    p = MotionPlan(act_s=2.0)
    assert p.command(0.0) == (0.0, 0.0)
    p.begin(1, 10.0)
    assert p.command(10.5) == (MOTIONS[1][1], MOTIONS[1][2])
    assert p.command(12.5) == (-MOTIONS[1][1], -MOTIONS[1][2])
    assert p.command(14.1) == (0.0, 0.0)
    with pytest.raises(ValueError):
        p.begin(len(MOTIONS), 0.0)


def test_two_member_troupe_converges_in_the_graph_and_reports_its_dialect(spawns, ros, tmp_path):
    for rid in (1, 2):
        ros.subscribe(f"/robot_{rid}/behaviour/events", String)
    # at rtf max a quiet machine runs the whole troupe in a second or two, faster than this test's subscriptions
    # match the robots': lockstep at most 8x real time leaves time for discovery
    out = subprocess.run([SOCBOTS, "troupe", "--size", "2", "--members", "2", "--seed", "1", "--max-iterations", "80",
                          "--output", str(tmp_path), "--json", "--rtf", "8",
                          "--wait-for-subscriber", "/robot_1/behaviour/events",
                          "--wait-for-subscriber", "/robot_2/behaviour/events"],
                         capture_output=True, text=True, timeout=600, env=child_env())
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-1500:]}" for p in sorted((tmp_path / "logs").glob("*.log")))
    assert out.returncode == 0, f"troupe did not converge:\n{out.stdout}\n{out.stderr}\n{logs}"
    res = json.loads(out.stdout)
    assert res["converged"] and res["iterations"] <= 80, res
    dialect = res["dialect"]
    assert sorted(dialect) == ["0", "1"] and sorted(dialect.values()) == [0, 1], f"not a one-to-one dialect: {dialect}"
    # the instructor judged, from the robots' motion alone, exactly the actions they performed
    history = json.loads((tmp_path / "troupe.json").read_text())["history"]
    for j, rid in enumerate((1, 2)):
        acted, checked = judged_as_performed(ros, rid, j, history)
        assert acted, f"the test heard no action event from robot_{rid}"
        assert checked >= len(history) // 2, \
            f"robot_{rid}'s events were heard for only {checked} of {len(history)} iterations"
