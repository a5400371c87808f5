"""A learner's periodic checkpoints keep being written whatever its clock does (README, Reliability).

A clock jump or a change of clock is a new epoch that saves at once (a flood of them: at most every
``MIN_SAVE_GAP_S``), a steady-clock bound saves when the clock stands still, the "clock jumped" warning is
throttled and counted, and ``use_sim_time`` cannot change while a learner runs. The core is
:mod:`learner_nodes.epoch_clock`; the graph tests run a real simulator and a real robot process over DDS.
"""
from __future__ import annotations

import json
import os
import threading
import time

import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from graph import SOCBOTS, wait_until
from learner_nodes.epoch_clock import MIN_SAVE_GAP_S, LearnerClock, Throttle
from msgs_json import conversions as conv
from msgs_json import qos, topics

FORGED_S = 1_000_000  # a forged /clock, far ahead of the simulator's


class Steady:
    """A steady clock the test moves by hand."""

    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


# ---- the core ---------------------------------------------------------------------------------------------
def test_a_new_epoch_saves_at_once_and_a_flood_of_them_saves_every_min_gap():
    steady = Steady()
    c = LearnerClock(1.0, steady=steady)
    c.observe(50.0, "sim")
    steady.now += 1.0
    c.new_epoch(3.0)  # a restarted simulator
    assert c.due() == "epoch", "a new epoch did not make the checkpoint due at once"
    c.saved(True, "epoch")
    saves, epochs = 0, 0
    for k in range(2000):  # 10 steady s of epochs every 5 ms: forged and real clock in turn
        steady.now += 0.005
        c.new_epoch(FORGED_S if k % 2 else 3.0 + k * 0.001)
        epochs += 1
        why = c.due()
        if why:
            c.saved(True, why)
            saves += 1
    assert c.counts["epochs"] == epochs + 1
    assert 10 / MIN_SAVE_GAP_S - 2 <= saves <= 10 / MIN_SAVE_GAP_S + 1, \
        f"{saves} saves in 10 s of a /clock flood (one every {MIN_SAVE_GAP_S} s expected)"


def test_a_change_of_clock_kind_or_a_reading_that_goes_back_is_a_new_epoch_and_forward_readings_are_not():
    c = LearnerClock(1.0, steady=Steady())
    assert c.observe(0.0, "sim") is None and c.t == 0.0, "a simulated 0 (no /clock yet) was taken as a time"
    assert c.observe(50.0, "sim") is None and c.observe(170.0, "sim") is None, "a clock going on started an epoch"
    cause, old = c.observe(1.7e9, "wall")  # use_sim_time set to false
    assert "sim to wall" in cause and old == 170.0 and c.t == 1.7e9 and c.pending, (cause, old, c.t)
    cause, old = c.observe(171.0, "sim")  # and back to true
    assert "wall to sim" in cause and c.t == 171.0, (cause, c.t)
    cause, _ = c.observe(5.0, "sim")
    assert "backwards" in cause and c.t == 5.0
    assert c.counts["epochs"] == 3


def test_the_periodic_save_is_due_on_the_steady_bound_when_the_clock_stands_still():
    steady = Steady()
    c = LearnerClock(1.0, steady=steady, steady_bound_s=10.0)
    c.observe(20.0, "sim")
    assert c.due() == "period"
    c.saved(True, "period")
    steady.now += 9.9
    assert c.due() is None, "saved again before the steady bound with a clock that did not move"
    steady.now += 0.2
    assert c.due() == "steady", "no save due 10 steady s after the last with a clock that stands still"
    assert LearnerClock(0.0, steady=steady).due() is None, "checkpoint_period_s 0 means only on stop"


def test_throttle_lets_one_through_per_interval_and_counts_what_it_held_back():
    steady = Steady()
    th = Throttle(1.0, steady=steady)
    assert th.ready() == 0
    held = [th.ready() for _ in range(5)]
    assert held == [None] * 5, held
    steady.now += 1.0
    assert th.ready() == 5 and th.held_total == 5, "the next warning does not say how many were held back"


# ---- the learner nodes, in process -----------------------------------------------------------------------
class LogSpy:
    """A logger that keeps the warnings and passes everything on."""

    def __init__(self, inner):
        self.inner, self.warnings = inner, []

    def warn(self, msg, **kw):
        self.warnings.append(msg)
        return self.inner.warn(msg, **kw)

    warning = warn

    def __getattr__(self, name):
        return getattr(self.inner, name)


