"""The simulator against input that is wrong without being junk: stale lockstep answers for a robot that is not
there, cmd_vel that a ROS user would not mean (wrong frame, a wall-clock stamp, sideways speed), and a summary
file that cannot be written."""
from __future__ import annotations

import json
import signal
import subprocess
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from graph import SOCBOTS, clock_s, diag_values, wait_until
from msgs_json import qos
from msgs_json.conversions import stamp


def _sim(context, **params):
    from sim_bridge.sim_node import SimNode
    return SimNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def _cmd(t: float = 0.0, frame: str = "robot_1/base_link", v: float = 0.0, **axes) -> TwistStamped:
    m = TwistStamped()
    m.header.stamp = stamp(t)
    m.header.frame_id = frame
    m.twist.linear.x = v
    for k, x in axes.items():  # e.g. linear_y=0.3
        part, axis = k.split("_")
        setattr(getattr(m.twist, part), axis, x)
    return m


# ---- stale lockstep answers -------------------------------------------------------------------------------
def test_only_an_answer_to_this_tick_or_the_one_before_brings_an_absent_robot_back(context):
    sim = _sim(context, robots=2, lockstep=True)
    try:
        times = []
        for _ in range(3):
            sim.step()
            times.append(sim.world.time)
        info = {"publication_sequence_number": 1}
        sim.absent.add(2)
        sim.on_cmd_vel(2, _cmd(0.0, "robot_2/base_link"), info)  # stamped 0: no tick of this run
        sim.on_cmd_vel(2, _cmd(times[0], "robot_2/base_link"), info)  # two ticks back
        assert 2 in sim.absent, "a stale answer (stamped 0, or two ticks back) made the simulator wait for the robot again"
        assert sim.counts[2]["stale_answers"] == 2, f"stale answers not counted: {dict(sim.counts[2])}"
        sim.on_cmd_vel(2, _cmd(times[-2], "robot_2/base_link"), info)  # late: the tick before this one
        assert 2 not in sim.absent, "a late answer to the tick before did not bring the robot back"
        assert sim.counts[2]["stale_answers"] == 3 and not sim.answered[2], \
            f"a late answer was taken for this tick: {dict(sim.counts[2])}"
        sim.absent.add(2)
        sim.on_cmd_vel(2, _cmd(times[-1], "robot_2/base_link"), info)
        assert 2 not in sim.absent and sim.answered[2], "an answer to this tick did not bring the robot back"
    finally:
        sim.destroy_node()


def test_a_stale_flood_for_a_robot_with_no_process_does_not_slow_the_lockstep_world(ros, procs):
    # robot_2 has no process; something publishes TwistStamped stamped 0 on its cmd_vel at 20 Hz (the audit's
    # flood took the world from rtf ~30 to ~0.5: every stale answer made it wait lockstep_timeout_s again)
    sim = procs.start([SOCBOTS, "sim", "--robots", "2", "--seed", "3", "--rtf", "max", "--lockstep", "--ros-args",
                       "-p", "startup_timeout_s:=3.0"], name="sim")
    ros.subscribe("/clock", Clock, qos.CLOCK)
    ros.subscribe("/diagnostics", DiagnosticArray)
    for topic in ("/clock", "/diagnostics"):
        wait_until(lambda topic=topic: ros.node.count_publishers(topic) > 0, 30, f"the simulator's {topic}")
    flood = ros.publisher("/robot_2/cmd_vel", TwistStamped)
    stale = _cmd(0.0, "robot_2/base_link")
    ros.node.create_timer(0.05, lambda: flood.publish(stale))  # wall clock: this harness is not on sim time
    ros.wait_for_subscribers("/robot_2/cmd_vel", 1, timeout=30)
    robot = procs.start([SOCBOTS, "robot", "--id", "1", "--behaviour", "pattern"], name="robot_1")
    wait_until(lambda: ros.got("/clock") and clock_s(ros.got("/clock")[-1]) > 3.0, 60,
               "/clock past 3 s in lockstep\n" + sim.describe() + robot.describe())
    t0, w0 = clock_s(ros.got("/clock")[-1]), time.monotonic()
    wait_until(lambda: clock_s(ros.got("/clock")[-1]) > t0 + 30.0, 30,
               f"30 simulated s within 30 wall s under the stale flood (rtf >= 1; at {t0:.1f} s sim then)\n"
               + sim.describe())
    rtf = 30.0 / (time.monotonic() - w0)

    def counted():
        v = diag_values(ros.got("/diagnostics"), "sim: robot_2")
        return v if v and int(v["stale_answers"]) >= 20 else None
    v = wait_until(counted, 30, "/diagnostics counting robot_2's stale answers")
    assert int(v["lockstep_timeouts"]) == 1, (
        f"robot_2 timed out {v['lockstep_timeouts']} times: its stale answers made the simulator wait for it again "
        f"(rtf {rtf:.1f})")


