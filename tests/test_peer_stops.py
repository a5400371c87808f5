"""A process of a graph that stops by itself, on a signal of its own, stops the run, which says so and keeps what
it had: `socbots run` (a robot or the simulator stopped by SIGTERM, which they handle and exit 0) and
`socbots troupe` (Ctrl-C, or its simulator stopped). And the instructor refuses a ground truth stamped far ahead
of its clock, which would otherwise hold its next iteration back for good."""
from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest
from graph import SOCBOTS, wait_until
from rosgraph_msgs.msg import Clock

from msgs_json import qos


def child_of(parent: int, *words: str) -> int | None:
    """The pid of a child process of ``parent`` whose command line holds ``words`` in this order, or None."""
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            argv = (d / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == parent and any(argv[i:i + len(words)] == list(words) for i in range(len(argv))):
            return int(d.name)
    return None


def started_graph(ros, procs, argv, name):
    ros.subscribe("/clock", Clock, qos.CLOCK)
    proc = procs.start(argv, name=name)
    wait_until(lambda: len(ros.got("/clock")) >= 20 or not proc.alive(), 90, f"the {name}'s /clock\n{proc.describe()}")
    assert proc.alive(), f"the {name} ended before the test stopped one of its processes\n{proc.describe()}"
    return proc


@pytest.mark.parametrize("who, words", [("robot_2", ("robot", "--id", "2")), ("sim", ("sim", "--robots"))])
def test_a_run_whose_process_is_sigtermed_fails_at_once_naming_it_and_keeps_the_checkpoints(who, words, ros, procs,
                                                                                            tmp_path):
    out = tmp_path / "run"
    run = started_graph(ros, procs, [SOCBOTS, "run", "--robots", "2", "--minutes", "30", "--rtf", "5", "--quiet",
                                     "--output", str(out)], "run")
    pid = child_of(run.popen.pid, *words)
    assert pid, f"no {who} process under the run\n{run.describe()}"
    os.kill(pid, signal.SIGTERM)
    rc = run.wait(60)  # not the 30 simulated minutes (6 wall minutes at rtf 5), nor its wall timeout
    summary = out / "summary.json"
    assert summary.exists(), f"no summary.json after {who} was stopped (exit {rc})\n{run.describe()}"
    s = json.loads(summary.read_text())
    assert s["state"] == f"failed:{who}" and rc == 1, f"{who} stopped: state {s['state']!r}, exit {rc}"
    assert s["sim_seconds"] < s["duration_s"], s
    assert f"{who} stopped before the end of the run" in run.output(), f"the run did not say so\n{run.describe()}"
    for rid in (1, 2):
        assert (out / f"learner_{rid}.json").exists(), f"robot_{rid} kept no checkpoint\n{run.describe()}"


def test_a_troupe_stopped_by_ctrl_c_keeps_its_iterations_and_every_members_learner(ros, procs, tmp_path):
    out = tmp_path / "troupe"
    troupe = started_graph(ros, procs, [SOCBOTS, "troupe", "--size", "3", "--members", "2", "--seed", "1",
                                        "--rtf", "5", "--output", str(out)], "troupe")
    wait_until(lambda: "iteration 2:" in _log(out, "instructor") or not troupe.alive(), 90,
               f"two iterations in the instructor's log\n{troupe.describe()}")
    troupe.kill(signal.SIGINT)
    rc = troupe.wait(60)
    res_file = out / "troupe.json"
    assert res_file.exists(), f"no troupe.json after Ctrl-C (exit {rc})\n{troupe.describe()}"
    res = json.loads(res_file.read_text())
    assert res["state"] == "interrupted" and res["stopped_early"] and not res["converged"] and rc == 1, \
        {k: v for k, v in res.items() if k != "history"}
    assert res["executed"] >= 2 and len(res["history"]) == res["executed"], \
        f"{res['executed']} iterations executed, {len(res['history'])} in the history"
    for rid in (1, 2):
        cp = out / f"learner_{rid}.json"
        assert cp.exists(), f"robot_{rid} kept no learner checkpoint\n{troupe.describe()}"
    assert "stopped (interrupted) before the end" in troupe.output(), troupe.describe()
    assert "troupe iterations" in troupe.output(), f"no progress bar on stderr\n{troupe.describe()}"


def test_the_troupes_progress_counts_the_instructors_logged_iterations_as_its_log_grows(tmp_path):
    from socbots_tools.troupe_graph import IterationCount
    log = tmp_path / "instructor.log"
    count = IterationCount(log)
    assert count.poll() == 0  # no log yet
    log.write_bytes(b"[INFO] [1.0] [instructor]: waiting\n[INFO] [2.0] [instructor]: iteration 1: input 0 -> +\n"
                    b"[INFO] [3.0] [instructor]: itera")
    assert count.poll() == 1, "the first iteration line"
    with open(log, "ab") as f:
        f.write(b"tion 2: input 1 -> -\n")
    assert count.poll() == 2, "a line finished by a later write is counted once it ends"
    assert count.poll() == 2, "nothing new"


def test_a_troupe_whose_simulator_stops_ends_at_once_saying_so(ros, procs, tmp_path):
    out = tmp_path / "troupe"
    troupe = started_graph(ros, procs, [SOCBOTS, "troupe", "--size", "3", "--members", "2", "--seed", "1",
                                        "--rtf", "5", "--output", str(out)], "troupe")
    pid = child_of(troupe.popen.pid, "sim", "--robots")
    assert pid, f"no simulator under the troupe\n{troupe.describe()}"
    os.kill(pid, signal.SIGTERM)
    rc = troupe.wait(60)  # not its 900 s wall timeout
    res = json.loads((out / "troupe.json").read_text())
    assert res["state"] == "failed:sim" and not res["converged"] and rc == 1, \
        {k: v for k, v in res.items() if k != "history"}


def _log(out: Path, name: str) -> str:
    try:
        return (out / "logs" / f"{name}.log").read_text(errors="replace")
    except OSError:
        return ""


def _truth(t: float):
    from nav_msgs.msg import Odometry
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = int(t), int(round((t - int(t)) * 1e9))
    m.pose.pose.orientation.w = 1.0
    return m


def test_the_instructor_refuses_a_ground_truth_stamped_far_ahead_and_goes_on(context):
    """Without the check, the forged stamp became the iteration's IR time, and the next reinforcement waited for
    the simulation to reach it (a troupe stalled for good after one message)."""
    from robot_nodes.instructor_node import FUTURE_MARGIN_S, InstructorNode
    from geometry_msgs.msg import TwistStamped
    node = InstructorNode(context=context)  # on the wall clock here: "now" is about 1.7e9 s
    try:
        node.on_leader_cmd(TwistStamped())  # robot_1 has been heard: the first IR may go out
        now = node.get_clock().now().nanoseconds * 1e-9
        node.on_truth(1, _truth(now + 1e6))
        assert node.rejected_truth == 1 and node.core.t_ir is None, \
            f"a stamp 1e6 s ahead was taken (t_ir {node.core.t_ir}, refused {node.rejected_truth})"
        node.on_truth(1, _truth(now + FUTURE_MARGIN_S / 2))  # within the margin: the clock may lag the ticks
        assert node.rejected_truth == 1 and node.core.t_ir is not None, "a plausible ground truth started no iteration"
        assert node.result()["rejected_ground_truth"] == 1
    finally:
        node.destroy_node()