def test_a_forged_clock_alternating_with_the_real_one_does_not_stop_the_periodic_checkpoints(context, tmp_path):
    from learner_nodes.social_learner_node import ForageLearnerNode
    ckpt = tmp_path / "l.json"
    node = ForageLearnerNode(1, "A_dov", checkpoint=str(ckpt), context=context,
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
    spy = LogSpy(node.get_logger())
    node.get_logger = lambda: spy
    try:
        feed = node.clock_guard.on_clock
        feed(Clock(clock=conv.stamp(10.0)))
        node.publish_state()
        written0, t_sim, t0 = node.writer.written, 10.0, time.monotonic()
        deadline = t0 + 5.0
        # a flood for 1.5 wall s at least (so that a second warning is due), until 3 saves
        while (node.writer.written < written0 + 3 or time.monotonic() - t0 < 1.5) and time.monotonic() < deadline:
            t_sim += 0.01
            feed(Clock(clock=conv.stamp(FORGED_S)))
            feed(Clock(clock=conv.stamp(t_sim)))
            node.publish_state()
        elapsed = time.monotonic() - t0
        epochs = node.clock_guard.counts["clock_jumps"]
        assert node.writer.written >= written0 + 3, \
            f"{node.writer.written - written0} checkpoint(s) written in {elapsed:.1f} s of {epochs} clock jumps"
        jumped = [w for w in spy.warnings if "new epoch" in w]
        assert len(jumped) <= elapsed / 1.0 + 1, f"{len(jumped)} 'clock jumped' warnings in {elapsed:.1f} s"
        assert any("more since the last warning" in w for w in jumped), f"no count of held warnings: {jumped}"
        clock = node.state()["detail"]["clock"]
        assert clock["epochs"] == epochs and clock["epoch_warnings_held"] == epochs - len(jumped), clock
    finally:
        node.destroy_node()


def test_a_learner_keeps_saving_on_the_steady_bound_when_no_clock_message_comes(context, tmp_path, monkeypatch):
    from rclpy.executors import SingleThreadedExecutor

    from learner_nodes import epoch_clock
    from learner_nodes.social_learner_node import ForageLearnerNode
    monkeypatch.setattr(epoch_clock, "STEADY_BOUND_MIN_S", 0.25)  # (10 s): the bound is max(this, 2 periods)
    ckpt = tmp_path / "l.json"
    node = ForageLearnerNode(1, "A_dov", checkpoint=str(ckpt), context=context,
                             parameter_overrides=[Parameter("use_sim_time", value=True),
                                                  Parameter("checkpoint_period_s", value=0.2)])
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    try:
        deadline = time.monotonic() + 10.0
        while node.writer.written < 2 and time.monotonic() < deadline:  # no /clock at all: simulated time is 0
            ex.spin_once(timeout_sec=0.05)
        assert node.writer.written >= 2, f"{node.writer.written} save(s) in 10 wall s on a clock that never moved"
        assert node.time_base.counts["steady_saves"] >= 2
    finally:
        ex.shutdown()
        node.destroy_node()


@pytest.mark.parametrize("kind", ["forager", "troupe"])
def test_use_sim_time_cannot_change_on_a_running_learner_node(context, tmp_path, kind):
    if kind == "forager":
        from learner_nodes.social_learner_node import ForageLearnerNode
        node = ForageLearnerNode(1, "A_dov", context=context, parameter_overrides=[Parameter("use_sim_time", value=True)])
    else:
        from learner_nodes.troupe_learner_node import TroupeLearnerNode
        node = TroupeLearnerNode(1, "leader", context=context, parameter_overrides=[Parameter("use_sim_time", value=True)])
    try:
        res = node.set_parameters([Parameter("use_sim_time", value=False)])[0]
        assert not res.successful and "read-only parameter: use_sim_time" in res.reason, (res.successful, res.reason)
        assert node.get_clock().ros_time_is_active, "the refused change switched the clock to wall time anyway"
        d = node.describe_parameter("use_sim_time")
        assert d.read_only and "fixed while the node runs" in d.description, d
    finally:
        node.destroy_node()


# ---- the graph: a real simulator and a real robot process over DDS --------------------------------------
def _sim_argv(rtf: str = "2") -> list[str]:
    return [SOCBOTS, "sim", "--robots", "1", "--rtf", rtf, "--ros-args", "-p", "startup_timeout_s:=0.0"]


def _stamp(path) -> float | None:
    try:
        return float(json.loads(path.read_text())["stamp"])
    except (OSError, ValueError, KeyError):
        return None


def _sim_time(ros) -> float:
    got = ros.got(topics.CLOCK)
    return got[-1].clock.sec + got[-1].clock.nanosec * 1e-9 if got else -1.0


def test_use_sim_time_change_on_a_running_robot_is_refused_and_its_checkpoints_go_on(ros, procs, tmp_path):
    ros.subscribe(topics.CLOCK, Clock, qos.CLOCK)
    ckpt = tmp_path / "learner_1.json"
    procs.start(_sim_argv(), name="sim")
    bot = procs.start([SOCBOTS, "robot", "--id", "1", "--learner", "A_dov", "--checkpoint", str(ckpt)], name="robot_1")
    wait_until(lambda: (_stamp(ckpt) or 0.0) >= 3.0, 60, f"a periodic checkpoint at 3 simulated s\n{bot.describe()}")
    off = ros.set_parameter("/robot_1/learner", "use_sim_time", False)  # and back, as the audit did
    on = ros.set_parameter("/robot_1/learner", "use_sim_time", True)
    assert not off.successful and "read-only parameter: use_sim_time" in off.reason, f"use_sim_time:=false taken: {off}"
    assert not on.successful, f"use_sim_time:=true taken: {on}"
    t_set = _sim_time(ros)
    wait_until(lambda: (_stamp(ckpt) or 0.0) >= t_set + 3.0, 30,
               f"a checkpoint 3 simulated s after the change (last stamp {_stamp(ckpt)}, sim at {_sim_time(ros):.1f})")
    assert _stamp(ckpt) < 1e6, f"the checkpoint's stamp is not simulated time: {_stamp(ckpt)}"
    assert bot.alive(), bot.describe()


def test_a_forged_clock_flood_over_dds_leaves_periodic_checkpoints_and_throttled_warnings(ros, procs, tmp_path):
    state_topic = topics.robot_topic(1, topics.LEARNER_STATE)
    ros.subscribe(state_topic, String, qos.LATCHED)
    ckpt = tmp_path / "learner_1.json"
    procs.start(_sim_argv(), name="sim")
    bot = procs.start([SOCBOTS, "robot", "--id", "1", "--learner", "A_dov", "--checkpoint", str(ckpt)], name="robot_1")
    wait_until(lambda: (_stamp(ckpt) or 0.0) >= 2.0, 60, f"a periodic checkpoint at 2 simulated s\n{bot.describe()}")
    forger = ros.publisher(topics.CLOCK, Clock, qos.CLOCK)
    ros.wait_for_subscribers(topics.CLOCK, 2)  # the robot's two nodes
    forged = Clock(clock=conv.stamp(float(FORGED_S)))
    pace = threading.Event()
    rewrites, last_mtime = 0, os.stat(ckpt).st_mtime_ns
    t0 = time.monotonic()
    while time.monotonic() - t0 < 4.0:  # 4 wall s of a forged /clock at ~200 Hz, between the simulator's
        forger.publish(forged)
        mtime = os.stat(ckpt).st_mtime_ns
        rewrites, last_mtime = rewrites + (mtime != last_mtime), mtime
        pace.wait(0.005)
    elapsed = time.monotonic() - t0
    assert rewrites >= 4, f"the checkpoint was rewritten {rewrites} time(s) in {elapsed:.1f} s of a forged /clock"

    def clock_counts():
        states = ros.got(state_topic)
        return json.loads(states[-1].data)["detail"].get("clock", {}) if states else {}
    wait_until(lambda: clock_counts().get("epochs", 0) >= 20, 20, f"the learner's epochs counted: {clock_counts()}")
    jumped = bot.output().count("new epoch")
    assert 1 <= jumped <= elapsed + 3, f"{jumped} 'clock jumped' warnings in {elapsed:.1f} s of a flood"
    assert clock_counts()["epoch_warnings_held"] > 0, clock_counts()
    assert bot.alive() and "Traceback" not in bot.output(), bot.describe()


def test_a_troupe_learner_ignores_a_reinforcement_of_zero_and_the_next_real_one_still_counts(context):
    """The instructor's channel carries +1 or -1; a 0 (forged, or a bug) used to count as a failure."""
    from std_msgs.msg import Int8
    from learner_nodes.troupe_learner_node import TroupeLearnerNode
    node = TroupeLearnerNode(2, "follower", context=context)
    try:
        node.last = (0, 1)  # a choice waiting for its reinforcement (signal 0 -> action 1)
        node.on_reinforcement(Int8(data=0))
        assert node.rejected == 1 and node.updates == 0 and node.last == (0, 1), \
            f"a 0 was taken: rejected {node.rejected}, updates {node.updates}, last {node.last}"
        node.on_reinforcement(Int8(data=1))
        assert node.updates == 1 and node.last is None, "the real reinforcement after it was not applied"
    finally:
        node.destroy_node()
