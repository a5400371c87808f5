"""A stand-in for the simulator's outputs, for recorder tests: /clock, /sim/world and radio traffic.

``python fake_world.py --count N [--t0 S] [--dt S] [--robots R] [--radio-every K] [--wait-subscribers]``

Waits until every one of its publishers has a subscriber (the recorder) when --wait-subscribers
is given, then publishes exactly N ticks: tick k publishes /clock = t0 + k*dt, then a /sim/world
snapshot stamped with that time (robot i at a known place that moves with k), and, every K ticks,
one 6-byte packet on /robot_1/radio/tx. It then waits until every message is acknowledged by the
(reliable) subscribers, prints one line ``DONE {json counts}`` and spins until SIGINT.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

from msgs_json.rosutil import spin_node

from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String, UInt8MultiArray

from msgs_json import qos, topics

ARENA = {"width": 4.5, "height": 3.6, "home": [0.0, 0.0, 1.2, 1.2], "obstacles": []}


def snapshot(k: int, t: float, robots: int, radio: bool) -> dict:
    """Tick k's world: robot i at (0.8 + 0.9 (i-1) + 0.02 k, 1.8), heading 0.1 k."""
    return {
        "stamp": round(t, 6), "day": True, "day_phase": (t / 360.0) % 1.0, "arena": ARENA,
        "robots": [{"id": i, "x": 0.8 + 0.9 * (i - 1) + 0.02 * k, "y": 1.8, "theta": math.fmod(0.1 * k, math.pi),
                    "gripper": {"position": 1.0, "height": 0.0}, "carrying": None,
                    "radio_tx": bool(radio and i == 1)} for i in range(1, robots + 1)],
        "pucks": [{"id": 0, "x": 3.5, "y": 2.6, "held_by": None, "at_home": False},
                  {"id": 1, "x": 0.5, "y": 0.5, "held_by": None, "at_home": True}],
    }


class FakeWorld(Node):
    def __init__(self, a):
        super().__init__("fake_world")
        self.a = a
        self.clock = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.world = self.create_publisher(String, topics.WORLD, qos.LATCHED)
        self.radio = self.create_publisher(UInt8MultiArray, topics.robot_topic(1, topics.RADIO_TX), qos.COMMAND)
        self.pubs = [self.clock, self.world] + ([self.radio] if a.radio_every > 0 else [])
        self.k = 0
        self.counts = {topics.CLOCK: 0, topics.WORLD: 0, topics.robot_topic(1, topics.RADIO_TX): 0}
        self.done = False
        self.started = not a.wait_subscribers
        self.create_timer(a.period, self.tick)

    def tick(self):
        if self.done:
            return
        if not self.started:
            if all(p.get_subscription_count() >= 1 for p in self.pubs):
                self.started = True
            return
        a = self.a
        t = a.t0 + self.k * a.dt
        c = Clock()
        c.clock.sec, c.clock.nanosec = int(t), int(round((t - int(t)) * 1e9))
        self.clock.publish(c)
        self.counts[topics.CLOCK] += 1
        radio = a.radio_every > 0 and self.k % a.radio_every == 0
        self.world.publish(String(data=json.dumps(snapshot(self.k, t, a.robots, radio))))
        self.counts[topics.WORLD] += 1
        if radio:
            self.radio.publish(UInt8MultiArray(data=bytes([1, self.k % 256, 0, 0, 0, 0])))
            self.counts[topics.robot_topic(1, topics.RADIO_TX)] += 1
        self.k += 1
        if self.k >= a.count:
            self.done = True
            deadline = time.monotonic() + 20
            for p in self.pubs:
                p.wait_for_all_acked(Duration(seconds=max(0.1, deadline - time.monotonic())))
            print("DONE " + json.dumps(self.counts), flush=True)


if __name__ == "__main__":
    argv = sys.argv[1:]
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    argv = argv[:len(argv) - len(ros_args)]
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--t0", type=float, default=100.0)
    ap.add_argument("--dt", type=float, default=0.1)
    ap.add_argument("--period", type=float, default=0.02, help="wall seconds between ticks")
    ap.add_argument("--robots", type=int, default=2)
    ap.add_argument("--radio-every", type=int, default=5)
    ap.add_argument("--wait-subscribers", action="store_true")
    args = ap.parse_args(argv)
    sys.exit(spin_node(lambda: FakeWorld(args), ros_args))