# ---- cmd_vel a ROS user would not mean --------------------------------------------------------------------
ODDITIES = ("cmd_vel_wrong_frame", "cmd_vel_future_stamp", "cmd_vel_ignored_axes")


@pytest.mark.parametrize("odd,msg", [
    ("cmd_vel_wrong_frame", _cmd(frame="map", v=0.2)),
    ("cmd_vel_wrong_frame", _cmd(frame="robot_2/base_link", v=0.2)),
    ("cmd_vel_future_stamp", _cmd(t=1.8e9, v=0.2)),  # a wall-clock stamp
    ("cmd_vel_ignored_axes", _cmd(v=0.2, linear_y=0.3)),
    ("cmd_vel_ignored_axes", _cmd(v=0.2, angular_x=0.1)),
    (None, _cmd(v=0.2)),
    (None, _cmd(frame="", v=0.2)),  # as ros2 topic pub and teleop tools send it
    (None, _cmd(frame="base_link", v=0.2)),  # as nav2 sends it
])
def test_odd_cmd_vel_is_taken_as_before_and_counted(context, odd, msg):
    sim = _sim(context, robots=1, startup_timeout_s=0.0)
    taken = []
    inner = sim.world.set_cmd_vel
    sim.world.set_cmd_vel = lambda r, v, w: taken.append((r, v, w)) or inner(r, v, w)
    try:
        sim.on_cmd_vel(1, msg, {"publication_sequence_number": 1})
        assert taken == [(1, 0.2, 0.0)], f"the command was not taken as (v, w) = (0.2, 0): {taken}"
        counted = {k: sim.counts[1][k] for k in ODDITIES if sim.counts[1][k]}
        assert counted == ({odd: 1} if odd else {}), f"expected {odd or 'nothing'} counted, got {counted}"
        vals = {kv.key: kv.value for s in sim.diagnostics_msg().status if s.name == "sim: robot_1" for kv in s.values}
        assert all(k in vals for k in ODDITIES), f"/diagnostics lacks some of {ODDITIES}: {sorted(vals)}"
    finally:
        sim.destroy_node()


def test_a_far_future_stamp_in_lockstep_is_a_stale_answer_not_a_future_stamp(context):
    sim = _sim(context, robots=1, lockstep=True)
    try:
        sim.step()
        sim.on_cmd_vel(1, _cmd(t=1.8e9, v=0.2), {"publication_sequence_number": 1})
        assert sim.counts[1]["stale_answers"] == 1 and not sim.counts[1]["cmd_vel_future_stamp"], dict(sim.counts[1])
    finally:
        sim.destroy_node()


