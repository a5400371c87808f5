"""The fault suite: real processes over real DDS, killed, restarted, starved of disk and lied to.

Each test starts what it needs (the simulator free-running, robots as `socbots robot` processes), does one
harmful thing, and checks from outside what must hold. Deadline-polled; each takes a few to ~25 wall seconds.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String, UInt8MultiArray

from graph import SOCBOTS, wait_until
from msgs_json.rosenv import child_env
from msgs_json import qos, topics

pytestmark = [pytest.mark.graph]  # every fault test starts processes or holds a simulator for long


def sim_argv(robots: int, rtf: str = "1", *params: str) -> list[str]:
    ps = ["startup_timeout_s:=0.0", "diagnostics_period_s:=0.5", *params]
    return [SOCBOTS, "sim", "--robots", str(robots), "--rtf", rtf, "--ros-args",
            *[x for p in ps for x in ("-p", p)]]


def robot_argv(rid: int, *args: str, params: tuple[str, ...] = ()) -> list[str]:
    argv = [SOCBOTS, "robot", "--id", str(rid), *args]
    return argv + (["--ros-args", *[x for p in params for x in ("-p", p)]] if params else [])


def sim_time(ros) -> float:
    got = ros.got(topics.CLOCK)
    return got[-1].clock.sec + got[-1].clock.nanosec * 1e-9 if got else -1.0


def robot_diag(ros, rid: int) -> dict:
    """The simulator's latest /diagnostics values for one robot."""
    for arr in reversed(ros.got(topics.DIAGNOSTICS)):
        for st in arr.status:
            if st.name == f"sim: robot_{rid}":
                return {kv.key: kv.value for kv in st.values}
    return {}


def _watch(ros, *extra):
    ros.subscribe(topics.CLOCK, Clock, qos.CLOCK)
    ros.subscribe(topics.DIAGNOSTICS, DiagnosticArray, qos.EVENT)
    for t, cls, q in extra:
        ros.subscribe(t, cls, q)


# ---- every stop keeps what was learned -------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_robot_stopped_by_signal_leaves_a_checkpoint_stamped_at_the_stop(ros, procs, tmp_path, sig):
    _watch(ros)
    ckpt = tmp_path / "learner_1.json"
    procs.start(sim_argv(1), name="sim")
    bot = procs.start(robot_argv(1, "--checkpoint", str(ckpt), params=("checkpoint_period_s:=0.0",)), name="robot_1")
    wait_until(lambda: sim_time(ros) >= 6.0, 40, "6 simulated seconds")
    assert not ckpt.exists() or json.loads(ckpt.read_text())["stamp"] < 1.0, "periodic saves were not off"
    t_stop = sim_time(ros)
    bot.kill(sig)
    rc = bot.wait(15)
    assert rc == 0, f"robot exited with {rc} on {sig.name}\n{bot.describe()}"
    assert ckpt.exists(), f"no checkpoint after {sig.name}\n{bot.describe()}"
    stamp = json.loads(ckpt.read_text())["stamp"]
    assert abs(stamp - t_stop) <= 1.0, f"checkpoint stamped {stamp:.2f} s for a stop at {t_stop:.2f} s"
    assert "Traceback" not in bot.output(), bot.describe()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_simulator_stopped_by_signal_exits_cleanly_with_its_summary(procs, tmp_path, sig):
    summary = tmp_path / "sim.json"
    sim = procs.start(sim_argv(1, "1", f"summary_file:={summary}"), name="sim")
    wait_until(lambda: "simulating 1 robots" in sim.output(), 30, "the simulator to start")
    sim.kill(sig)
    assert sim.wait(15) == 0, sim.describe()
    assert json.loads(summary.read_text())["robots"] == 1, "no summary written on the signal"


_RACE = """
import sys
import rclpy
from rclpy.executors import SingleThreadedExecutor
from msgs_json.rosutil import spin_node

class Node:
    def create_timer(self, *args, **kwargs):
        pass

    def destroy_node(self):
        print("destroyed", flush=True)

def spin(self):  # as rclpy's deferred signal handler can leave it: context shut down while a wait set is made
    if sys.argv[1] == "signal":
        rclpy.shutdown()
    raise RuntimeError("failed to initialize wait set: the given context is not valid")

SingleThreadedExecutor.spin = spin
sys.exit(spin_node(Node))
"""


