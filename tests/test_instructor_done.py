"""A lockstep instructor that ends its run says so (``instructor/done`` on /instructor/tick) and exits only once that
answer, and its last iteration's event, have reached their subscribers. Before, it shut down right after
publishing: in 2 of 12 troupe runs (two at a time, beside two CPU hogs) the simulator never heard the done answer
and waited for the instructor at the last tick until the graph stopped it, and once (the fresh-clone CI at 3833234)
long enough to count an ``instructor_lockstep_timeouts``. Here the test plays the lockstep simulator for a real
instructor process."""
import json

import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Header, Int8, String, UInt8

from graph import SOCBOTS, wait_until
from msgs_json import qos, topics
from msgs_json.conversions import stamp


@pytest.mark.timeout(120)
def test_the_lockstep_instructor_exits_only_after_its_done_answer_and_last_event_have_arrived(procs, ros, tmp_path):
    answers = topics.INSTRUCTOR_TICK
    for topic, cls, profile in ((answers, Header, qos.COMMAND), (topics.INSTRUCTOR_EVENTS, String, qos.EVENT),
                                (topics.INSTRUCTOR_IR, UInt8, qos.COMMAND),
                                (topics.INSTRUCTOR_REINFORCEMENT, Int8, qos.COMMAND)):
        ros.subscribe(topic, cls, profile)
    truths = {m: ros.publisher(topics.robot_topic(m, topics.GROUND_TRUTH), Odometry) for m in (1, 2)}
    cmd = ros.publisher(topics.robot_topic(1, topics.CMD_VEL), TwistStamped)
    summary = tmp_path / "troupe.json"
    inst = procs.start([SOCBOTS, "instructor", "--size", "2", "--members", "2", "--seed", "1", "--max-iterations",
                        "1", "--lockstep", "--summary", str(summary)], name="instructor")
    wait_until(lambda: all(p.get_subscription_count() for p in (*truths.values(), cmd))
               and ros.node.count_publishers(answers) and ros.node.count_publishers(topics.INSTRUCTOR_EVENTS)
               or not inst.alive(), 60, "the instructor's subscriptions and publishers matched with the test's")
    assert inst.alive(), inst.describe()
    cmd.publish(TwistStamped())  # the leader is heard: the instructor answers ticks from now on
    done = []
    t = 0.0
    while not done:  # the lockstep simulator: one tick's ground truths, then wait for the answer naming it
        n = len(ros.got(answers))
        for pub in truths.values():
            msg = Odometry()
            msg.header.stamp = stamp(t)
            msg.pose.pose.orientation.w = 1.0
            pub.publish(msg)
        wait_until(lambda: len(ros.got(answers)) > n or not inst.alive(), 20,
                   f"the instructor's answer to the tick at {t:.1f} s")
        if len(ros.got(answers)) == n:  # it exited without answering this tick: was its done answer lost?
            wait_until(lambda: len(ros.got(answers)) > n, 5,
                       f"an answer to the tick at {t:.1f} s after the instructor exited ({inst.describe()})")
        done = [h for h in ros.got(answers)[n:] if h.frame_id == "instructor/done"]
        assert t < 30.0, f"no instructor/done answer by {t:.1f} s of a one-iteration run:\n{inst.describe()}"
        t = round(t + 0.1, 1)
    assert inst.wait(30) == 0, inst.describe()
    iterations = [json.loads(m.data) for m in ros.got(topics.INSTRUCTOR_EVENTS)]
    assert [e["detail"]["iteration"] for e in iterations] == [1], f"the run's iteration events: {iterations}"
    assert json.loads(summary.read_text())["executed"] == 1