def test_a_flood_of_odd_cmd_vel_is_counted_every_time_and_warned_about_at_most_once_a_second(context, capfd):
    sim = _sim(context, robots=1, startup_timeout_s=0.0)
    try:
        capfd.readouterr()
        t0 = time.monotonic()
        for k in range(300):
            sim.on_cmd_vel(1, _cmd(frame="map", v=0.1, linear_y=0.1), {"publication_sequence_number": k + 1})
        wall = time.monotonic() - t0
        err = capfd.readouterr().err
        assert sim.counts[1]["cmd_vel_wrong_frame"] == 300 and sim.counts[1]["cmd_vel_ignored_axes"] == 300, \
            dict(sim.counts[1])
        for cause in ("cmd_vel_wrong_frame", "cmd_vel_ignored_axes"):
            n = err.count(cause)
            assert 1 <= n <= 2 + 2 * wall, f"{cause} logged {n} times for 300 messages in {wall:.2f} s:\n{err[-2000:]}"
    finally:
        sim.destroy_node()


# ---- summary_file -----------------------------------------------------------------------------------------
def _sim_run(*params, timeout=60):
    argv = [SOCBOTS, "sim", "--robots", "1", "--rtf", "max", "--duration", "0.5", "--ros-args",
            "-p", "startup_timeout_s:=0.0"]
    for p in params:
        argv += ["-p", p]
    p = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    return p.returncode, (p.stdout + p.stderr).strip()


def test_a_summary_file_that_cannot_be_made_is_refused_at_start_in_one_line(spawns, tmp_path):
    (tmp_path / "afile").write_text("")
    bad = tmp_path / "afile" / "s.json"  # under a file: no folder can be made there, not even by root
    rc, out = _sim_run(f"summary_file:={bad}")
    assert rc == 2 and len(out.splitlines()) == 1, f"exit {rc}, {len(out.splitlines())} lines:\n{out}"
    assert "summary_file" in out and "not a folder" in out, out


def test_a_summary_file_in_missing_folders_is_written_and_the_folders_made(spawns, tmp_path):
    path = tmp_path / "new" / "deeper" / "s.json"
    rc, out = _sim_run(f"summary_file:={path}")
    assert rc == 0, f"exit {rc}:\n{out}"
    assert path.exists(), f"no summary at {path}:\n{out}"
    assert json.loads(path.read_text())["sim_seconds"] == pytest.approx(0.5, abs=0.11)


def test_setting_a_summary_file_that_cannot_be_made_is_refused_with_the_reason(ros, procs, tmp_path):
    (tmp_path / "afile").write_text("")
    sim = procs.start([SOCBOTS, "sim", "--robots", "1", "--rtf", "1", "--ros-args", "-p", "startup_timeout_s:=0.0"],
                      name="sim")
    res = ros.set_parameter("/sim", "summary_file", str(tmp_path / "afile" / "x.json"))
    assert not res.successful and "not a folder" in res.reason, f"a summary_file under a file was not refused: {res}"
    assert ros.get_parameters("/sim", ["summary_file"]) == {"summary_file": ""}, "the refused value was kept"
    good = tmp_path / "later" / "s.json"
    res = ros.set_parameter("/sim", "summary_file", str(good))
    assert res.successful, f"a summary_file whose folder can be made was refused: {res.reason}"
    sim.kill(signal.SIGINT)  # Ctrl-C
    rc = sim.wait(30)
    out = sim.output()
    assert rc == 0 and "Traceback" not in out, f"exit {rc}:\n{out[-3000:]}"
    assert good.exists() and "sim_seconds" in json.loads(good.read_text()), f"no summary at {good}:\n{out[-3000:]}"