def test_a_signal_racing_the_executor_still_ends_the_process_cleanly_and_other_errors_still_raise(spawns):
    import sys
    done = subprocess.run([sys.executable, "-c", _RACE, "signal"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "destroyed" in done.stdout, done.stdout + done.stderr
    done = subprocess.run([sys.executable, "-c", _RACE, "bug"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and "destroyed" in done.stdout and "RuntimeError" in done.stderr, \
        done.stdout + done.stderr


_SILENT_SHUTDOWN = """
import sys, threading
import rclpy
from rclpy.node import Node
from msgs_json.rosutil import spin_node

spinning = threading.Event()

class Probe(Node):
    def __init__(self):
        super().__init__("shutdown_probe")
        self.once = self.create_timer(0.05, self.first)

    def first(self):  # the executor is spinning: it goes back to waiting after this callback
        self.once.cancel()
        spinning.set()

    def destroy_node(self):
        print("destroyed", flush=True)
        super().destroy_node()

def later():  # the context shut down without waking the executor, as a signal just after the wait set was made
    spinning.wait(30)
    with rclpy.get_default_context().handle:
        rclpy.get_default_context().handle.shutdown()
threading.Thread(target=later, daemon=True).start()
sys.exit(spin_node(Probe))
"""


def test_a_context_shut_down_without_a_wake_up_still_ends_spin_node(spawns):
    import sys
    try:
        done = subprocess.run([sys.executable, "-c", _SILENT_SHUTDOWN], capture_output=True, text=True, timeout=30)
    except subprocess.TimeoutExpired:
        raise AssertionError("spin_node still spinning 29 s after its context was shut down") from None
    assert done.returncode == 0 and "destroyed" in done.stdout, done.stdout + done.stderr


_SLOW_BUILD = """
import sys
from rclpy.node import Node
from msgs_json.rosutil import spin_node

class Probe(Node):
    def destroy_node(self):
        print("destroyed", flush=True)
        super().destroy_node()

def build():  # the first node is in the graph; the rest of the process is still being built
    first = Probe("slow_build_probe")
    print("built", flush=True)
    sys.stdin.readline()  # until the test has sent its signal
    second = Probe("slow_build_probe_2")  # on a context rclpy's handler had shut down, this raised
    print("factory returned", flush=True)
    return [first, second]

sys.exit(spin_node(build))
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_the_nodes_are_built_still_destroys_every_node(spawns, sig):
    import sys
    p = subprocess.Popen([sys.executable, "-c", _SLOW_BUILD], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=child_env())
    try:
        assert p.stdout.readline().strip() == "built", p.stderr.read()  # readline waits for it: no sleep
        p.send_signal(sig)
        out, err = p.communicate("signal sent\n", timeout=30)  # the build goes on
    finally:
        p.kill()
    assert p.returncode == 0, f"exit {p.returncode} after {sig.name} during the build\n{out}\n{err}"
    assert "factory returned" in out, f"{sig.name} cut the build short:\n{out}\n{err}"
    assert out.count("destroyed") == 2, \
        f"the nodes built around {sig.name} were not both destroyed (so not saved):\n{out}\n{err}"


KINDS = {  # argv, and the node that shows it is up
    "troupe_leader": (lambda ck: robot_argv(1, "--role", "leader", "--checkpoint", ck), "learner"),
    "pattern_robot": (lambda ck: robot_argv(1, "--behaviour", "pattern"), "pattern"),
    "instructor": (lambda ck: [SOCBOTS, "instructor", "--size", "2", "--members", "2"], "instructor"),
}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("kind", KINDS)
def test_every_other_process_kind_exits_cleanly_on_a_signal(ros, procs, tmp_path, kind, sig):
    ckpt = tmp_path / "member.json"
    argv, node = KINDS[kind]
    # the node that shows this process is up gets a name of its own: another test's process of the same kind,
    # still in the graph, must not pass for it (its signal had then come while this one was importing)
    own = f"{node}_{os.getpid()}_{tmp_path.name}".replace("-", "_")
    p = procs.start([*argv(str(ckpt)), "--ros-args", "-r", f"{node}:__node:={own}"], name=kind)
    wait_until(lambda: not p.alive() or own in ros.node.get_node_names(), 30, f"{kind}'s {node} node ({own}) in the graph")
    assert p.alive(), p.describe()
    p.kill(sig)
    assert p.wait(15) == 0, f"{kind} did not exit 0 on {sig.name}\n{p.describe()}"
    assert "Traceback" not in p.output(), p.describe()
    if kind == "troupe_leader":
        assert ckpt.exists(), f"the leader exited 0 on {sig.name} without saving {ckpt.name}\n{p.describe()}"
        assert json.loads(ckpt.read_text())["checkpoint"]["algorithm"] == "interval_estimation/leader"


def test_robot_killed_with_sigkill_resumes_from_its_checkpoint(ros, procs, tmp_path):
    _watch(ros, (topics.robot_topic(1, topics.LEARNER_STATE), String, qos.LATCHED))
    ckpt = tmp_path / "learner_1.json"
    procs.start(sim_argv(1, "4"), name="sim")
    bot = procs.start(robot_argv(1, "--checkpoint", str(ckpt)), name="robot_1")
    wait_until(lambda: ckpt.exists() and json.loads(ckpt.read_text())["stamp"] >= 10.0, 40,
               "a periodic checkpoint at 10 simulated s or later")
    bot.kill(signal.SIGKILL)
    bot.wait(10)
    saved = json.loads(ckpt.read_text())
    n_before = len(ros.got(topics.robot_topic(1, topics.LEARNER_STATE)))
    again = procs.start(robot_argv(1, "--checkpoint", str(ckpt)), name="robot_1_again")
    wait_until(lambda: "resumed from" in again.output(), 30, f"the restarted robot to resume\n{again.describe()}")
    states = ros.wait_for(topics.robot_topic(1, topics.LEARNER_STATE), n_before + 1, 20)
    first = json.loads(states[n_before].data)
    assert first["matrix"] == saved["matrix"], "the restarted learner did not start from the checkpoint's matrix"
    assert first["stamp"] >= saved["stamp"] - 1e-6


# ---- a restarted simulator resumes the society ------------------------------------------------------
def test_after_a_simulator_restart_every_robot_transmits_within_15_s_of_the_new_clock(ros, procs):
    tx = [topics.robot_topic(r, topics.RADIO_TX) for r in (1, 2)]
    _watch(ros, *[(t, UInt8MultiArray, qos.COMMAND) for t in tx])
    sim = procs.start(sim_argv(2, "3"), name="sim")
    bots = [procs.start(robot_argv(r), name=f"robot_{r}") for r in (1, 2)]
    wait_until(lambda: sim_time(ros) >= 25.0 and all(ros.got(t) for t in tx), 60,
               "25 simulated seconds with both robots transmitting")
    sim.kill(signal.SIGKILL)
    sim.wait(10)
    sent_before = {t: len(ros.got(t)) for t in tx}
    n_clock = len(ros.got(topics.CLOCK))
    procs.start(sim_argv(2, "3"), name="sim_again")
    wait_until(lambda: len(ros.got(topics.CLOCK)) > n_clock and sim_time(ros) < 20.0, 30, "the new simulator's clock")
    wait_until(lambda: all(len(ros.got(t)) > sent_before[t] for t in tx) or sim_time(ros) > 15.0, 40,
               "radio from every robot, or 15 s of the new clock")
    silent = [t for t in tx if len(ros.got(t)) == sent_before[t]]
    assert not silent, (f"no radio on {silent} within 15 s of the new clock (at {sim_time(ros):.1f} s)\n"
                        + "\n".join(b.describe() for b in bots))
    assert all("new epoch" in b.output() for b in bots), "a robot did not log the new epoch"


# ---- a full disk ------------------------------------------------------------------------------------
@pytest.fixture
def tiny_disk(spawns, tmp_path):
    folder = tmp_path / "tiny"
    folder.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4k", "tmpfs", str(folder)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


def test_a_full_checkpoint_disk_is_logged_once_retried_and_never_crashes_the_robot(ros, procs, tiny_disk):
    cmd = topics.robot_topic(1, topics.CMD_VEL)
    _watch(ros, (cmd, TwistStamped, qos.COMMAND))
    ckpt = tiny_disk / "learner_1.json"
    procs.start(sim_argv(1, "4"), name="sim")
    bot = procs.start(robot_argv(1, "--checkpoint", str(ckpt)), name="robot_1")
    wait_until(lambda: "cannot write checkpoint" in bot.output(), 30, f"the failed save logged\n{bot.describe()}")
    wait_until(lambda: sim_time(ros) >= 8.0, 30, "8 simulated seconds with the disk full")
    n = len(ros.got(cmd))
    wait_until(lambda: len(ros.got(cmd)) > n + 20, 20, "the robot still driving with its disk full")
    assert bot.output().count("cannot write checkpoint") == 1, "the failure was logged more than once"
    subprocess.run(["mount", "-o", "remount,size=1m", str(tiny_disk)], check=True)
    wait_until(lambda: ckpt.exists() and "written again" in bot.output(), 20, "the save retried once there is room")
    assert bot.alive() and "Traceback" not in bot.output(), bot.describe()


# ---- no process speaks for a robot it is not ----------------------------------------------------------
def test_spoofed_headers_never_reach_a_receiver_and_a_second_cmd_vel_publisher_is_refused(ros, procs):
    rx1 = topics.robot_topic(1, topics.RADIO_RX)
    _watch(ros, (rx1, UInt8MultiArray, qos.EVENT))
    procs.start(sim_argv(3, "1"), name="sim")
    procs.start(robot_argv(1, "--behaviour", "pattern"), name="robot_1")
    # this test process is robot 3's only voice; it also tries to drive robot 1, which has its own
    tx3 = ros.publisher(topics.robot_topic(3, topics.RADIO_TX), UInt8MultiArray)
    intruder = ros.publisher(topics.robot_topic(1, topics.CMD_VEL), TwistStamped)
    ros.wait_for_subscribers(topics.robot_topic(3, topics.RADIO_TX), 1, 30)
    wait_until(lambda: robot_diag(ros, 1).get("cmd_vel_received", "0") != "0", 30, "robot 1's driver answering")

    def attack():
        spoof, own = UInt8MultiArray(), UInt8MultiArray()
        spoof.data = bytes([0x12, 0xAA, 0, 0, 0, 0])  # sent on robot 3's topic, claiming to be robot 2
        own.data = bytes([0x13, 0xBB, 0, 0, 0, 0])
        tx3.publish(spoof)
        tx3.publish(own)
        for _ in range(5):
            intruder.publish(TwistStamped())
        d1, d3 = robot_diag(ros, 1), robot_diag(ros, 3)
        return (int(d1.get("foreign_publisher", 0)) >= 20 and int(d3.get("world_radio_dropped_sender", 0)) >= 3
                and any(bytes(m.data)[1] == 0xBB for m in ros.got(rx1)))
    wait_until(attack, 40, "foreign cmd_vel refused, spoofed packets dropped, robot 3's own packet delivered")
    senders = {bytes(m.data)[0] & 0x0F for m in ros.got(rx1)}
    assert senders == {3}, f"robot 1 heard packets with senders {senders}; only robot 3 sent any"
    assert not any(bytes(m.data)[1] == 0xAA for m in ros.got(rx1)), "a spoofed packet reached robot 1"


def test_robots_warn_when_clock_has_a_second_publisher(ros, procs):
    _watch(ros)
    procs.start(sim_argv(1, "1"), name="sim")
    bot = procs.start(robot_argv(1, "--behaviour", "pattern"), name="robot_1")
    ros.publisher(topics.CLOCK, Clock, qos.CLOCK)  # never publishes: being there is enough to be suspicious
    wait_until(lambda: "/clock has 2 publishers" in bot.output(), 30, f"the robot's warning\n{bot.describe()}")


# ---- a long run -----------------------------------------------------------------------------------------------
def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise AssertionError(f"no VmRSS for pid {pid}")


def test_simulator_memory_stays_flat_over_ten_simulated_minutes_of_15_robots_and_junk(ros, procs, tmp_path):
    """The largest graph (15 robots) for 10 simulated minutes at full speed, while a foreign process floods robot
    commands with junk: the simulator's memory after the first simulated minute grows by less than 15 MB."""
    from msgs_json.arena import scaled_config
    cfg = tmp_path / "arena15.json"
    cfg.write_text(json.dumps(scaled_config(15)))
    _watch(ros)
    # watchdog_timeout_s at its maximum (3600 s): no watchdog stop within the run
    argv = [SOCBOTS, "sim", "--robots", "15", "--rtf", "max", "--config", str(cfg), "--ros-args",
            "-p", "startup_timeout_s:=0.0", "-p", "watchdog_timeout_s:=3600.0"]
    sim = procs.start(argv, name="sim")
    junk = [ros.publisher(topics.robot_topic(r, topics.GRIPPER_COMMAND), String) for r in (1, 8, 15)]
    deep = String(data="[" * 5000 + "]" * 5000)

    def at(t: float):
        for p in junk:
            p.publish(deep)
        return sim_time(ros) >= t or not sim.alive()
    wait_until(lambda: at(60.0), 120, "60 simulated seconds")
    base = _rss_mb(sim.popen.pid)
    wait_until(lambda: at(600.0), 400, "600 simulated seconds")
    assert sim.alive(), sim.describe()
    grown = _rss_mb(sim.popen.pid) - base
    assert grown < 15.0, f"the simulator grew by {grown:.1f} MB between 60 and 600 simulated s (from {base:.1f} MB)"
    wait_until(lambda: int(robot_diag(ros, 8).get("rejected_gripper", 0)) > 0, 10, "the junk rejected and counted")
