"""The premise under the lockstep start (sim_node's subscription order, InstructorNode.leader_heard): a process's
readers are matched by another process's writers in the order the readers were made. Then a message that came
on a reader made last proves the writers for the readers made before it have matched too, and what they send is
not lost to discovery. Checked here against the DDS in use: the test's writers exist first; a second process
makes readers x_i then y_i; whenever a y_i writer first counts a match, its x_i writer must already count one.
(With the readers made the other way round this test failed three times in three, 14 or more of the 60 y_i
matched first: the busy poll below can see the order.)"""
import sys
import time

from std_msgs.msg import String

N = 60
READERS = f"""
import rclpy
from std_msgs.msg import String
from rclpy.qos import QoSProfile, ReliabilityPolicy
q = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
rclpy.init()
node = rclpy.create_node("ordered_readers")
for i in range({N}):
    node.create_subscription(String, f"/socbots_test/order/x{{i}}", lambda m: None, q)
    node.create_subscription(String, f"/socbots_test/order/y{{i}}", lambda m: None, q)
print("readers made", flush=True)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


def test_a_processs_readers_are_matched_by_another_processs_writers_in_the_order_they_were_made(ros, procs):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    q = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    wx = [ros.node.create_publisher(String, f"/socbots_test/order/x{i}", q) for i in range(N)]
    wy = [ros.node.create_publisher(String, f"/socbots_test/order/y{i}", q) for i in range(N)]
    readers = procs.start([sys.executable, "-c", READERS], name="ordered_readers")
    seen, first = set(), []
    deadline = time.monotonic() + 60
    while len(seen) < N:  # a busy poll: the two matches of a pair can come microseconds apart
        assert time.monotonic() < deadline, \
            f"only {len(seen)} of {N} y readers matched within 60 s\n{readers.describe()}"
        assert readers.alive(), readers.describe()
        for i in range(N):
            if i not in seen and wy[i].get_subscription_count():
                seen.add(i)
                if not wx[i].get_subscription_count():
                    first.append(i)
    assert not first, f"y_i matched before x_i (made before it) for i in {first}"