def test_a_summary_that_cannot_be_written_at_the_stop_goes_to_stderr_and_the_simulator_exits_cleanly(ros, procs,
                                                                                                     tmp_path):
    path = tmp_path / "s.json"
    sim = procs.start([SOCBOTS, "sim", "--robots", "1", "--rtf", "4", "--ros-args", "-p", "startup_timeout_s:=0.0",
                       "-p", f"summary_file:={path}"], name="sim")
    ros.subscribe("/clock", Clock, qos.CLOCK)
    wait_until(lambda: ros.got("/clock") and clock_s(ros.got("/clock")[-1]) > 1.0, 60,
               "/clock past 1 s\n" + sim.describe())
    path.mkdir()  # the file's place is taken by a folder: the write at the stop fails
    sim.kill(signal.SIGINT)  # Ctrl-C
    rc = sim.wait(30)
    out = sim.output()
    assert rc == 0 and "Traceback" not in out, f"the simulator's stop failed (exit {rc}):\n{out[-3000:]}"
    lines = [ln for ln in out.splitlines() if "cannot write the summary" in ln]
    assert len(lines) == 1 and str(path) in lines[0], f"expected one line naming {path}:\n{out[-3000:]}"
    start = out.index("{", out.index(lines[0]))
    summary, _ = json.JSONDecoder().raw_decode(out[start:])
    assert summary["sim_seconds"] > 1.0 and "counts" in summary, f"the summary on stderr is not whole: {summary}"


# ---- the clock owner on its own clock; the world's warnings through the node's logger --------------------------
def test_the_simulator_refuses_use_sim_time_at_start_in_one_line(spawns):
    rc, out = _sim_run("use_sim_time:=true")
    assert rc == 2 and len(out.splitlines()) == 1 and "use_sim_time" in out and "/clock" in out, \
        f"exit {rc}, {len(out.splitlines())} lines:\n{out}"


def test_setting_use_sim_time_on_the_simulator_is_refused_and_a_clock_rate_over_100_hz_too(ros, procs):
    sim = procs.start([SOCBOTS, "sim", "--robots", "1", "--rtf", "1", "--ros-args", "-p", "startup_timeout_s:=0.0"],
                      name="sim")
    res = ros.set_parameter("/sim", "use_sim_time", True)
    assert not res.successful and "/clock" in res.reason, f"use_sim_time true was not refused: {res}"
    res = ros.set_parameter("/sim", "clock_rate_hz", 200.0)
    assert not res.successful, "a /clock rate of 200 Hz was taken (ROS asks for at most 100)"
    assert ros.get_parameters("/sim", ["use_sim_time", "clock_rate_hz"]) == {"use_sim_time": False,
                                                                             "clock_rate_hz": 100.0}, sim.describe()


def test_the_worlds_warnings_come_out_through_the_nodes_rclpy_logger(context, capfd):
    import logging
    sim = _sim(context, robots=1)
    try:
        logging.getLogger("sim_bridge.world").warning("robot %d lost puck %d", 1, 10)
        err = capfd.readouterr().err
        line = next((ln for ln in err.splitlines() if "robot 1 lost puck 10" in ln), "")
        assert "[WARN]" in line and "[sim]" in line, f"not through the node's logger: {line!r}\n{err[-2000:]}"
        assert err.count("robot 1 lost puck 10") == 1, f"printed more than once:\n{err[-2000:]}"
    finally:
        sim.destroy_node()
    _assert_no_bridge_left("after destroy_node")


def _assert_no_bridge_left(when: str):
    """No WorldLogBridge on the world's logger and the logger propagates again (other handlers, such as pytest's
    capture of non-propagating loggers, are not the bridge's)."""
    import logging
    from sim_bridge.sim_node import WorldLogBridge
    log = logging.getLogger("sim_bridge.world")
    left = [h for h in log.handlers if isinstance(h, WorldLogBridge)]
    assert not left and not WorldLogBridge._open, f"{when}: the bridge outlived its node: {left or WorldLogBridge._open}"
    assert log.propagate, f"{when}: sim_bridge.world no longer propagates: its warnings would reach no handler"


def test_a_refused_start_leaves_no_log_bridge(context):
    from msgs_json.arena import ConfigError
    with pytest.raises(ConfigError, match="parks 15 robots"):
        _sim(context, robots=15)  # the default home parks fewer: refused after the node declared its parameters
    _assert_no_bridge_left("after a refused start")
