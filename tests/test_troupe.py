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


def action_delay(rid: int) -> float:
    """When, in lockstep, robot ``rid``'s action starts after the instructor's IR signal: the IR is delivered with
    the next tick and the leader acts in that tick; its signal packet, sent in that tick, reaches a follower at
    the first tick after the radio's latency (``latency`` + up to ``latency_jitter``, from the troupe arena)."""
    import math
    from msgs_json.arena import load_config
    from socbots_tools.troupe_graph import troupe_config
    cfg = load_config(troupe_config())
    dt, radio = cfg["physics"]["control_dt"], cfg["radio"]
    hop = dt * max(1, math.ceil((radio["latency"] + radio["latency_jitter"]) / dt - 1e-9))
    return round(dt + (hop if rid != 1 else 0.0), 6)


def judged_as_performed(ros, rid, j, history):
    """Robot ``rid`` (column j of the judgements) judged as what it performed, in every iteration of ``history``
    from the first action event the test heard from it, its action starting :func:`action_delay` after the IR
    signal in every one of them. Returns (its action events, the iterations checked; at least 2).

    In lockstep the IR -> leader -> radio -> follower -> behaviour chain is tick-exact (the simulator waits for the
    instructor, and a robot answers a tick only once its learner has handled what the tick delivered). The
    test's subscription may match a robot's publisher a little after the first iterations (the events are
    volatile), hence "from the first event heard".
    """
    events = [codec.decode("experiment_event", m.data) for m in ros.got(f"/robot_{rid}/behaviour/events")]
    acted = [e for e in events if e["event"] == "action"]
    heard_from = acted[0]["stamp"] if acted else float("inf")
    window = InstructorSchedule().reinforce_at
    checked, delays = 0, set()
    for rec in history:
        if rec["t_ir"] + window <= heard_from:
            continue
        started = [e for e in acted if rec["t_ir"] <= e["stamp"] < rec["t_ir"] + window]
        near = [(round(e["stamp"] - rec["t_ir"], 2), e["behaviour"]) for e in acted if abs(e["stamp"] - rec["t_ir"]) < 5]
        assert [e["behaviour"] for e in started] == [rec["judged"][j]], \
            (f"iteration {rec['iteration']}: robot_{rid} performed {[e['behaviour'] for e in started]} in the "
             f"{window} s after the IR signal, judged {rec['judged'][j]}; its actions within 5 s (s after the IR, "
             f"motion): {near}")
        delays.add(round(started[0]["stamp"] - rec["t_ir"], 6))
        checked += 1
    assert checked >= 2, f"only {checked} of robot_{rid}'s iterations could be checked"
    assert delays == {action_delay(rid)}, \
        f"robot_{rid}'s actions started {sorted(delays)} s after the IR, not at {action_delay(rid)} s every time"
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


#: the simulator's first tick waits for a subscriber on this topic, which the test creates once its own
#: subscriptions to both robots' events have matched the robots' publishers (see _run_troupe)
EVENTS_MATCHED = "/socbots_test/events_matched"


def _run_troupe(out_dir, ros=None):
    """Run the two-member troupe to convergence; (its --json result, troupe.json's history).

    With ``ros``, the run's first tick waits until the test's subscriptions to /robot_<id>/behaviour/events have
    matched both robots' publishers: the events are volatile and a lockstep troupe at rtf max converges in a few
    wall seconds, so a test that only had its subscription in the graph (what the simulator can see) could miss
    most of them while discovery was still under way on a loaded machine."""
    import concurrent.futures
    argv = [SOCBOTS, "troupe", "--size", "2", "--members", "2", "--seed", "1", "--max-iterations", "80",
            "--output", str(out_dir), "--json", "--rtf", "max"]
    if ros is not None:
        argv += ["--wait-for-subscriber", EVENTS_MATCHED]
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        run = pool.submit(subprocess.run, argv, capture_output=True, text=True, timeout=600, env=child_env())
        if ros is not None:
            from graph import wait_until
            events = [f"/robot_{rid}/behaviour/events" for rid in (1, 2)]
            try:  # a publisher in the test's own graph: its subscription has matched that writer
                wait_until(lambda: all(ros.node.count_publishers(t) for t in events) or run.done(), 60,
                           f"publishers on {events} seen by the test's subscriptions")
            except AssertionError as exc:
                raise AssertionError(f"{exc}: the troupe's robots did not come up") from None
            ros.subscribe(EVENTS_MATCHED, String)  # the simulator may start
        out = run.result()
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-1500:]}" for p in sorted((out_dir / "logs").glob("*.log")))
    assert out.returncode == 0, f"troupe did not converge:\n{out.stdout}\n{out.stderr}\n{logs}"
    return json.loads(out.stdout), json.loads((out_dir / "troupe.json").read_text())["history"]


def test_two_member_troupe_converges_in_the_graph_tick_exact_and_the_same_seed_repeats_it(spawns, ros, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from msgs_json import qos
    for rid in (1, 2):
        ros.subscribe(f"/robot_{rid}/behaviour/events", String)
    ros.subscribe("/diagnostics", DiagnosticArray, qos.EVENT)
    res, history = _run_troupe(tmp_path / "a", ros)
    assert res["converged"] and res["iterations"] <= 80, res
    # nothing was answered or sent without waiting for what it needed
    sim = json.loads((tmp_path / "a" / "sim_summary.json").read_text())
    assert res["unacknowledged"] == 0 and not sim["instructor_counts"], (res["unacknowledged"], sim["instructor_counts"])
    assert sim["instructor_done"], "the simulator never heard the instructor's instructor/done answer"
    # each robot's last counters: from its log (a short run can end before its 1 Hz /diagnostics has matched this
    # test's subscriber), and every status that did arrive says the same
    last = {s.name: {kv.key: kv.value for kv in s.values} for m in ros.got("/diagnostics") for s in m.status}
    for rid in (1, 2):
        log = (tmp_path / "a" / "logs" / f"robot_{rid}.log").read_text()
        final = [json.loads(ln.split("final counters ", 1)[1]) for ln in log.splitlines() if "final counters " in ln]
        assert final, f"robot_{rid} logged no final counters:\n{log[-1500:]}"
        assert final[-1]["deliveries_missing"] == 0 and final[-1]["radio_unacknowledged"] == 0, final[-1]
        vals = last.get(f"robot_{rid}: behaviour")
        assert vals is None or (vals["deliveries_missing"] == "0" and vals["radio_unacknowledged"] == "0"), vals
    dialect = res["dialect"]
    assert sorted(dialect) == ["0", "1"] and sorted(dialect.values()) == [0, 1], f"not a one-to-one dialect: {dialect}"
    # the instructor judged, from the robots' motion alone, exactly the actions they performed, each starting a
    # fixed number of ticks after the IR signal
    for j, rid in enumerate((1, 2)):
        acted, checked = judged_as_performed(ros, rid, j, history)
        assert acted, f"the test heard no action event from robot_{rid}"
        assert checked >= len(history) // 2, \
            f"robot_{rid}'s events were heard for only {checked} of {len(history)} iterations"
    # the same seed, the same run: every iteration's IR time, input, judgements, reward and the leader's signal
    res2, history2 = _run_troupe(tmp_path / "b")
    first = next((i for i, (x, y) in enumerate(zip(history, history2)) if x != y), None)
    assert history2 == history, (f"a second run with seed 1 differs from iteration {first}: "
                                 f"{history[first] if first is not None else len(history)} against "
                                 f"{history2[first] if first is not None else len(history2)}")
    assert res2["dialect"] == dialect
