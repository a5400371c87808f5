"""An instructor that ends its run exits only once its last messages have reached their subscribers: in lockstep its
``instructor/done`` answer on /instructor/tick, free-running its last reinforcement, and in both its last iteration's
event. Before, it shut down right after publishing: in 2 of 12 troupe runs (two at a time, beside two CPU hogs) the
simulator never heard the done answer and waited for the instructor at the last tick until the graph stopped it, and
once (the fresh-clone CI at 3833234) long enough to count an ``instructor_lockstep_timeouts``. Here the test plays
the simulator for a real instructor process that runs one iteration (IR at 1.0 s, reinforcement at 3.0 s)."""
import json
import time

import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Header, Int8, String, UInt8

from graph import SOCBOTS, wait_until
from msgs_json import qos, topics
from msgs_json.conversions import stamp

ANSWERS = topics.INSTRUCTOR_TICK


class OneIteration:
    """The test's side of the graph, and the instructor process (``--max-iterations 1``)."""

    def __init__(self, procs, ros, tmp_path, lockstep: bool):
        self.ros = ros
        for topic, cls, profile in ((ANSWERS, Header, qos.COMMAND), (topics.INSTRUCTOR_EVENTS, String, qos.EVENT),
                                    (topics.INSTRUCTOR_IR, UInt8, qos.COMMAND),
                                    (topics.INSTRUCTOR_REINFORCEMENT, Int8, qos.COMMAND)):
            ros.subscribe(topic, cls, profile)
        self.truths = {m: ros.publisher(topics.robot_topic(m, topics.GROUND_TRUTH), Odometry) for m in (1, 2)}
        cmd = ros.publisher(topics.robot_topic(1, topics.CMD_VEL), TwistStamped)
        self.summary = tmp_path / "troupe.json"
        self.inst = procs.start([SOCBOTS, "instructor", "--size", "2", "--members", "2", "--seed", "1",
                                 "--max-iterations", "1", "--summary", str(self.summary)]
                                + (["--lockstep"] if lockstep else []), name="instructor")
        outputs = [ANSWERS] if lockstep else []
        outputs += [topics.INSTRUCTOR_EVENTS, topics.INSTRUCTOR_IR, topics.INSTRUCTOR_REINFORCEMENT]
        wait_until(lambda: all(p.get_subscription_count() for p in (*self.truths.values(), cmd))
                   and all(ros.node.count_publishers(t) for t in outputs) or not self.inst.alive(), 60,
                   "the instructor's subscriptions and publishers matched with the test's")
        assert self.inst.alive(), self.inst.describe()
        cmd.publish(TwistStamped())  # the leader is heard: the instructor sends IR and answers ticks from now on

    def publish(self, t: float) -> None:
        for pub in self.truths.values():
            msg = Odometry()
            msg.header.stamp = stamp(t)
            msg.pose.pose.orientation.w = 1.0
            pub.publish(msg)

    def got(self, topic):
        return self.ros.got(topic)

    def finished(self) -> None:
        """The process exited cleanly, and its one iteration is in its event and its summary."""
        assert self.inst.wait(30) == 0, self.inst.describe()
        iterations = [json.loads(m.data) for m in self.got(topics.INSTRUCTOR_EVENTS)]
        assert [e["detail"]["iteration"] for e in iterations] == [1], f"the run's iteration events: {iterations}"
        assert json.loads(self.summary.read_text())["executed"] == 1


@pytest.mark.timeout(120)
def test_the_lockstep_instructor_exits_only_after_its_done_answer_and_last_event_have_arrived(procs, ros, tmp_path):
    run = OneIteration(procs, ros, tmp_path, lockstep=True)

    def naming(t):  # the answers that name the tick at t (an answer's stamp is the tick's)
        st = stamp(t)
        return [h for h in run.got(ANSWERS) if (h.stamp.sec, h.stamp.nanosec) == (st.sec, st.nanosec)]
    # the simulator's handshake: the first tick is repeated until it is answered (each repeat is answered again), so
    # an answer sent before the instructor's writer had matched this test's reader costs nothing
    deadline = time.monotonic() + 20
    while True:
        run.publish(0.0)
        try:
            wait_until(lambda: naming(0.0) or not run.inst.alive(), 0.5, "an answer to the first tick")
            break
        except AssertionError:
            assert time.monotonic() < deadline, f"no answer to the first tick, repeated for 20 s:\n{run.inst.describe()}"
    done = []
    t = 0.1
    while not done:  # the lockstep simulator: one tick's ground truths, then wait for the answer naming it
        run.publish(t)
        wait_until(lambda: naming(t) or not run.inst.alive(), 20, f"the instructor's answer to the tick at {t:.1f} s")
        if not naming(t):  # it exited without answering this tick: was its done answer lost?
            wait_until(lambda: naming(t), 5,
                       f"an answer to the tick at {t:.1f} s after the instructor exited ({run.inst.describe()})")
        done = [h for h in naming(t) if h.frame_id == "instructor/done"]
        assert t < 30.0, f"no instructor/done answer by {t:.1f} s of a one-iteration run:\n{run.inst.describe()}"
        t = round(t + 0.1, 1)
    assert t == 3.1, f"the done answer named {t - 0.1:.1f} s; the iteration's reinforcement is due at 3.0 s"
    run.finished()


@pytest.mark.timeout(120)
def test_the_free_running_instructor_exits_only_after_its_last_reinforcement_and_event_have_arrived(procs, ros,
                                                                                                    tmp_path):
    run = OneIteration(procs, ros, tmp_path, lockstep=False)
    deadline = time.monotonic() + 20
    while not run.got(topics.INSTRUCTOR_IR):  # ground truth at 1.0 s, the first IR's time, until the IR comes
        run.publish(1.0)
        try:
            wait_until(lambda: run.got(topics.INSTRUCTOR_IR) or not run.inst.alive(), 0.5, "the IR code")
        except AssertionError:
            assert time.monotonic() < deadline, f"no IR code for ground truth at 1.0 s:\n{run.inst.describe()}"
        assert run.inst.alive() or run.got(topics.INSTRUCTOR_IR), run.inst.describe()
    run.publish(3.0)  # the reinforcement's time: the run is over, and the process exits
    run.finished()
    wait_until(lambda: run.got(topics.INSTRUCTOR_REINFORCEMENT), 5,
               f"the last reinforcement after the instructor exited ({run.inst.describe()})")
    assert [m.data for m in run.got(topics.INSTRUCTOR_REINFORCEMENT)] in ([1], [-1])
