"""Synthetic recordings for the bag and render tests: write a rosbag2/MCAP folder without any ROS graph."""
from __future__ import annotations

import json
import math

from socbots_tools import bag as B

ARENA = {"width": 4.5, "height": 3.6, "home": [0.0, 0.0, 1.2, 1.2], "obstacles": []}
RELIABLE = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}
LATCHED = {"history": "keep_last", "depth": 1, "reliability": "reliable", "durability": "transient_local"}


def snapshot(t: float, robots: list[tuple[int, float, float, float]], day: bool = True,
             pucks: list[tuple[int, float, float]] = ((0, 3.5, 2.6),), radio_tx: tuple[int, ...] = (),
             carrying: dict[int, int] | None = None) -> dict:
    carrying = carrying or {}
    return {
        "stamp": t, "day": day, "day_phase": 0.9 if not day else 0.3, "arena": ARENA,
        "robots": [{"id": rid, "x": x, "y": y, "theta": th, "gripper": {"position": 1.0, "height": 0.0},
                    "carrying": carrying.get(rid), "radio_tx": rid in radio_tx} for rid, x, y, th in robots],
        "pucks": [{"id": pid, "x": x, "y": y, "held_by": None, "at_home": x < 1.2 and y < 1.2}
                  for pid, x, y in pucks],
    }


def moving_robots(k: int) -> list[tuple[int, float, float, float]]:
    """Three robots; snapshot k moves each 0.1 m along x."""
    return [(1, 1.0 + 0.1 * k, 2.0, 0.0), (2, 3.0 + 0.1 * k, 1.0, math.pi / 2), (3, 2.2 + 0.1 * k, 3.0, math.pi)]


def clock_cdr(t_ns: int) -> bytes:
    sec, nsec = divmod(int(t_ns), 10**9)
    msg = B.message("rosgraph_msgs/msg/Clock",
                    clock=B.message("builtin_interfaces/msg/Time", sec=sec, nanosec=nsec))
    return B.encode("rosgraph_msgs/msg/Clock", msg)


def string_cdr(text: str) -> bytes:
    return B.encode("std_msgs/msg/String", B.message("std_msgs/msg/String", data=text))


def bytes_cdr(data: bytes) -> bytes:
    import numpy as np
    layout = B.message("std_msgs/msg/MultiArrayLayout", dim=[], data_offset=0)
    return B.encode("std_msgs/msg/UInt8MultiArray",
                    B.message("std_msgs/msg/UInt8MultiArray", layout=layout, data=np.frombuffer(data, np.uint8)))


def write_world_bag(path, snaps: list[dict], radio_tx: list[tuple[float, int]] = (), with_clock: bool = True) -> None:
    """/clock + /sim/world (log time = snapshot stamp), and /robot_<id>/radio/tx packets at (t, robot)."""
    with B.BagWriter(path, {B.KEY_TIME_SOURCE: "sim"}) as w:
        if with_clock:
            w.add_topic("/clock", "rosgraph_msgs/msg/Clock", [RELIABLE])
        w.add_topic("/sim/world", "std_msgs/msg/String", [LATCHED])
        items = []
        for s in snaps:
            t_ns = int(round(s["stamp"] * 1e9))
            if with_clock:
                items.append((t_ns, 0, "/clock", clock_cdr(t_ns)))
            items.append((t_ns, 1, "/sim/world", string_cdr(json.dumps(s))))
        for t, rid in radio_tx:
            topic = f"/robot_{rid}/radio/tx"
            if not w.has_topic(topic):
                w.add_topic(topic, "std_msgs/msg/UInt8MultiArray", [RELIABLE])
            items.append((int(round(t * 1e9)), 2, topic, bytes_cdr(bytes([rid, 0, 0, 0, 0, 0]))))
        for t_ns, _order, topic, data in sorted(items, key=lambda i: (i[0], i[1])):
            w.write(topic, t_ns, data)
