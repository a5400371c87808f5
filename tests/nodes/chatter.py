"""Two tiny nodes for the foundation's multi-process test.

``talk``: publishes a JSON std_msgs/String on ``chatter`` at 10 Hz.
``relay``: republishes every ``chatter`` message on ``chatter_relayed``, tagged.
Names are relative, so ``--ros-args -r __ns:=/x`` moves them.
"""
import json
import sys

from msgs_json.rosutil import spin_node

from rclpy.node import Node
from std_msgs.msg import String

from msgs_json import qos


class Talker(Node):
    def __init__(self, **kwargs):
        super().__init__("talker", **kwargs)
        self.pub = self.create_publisher(String, "chatter", qos.COMMAND)
        self.n = 0
        self.create_timer(0.1, self.tick)

    def tick(self):
        self.n += 1
        self.pub.publish(String(data=json.dumps({"count": self.n, "from": self.get_fully_qualified_name()})))


class Relay(Node):
    def __init__(self, **kwargs):
        super().__init__("relay", **kwargs)
        self.pub = self.create_publisher(String, "chatter_relayed", qos.COMMAND)
        self.create_subscription(String, "chatter", self.on_msg, qos.COMMAND)

    def on_msg(self, msg):
        d = json.loads(msg.data)
        d["relayed_by"] = self.get_fully_qualified_name()
        self.pub.publish(String(data=json.dumps(d)))


if __name__ == "__main__":
    mode = sys.argv[1]
    ros_args = sys.argv[2:]
    sys.exit(spin_node(Talker if mode == "talk" else Relay, ros_args))
