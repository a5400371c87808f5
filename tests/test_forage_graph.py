"""The learning society in the node graph: the simulator and four robot processes in lockstep."""
import json
import subprocess

from std_msgs.msg import String, UInt8MultiArray

from graph import SOCBOTS
from msgs_json import codec, qos
from msgs_json.rosenv import child_env


def test_four_learning_robots_forage_in_lockstep(spawns, ros, tmp_path):
    for rid in range(1, 5):
        ros.subscribe(f"/robot_{rid}/radio/tx", UInt8MultiArray)
        ros.subscribe(f"/robot_{rid}/learner/state", String, qos.LATCHED)
    ros.subscribe("/sim/world", String, qos.LATCHED)
    bag = tmp_path / "bag"
    out = subprocess.run([SOCBOTS, "run", "--robots", "4", "--learner", "A_dov", "--minutes", "2", "--seed", "1",
                          "--output", str(tmp_path), "--record", str(bag), "--json"], capture_output=True, text=True,
                         timeout=600, env=child_env())
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-1200:]}" for p in sorted((tmp_path / "logs").glob("*.log")))
    assert out.returncode == 0, f"socbots run failed:\n{out.stdout}\n{out.stderr}\n{logs}"
    summary = json.loads(out.stdout)
    sim = json.loads((tmp_path / "sim_summary.json").read_text())
    assert sim["sim_seconds"] >= 120 - 0.11 and sim["lockstep"], sim

    # the robots leave home
    snaps = [json.loads(m.data) for m in ros.got("/sim/world")]
    assert snaps, "no /sim/world snapshot reached the test"
    x0, y0, x1, y1 = snaps[-1]["arena"]["home"]
    left = {r["id"] for s in snaps for r in s["robots"] if not (x0 <= r["x"] <= x1 and y0 <= r["y"] <= y1)}
    assert left == {1, 2, 3, 4}, f"robots that ever left home: {sorted(left)}"
    # at least one puck reaches home
    assert summary["pucks_at_home"] >= 1, summary
    # every robot's radio stays within 6 bytes and 1 Hz (the simulator drops and counts anything else)
    for rid in range(1, 5):
        stats = sim["world_stats"][str(rid)]
        assert stats["radio_sent"] > 0, f"robot_{rid} never used its radio"
        assert stats["radio_dropped_size"] == 0 and stats["radio_dropped_rate"] == 0, (rid, stats)
        sent = ros.got(f"/robot_{rid}/radio/tx")
        assert sent and all(len(bytes(m.data)) == 6 for m in sent), f"robot_{rid} sent a packet that is not 6 bytes"
        assert len(sent) <= sim["sim_seconds"] + 1, f"robot_{rid} sent {len(sent)} packets in {sim['sim_seconds']} s"
    # every learner publishes its state
    for rid in range(1, 5):
        states = ros.got(f"/robot_{rid}/learner/state")
        assert states, f"robot_{rid}'s learner published no state"
        st = codec.decode("learner_state", states[-1].data)
        assert st["algorithm"] == "mataric97_social" and len(st["matrix"]) == 6, st
        assert (tmp_path / f"learner_{rid}.json").exists(), f"robot_{rid}'s learner wrote no checkpoint"
    assert (tmp_path / "arena.png").stat().st_size > 10_000
    # every robot logs its counters when it stops (a short run can end before /diagnostics has matched anyone)
    for rid in range(1, 5):
        log = (tmp_path / "logs" / f"robot_{rid}.log").read_text()
        final = [json.loads(ln.split("final counters ", 1)[1]) for ln in log.splitlines() if "final counters " in ln]
        assert final and "deliveries_missing" in final[-1], f"robot_{rid} logged no final counters:\n{log[-1500:]}"

    # the run was recorded, and the recording renders to an animation
    gif = tmp_path / "run.gif"
    r = subprocess.run([SOCBOTS, "render", str(bag), "--output", str(gif), "--speedup", "60", "--width", "400",
                        "--height", "330", "--json"], capture_output=True, text=True, timeout=300, env=child_env())
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["frames"] >= 3 and info["to"] >= 110, info
    from PIL import Image
    with Image.open(gif) as im:
        assert im.size == (400, 330) and im.n_frames == info["frames"]


def _cli_json(args, timeout=600, cwd=None):
    out = subprocess.run([SOCBOTS, *args], capture_output=True, text=True, timeout=timeout, env=child_env(), cwd=cwd)
    assert out.returncode == 0, f"socbots {' '.join(args)} failed:\n{out.stderr[-3000:]}"
    return json.loads(out.stdout)


def _check_learn_json(res, trials):
    from learner_nodes.social import CONDITIONS
    assert 0.0 <= res["converged_fraction"] <= 1.0 and len(res["trials"]) == trials, res.keys()
    for t in res["trials"]:
        assert isinstance(t["converged"], bool) and 0.0 <= t["policy_fraction"] <= 1.0
        assert set(t["rule_learned_s"]) == set(CONDITIONS), t["rule_learned_s"]
        curve = t["policy_fraction_curve"]
        assert len(curve["t"]) == len(curve["fraction"]) >= 2, curve


