"""A troupe robot subscribes to its sensors last of all its process's readers. DDS announces a process's readers in
the order it made them (tests/test_discovery_order.py), so the simulator's handshake, which waits for each robot's
answer to its first bundle, then also proves that its IR, radio and reinforcement writers have matched the
learner's readers: the first IR code or signal packet is not lost to discovery. Before, the behaviour node
subscribed to its sensors before the learner node (built after it) made its readers."""
import argparse

import pytest
from rclpy.node import Node

from msgs_json import topics


@pytest.mark.parametrize("role", ["leader", "follower"])
def test_a_troupe_robot_subscribes_to_its_sensors_after_every_reader_of_its_learner(context, monkeypatch, role):
    from robot_nodes.troupe_node import make_troupe_nodes
    made = []
    create = Node.create_subscription

    def recording(self, msg_type, topic, *a, **kw):
        sub = create(self, msg_type, topic, *a, **kw)
        made.append(sub.topic_name)
        return sub
    monkeypatch.setattr(Node, "create_subscription", recording)
    args = argparse.Namespace(id=2, role=role, seed=0, size=2, checkpoint="", force_fresh=False,
                              join_on_announcement=False, compose="")
    nodes = make_troupe_nodes(args, context=context)
    try:
        ns = topics.robot_ns(2)
        sensors = f"{ns}/{topics.SENSORS}"
        deliveries = {f"{ns}/{topics.REINFORCEMENT}",
                      f"{ns}/{topics.IR_RX if role == 'leader' else topics.RADIO_RX}"}
        assert deliveries <= set(made), f"the learner's delivery readers {sorted(deliveries)} not among {made}"
        assert made.count(sensors) == 1 and made[-1] == sensors, f"readers in the order made: {made}"
    finally:
        for n in nodes:
            n.destroy_node()
