"""Time that can go backwards: a robot whose simulator restarted (clock back at 0) or whose clock was forged
treats it as a new epoch: it transmits again within seconds of the new clock, and keeps its matrix."""
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String, UInt32

from msgs_json import codec
from msgs_json.epoch import JumpDetector
from robot_nodes.forage_node import make_forage_nodes
from msgs_json import conversions as conv
from sim_bridge.world import World


def test_jump_detector_bounds():
    d = JumpDetector(max_forward_s=60.0)
    assert d.check(10.0) is None and d.check(10.1) is None and d.check(69.0) is None
    assert d.check(5.0) == "backwards"
    assert d.check(5.0 + 61.0) == "forwards"
    assert d.epochs == 2


class Sent(list):
    """A publisher that keeps what it is given (and, like one with no subscribers, has nothing to wait for)."""

    def publish(self, msg):
        self.append(msg)

    def wait_for_all_acked(self, timeout=None) -> bool:
        return True


def _robot(context):
    import argparse
    args = argparse.Namespace(id=1, learner="A_dov", seed=3, checkpoint="", config="", force_fresh=False)
    behaviour, learner = make_forage_nodes(args, context=context,
                                           parameter_overrides=[Parameter("use_sim_time", value=True)])
    behaviour.tx, behaviour.events = Sent(), Sent()
    learner.event_pub = Sent()
    return behaviour, learner


def _run(behaviour, world, seconds):
    """Step the world and hand the robot its bundles and fixes; returns the stamps at which it transmitted."""
    stamps = []
    for _ in range(int(round(seconds / world.control_dt))):
        tick = world.step()
        if 1 in tick.positions:
            behaviour.on_position(conv.fix_to_pose(tick.positions[1], tick.time))
        n = len(behaviour.tx)
        behaviour.on_sensors(String(data=codec.encode("sensors", tick.sensors[1], validate_payload=False)))
        if len(behaviour.tx) > n:
            stamps.append(tick.time)
    return stamps


def test_a_restarted_simulator_starts_a_new_epoch_and_the_robot_transmits_again(context):
    behaviour, learner = _robot(context)
    try:
        first = _run(behaviour, World(n_robots=2, seed=1), 60.0)
        assert first, "the robot never transmitted in its first minute"
        learner.learner.matrix[:] = np.arange(learner.learner.matrix.size).reshape(learner.learner.matrix.shape)
        matrix = learner.learner.matrix.copy()
        at_epoch = []
        new_epoch = behaviour.new_epoch

        def spy(t, cause):
            new_epoch(t, cause)
            at_epoch.append(learner.learner.matrix.copy())
        behaviour.new_epoch = spy
        again = _run(behaviour, World(n_robots=2, seed=2), 15.0)  # a new simulator: its clock starts at 0
        assert again and again[0] < 15.0, f"no radio within 15 s of the new clock (sent at {again})"
        assert behaviour.epochs == 1, f"{behaviour.epochs} epochs counted for one restart"
        ev = [codec.decode("experiment_event", m.data) for m in behaviour.events]
        assert any(e["event"] == "new_epoch" for e in ev), "the new epoch was not published as an event"
        assert at_epoch and np.array_equal(at_epoch[0], matrix), "the new epoch did not keep the learned matrix"
    finally:
        behaviour.destroy_node()
        learner.destroy_node()


def test_a_new_simulator_epoch_id_restarts_timing_even_without_a_clock_jump(context):
    behaviour, learner = _robot(context)
    try:
        world = World(n_robots=2, seed=1)
        behaviour.on_sim_epoch(UInt32(data=7))
        _run(behaviour, world, 2.0)
        assert behaviour.epochs == 0, "the first epoch id seen is not a restart"
        behaviour.on_sim_epoch(UInt32(data=8))
        _run(behaviour, world, 0.5)  # the same clock goes on: only the id changed
        assert behaviour.epochs == 1, "a new simulator epoch id did not start a new epoch"
    finally:
        behaviour.destroy_node()
        learner.destroy_node()


def test_a_forged_clock_far_ahead_does_not_freeze_the_learner_time(context):
    behaviour, learner = _robot(context)
    try:
        lrn = learner.learner
        feed = learner.clock_guard.on_clock
        for t in (10.0, 10.1, 1e6, 10.3):  # one forged message at 1e6 s between two real ones
            feed(Clock(clock=conv.stamp(t)))
            learner.publish_state()
        assert learner.t == pytest.approx(10.3), f"the learner's time stayed at {learner.t}"
        assert lrn.stamp <= 10.3 + 1e-9, f"the learner's stamp froze at {lrn.stamp}"
        assert learner.clock_guard.counts["clock_jumps"] == 2
        ev = [codec.decode("experiment_event", m.data) for m in learner.event_pub]
        assert sum(e["event"] == "new_epoch" for e in ev) == 2
    finally:
        behaviour.destroy_node()
        learner.destroy_node()


def test_the_robot_counts_lost_bundles_fixes_and_packets_in_diagnostics(context):
    from std_msgs.msg import UInt8MultiArray
    behaviour, learner = _robot(context)
    try:
        world = World(n_robots=2, seed=1)
        for k in range(12):
            tick = world.step()
            if k in (4, 5, 6):  # three bundles lost on the way
                continue
            behaviour.on_sensors(String(data=codec.encode("sensors", tick.sensors[1], validate_payload=False)))
        pos = next(s for s in behaviour.subscriptions if s.topic_name == "/robot_1/position")
        rx = next(s for s in behaviour.subscriptions if s.topic_name == "/robot_1/radio/rx")
        pkt = UInt8MultiArray()
        pkt.data = bytes([0x12, 0, 0, 0, 0, 0])
        for seq in (1, 2, 9):  # six packets lost in the queue
            rx.callback(pkt, {"publication_sequence_number": seq})
        pos.callback(conv.fix_to_pose({"x": 1.0, "y": 1.0, "theta": 0.0}, 1.0), {"publication_sequence_number": 5})
        sent = Sent()
        behaviour.diag_pub = sent
        behaviour.publish_diagnostics()
        assert [st.hardware_id for st in sent[0].status] == ["robot_1"], "the robot's status names its hardware"
        vals = {kv.key: kv.value for st in sent[0].status for kv in st.values}
        assert (vals["sensors_dropped"], vals["radio_rx_dropped"], vals["position_dropped"]) == ("3", "6", "0"), vals
    finally:
        behaviour.destroy_node()
        learner.destroy_node()


def test_periodic_checkpoints_go_on_after_the_clock_went_back(context, tmp_path):
    import json
    from learner_nodes.social_learner_node import ForageLearnerNode
    ckpt = tmp_path / "l.json"
    node = ForageLearnerNode(1, "A_dov", checkpoint=str(ckpt), context=context,
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
    try:
        for t in (100.0, 101.5, 5.0, 6.5):  # a restarted simulator between 101.5 s and 5 s
            node.clock_guard.on_clock(Clock(clock=conv.stamp(t)))
            node.publish_state()
        assert json.loads(ckpt.read_text())["stamp"] == pytest.approx(6.5), "no periodic save on the new clock"
    finally:
        node.destroy_node()