def test_forage_learn_headless_and_over_the_graph_report_the_same_measures(spawns, tmp_path):
    headless = _cli_json(["forage", "learn", "--reinforcement", "A_do", "--trials", "2", "--minutes", "1",
                          "--seed", "5", "--out", "", "--json", "--quiet"])
    _check_learn_json(headless, 2)
    cwd = tmp_path / "cwd"  # where a folder under runs/ would go
    cwd.mkdir()
    out = tmp_path / "out"
    ros = _cli_json(["forage", "learn", "--ros", "--reinforcement", "A_do", "--trials", "1", "--minutes", "1",
                     "--seed", "5", "--out", str(out), "--json", "--quiet"], cwd=cwd)
    _check_learn_json(ros, 1)
    assert ros["ros"] and (out / "learn_ros_A_do.json").exists()
    # everything the command wrote is under --out: the trial's own folder, the report and its figures
    trial = out / "ros_trials" / "A_do_seed5"
    assert (trial / "logs" / "sim.log").exists() and (trial / "arena.png").exists(), sorted(out.rglob("*"))
    assert ros["graph"]["trials"][0]["output"] == str(trial), ros["graph"]
    assert not (cwd / "runs").exists(), f"--out given, yet the command wrote {sorted((cwd / 'runs').rglob('*'))}"
    report = (out / "report.md").read_text()
    assert "Generated by `socbots forage learn --ros`" in report and "over the ROS graph" in report, report[:500]
    assert (out / "learning_curves.png").exists()
    # the same measures: every key of the headless result and of its trials is in the graph's, and vice versa
    # (beyond what only one of them can know: the headless run's parameters, the graph's "ros" flag)
    assert set(headless) - {"params"} == set(ros) - {"ros", "graph"}, (sorted(headless), sorted(ros))
    assert set(headless["summary"]) == set(ros["summary"]), (sorted(headless["summary"]), sorted(ros["summary"]))
    assert set(headless["trials"][0]) == set(ros["trials"][0]), (sorted(headless["trials"][0]), sorted(ros["trials"][0]))


MINUTE = 60.0  # simulated seconds compared
ALL = 10_000  # decisions kept per robot: all of them


def test_a_headless_run_and_a_lockstep_graph_run_with_one_seed_take_the_same_social_decisions(
        spawns, ros, procs, tmp_path):
    """The README's central claim: the graph runs the headless code. With one seed, every social decision of a
    simulated minute (the time, the condition, the peer and the behaviour chosen) is the same in both, for every
    robot. DDS orders no messages across topics, so this holds only because each bundle names the deliveries it
    comes with and a robot waits for them, and because a robot's gripper command and radio packet are acknowledged
    by the simulator before its cmd_vel answers the tick (README, Architecture).

    The graph is the one `socbots run` starts (the same seeds and arguments), with the robots started first: the
    simulator, and so the first decision, waits until this test has discovered every robot's event publisher
    (events are volatile: one published before the test's subscription matches is lost)."""
    from msgs_json.seeding import world_seed
    from socbots_tools.forage_run import decision, run_trial
    from socbots_tools.launcher import sim_argv, socbots_argv
    from socbots_tools.trial import TrialConfig
    from graph import wait_until
    seed = 3
    headless = run_trial(TrialConfig(mode="A_dov", seed=seed, minutes=MINUTE / 60, first_decisions=ALL))
    headless = headless["first_decisions"]
    for rid in range(1, 5):
        ros.subscribe(f"/robot_{rid}/behaviour/events", String, qos.EVENT)
        procs.start(socbots_argv("robot", "--id", str(rid), "--learner", "A_dov", "--seed", str(seed),
                                 "--checkpoint", str(tmp_path / f"learner_{rid}.json")), name=f"robot_{rid}")
    for rid in range(1, 5):
        topic = f"/robot_{rid}/behaviour/events"
        wait_until(lambda t=topic: ros.node.count_publishers(t) >= 1, 60, f"robot_{rid}'s publisher of {topic}")
    events = ",".join(f"/robot_{rid}/behaviour/events" for rid in range(1, 5))
    sim = procs.start(sim_argv(4, world_seed(seed), "max", True, MINUTE, tmp_path / "sim_summary.json",
                               extra_params={"startup_subscribers": events}), name="sim")
    assert sim.wait(300) == 0, sim.describe()
    for rid in range(1, 5):
        events = [codec.decode("experiment_event", m.data) for m in ros.got(f"/robot_{rid}/behaviour/events")]
        graph = [decision(e) for e in events if e["event"] == "social_condition"]
        assert len(headless[str(rid)]) >= 10, f"robot_{rid} took only {len(headless[str(rid)])} decisions headless"
        assert graph == headless[str(rid)], (f"robot_{rid}'s social decisions differ:\n headless "
                                             f"{headless[str(rid)]}\n graph    {graph}")
