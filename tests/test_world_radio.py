"""The world's radio (6-byte local broadcast) and the instructor's IR channel."""
from __future__ import annotations

import logging

import pytest

from sim_bridge.world import World

PKT = bytes([0x11, 1, 2, 3, 4, 5])


def radio_world(n_robots=3, seed=0, **radio):
    cfg = {"radio": {"loss": 0.0, "latency": 0.05, "latency_jitter": 0.0, **radio}}
    w = World(cfg, n_robots=n_robots, seed=seed)
    return w


def spread(w, xs):
    for rid, x in zip(w.robot_ids, xs):
        w.place_robot(rid, x, 1.8, 0.0)


def test_packets_must_be_exactly_six_bytes(caplog):
    w = radio_world()
    with caplog.at_level(logging.WARNING, logger="sim_bridge.world"):
        for bad in [b"", b"12345", b"1234567", "abcdef", 123456, None, [1, 2, 300, 4, 5, 6]]:
            assert w.radio_send(1, bad) is False, f"{bad!r} must be dropped"
    assert w.stats[1]["radio_dropped_size"] == 7
    size_logs = [r for r in caplog.records if "radio packet dropped" in r.getMessage()]
    assert len(size_logs) == 1, "drops are logged at most once per second per cause"
    assert w.radio_send(1, list(PKT)) is True, "six byte values in a list are a valid packet"
    tick = w.step()
    assert all(src == 1 and pkt == PKT for r in (2, 3) for src, pkt in tick.radio_rx[r])
    assert tick.radio_rx[1] == [], "a robot does not hear itself"


def test_at_most_one_packet_per_second_in_sim_time():
    w = radio_world()
    assert w.radio_send(1, PKT)
    assert not w.radio_send(1, PKT), "a second packet in the same second must be dropped"
    assert w.radio_send(2, bytes([0x12, *PKT[1:]])), "the limit is per robot"
    sent = 0
    for _ in range(9):
        w.step()
        sent += w.radio_send(1, PKT)
    assert sent == 0 and w.time == pytest.approx(0.9)
    w.step()
    assert w.radio_send(1, PKT), "one second later the robot may send again"
    assert w.stats[1]["radio_dropped_rate"] == 10 and w.stats[1]["radio_sent"] == 2


def test_a_packet_whose_header_names_another_sender_is_dropped_and_counted():
    w = radio_world()
    spoofed = bytes([0x13, *PKT[1:]])  # robot 2 claiming to be robot 3
    assert w.radio_send(2, spoofed) is False
    assert w.stats[2]["radio_dropped_sender"] == 1 and w.stats[2]["radio_sent"] == 0
    assert all(tick_rx == [] for tick_rx in w.step().radio_rx.values()), "a spoofed packet reached a receiver"
    assert w.radio_send(2, bytes([0x12, *PKT[1:]])), "robot 2's own packet must still go out"


def test_range_and_latency():
    w = radio_world(range=1.0, latency=0.15)
    spread(w, [1.5, 2.3, 3.0])   # robot 2 is 0.8 m from robot 1, robot 3 1.5 m
    assert w.radio_send(1, PKT)
    first = w.step()
    assert first.radio_rx[2] == [], "the packet must not arrive before its latency"
    second = w.step()
    assert second.radio_rx[2] == [(1, PKT)]
    assert second.radio_rx[3] == [] and first.radio_rx[3] == [], "robot 3 is out of range"
    for _ in range(3):
        assert w.step().radio_rx[3] == []


def test_loss_probability():
    w = radio_world(n_robots=2, loss=0.3, seed=4, max_rate_hz=10.0)  # one packet per tick keeps this fast
    spread(w, [1.5, 2.0])
    got = 0
    n = 400
    for k in range(n):
        assert w.radio_send(1, PKT)
        got += len(w.step().radio_rx[2])
    lost = w.stats[1]["radio_lost"]
    assert got + lost == n
    # 400 trials at p = 0.3: sd ~ 9.2 packets; allow 4 sd
    assert abs(lost - 0.3 * n) < 4 * (n * 0.3 * 0.7) ** 0.5, f"{lost} of {n} lost, expected ~{0.3 * n:.0f}"


def test_instructor_codes_reach_only_ir_receivers_at_a_limited_rate():
    w = World({"instructor": {"ir_receivers": [1], "max_rate_hz": 2.0}}, n_robots=3)
    assert w.instructor_ir(3) is True
    assert w.instructor_ir(4) is False, "over the instructor's rate"
    assert w.stats[1]["ir_rate_limited"] == 1
    tick = w.step()
    assert tick.ir_rx == {1: [3], 2: [], 3: []}
    assert w.instructor_ir(1, targets=[2]) is False, "robot 2 has no IR receiver"
    for _ in range(4):
        w.step()
    assert w.instructor_ir(5, targets=[1, 2]) is True
    assert w.step().ir_rx[1] == [5]
    for bad in (-1, 256, 1.5, "3", True):
        assert w.instructor_ir(bad) is False
    assert w.global_stats["instructor_rejected"] == 5


def test_reinforcement_reaches_every_robot():
    w = World(n_robots=3)
    assert w.instructor_reinforcement(+1)
    assert not w.instructor_reinforcement(-1), "over the reinforcement rate"
    tick = w.step()
    assert tick.reinforcement == {1: [1], 2: [1], 3: [1]}
    assert w.step().reinforcement == {1: [], 2: [], 3: []}
    assert w.instructor_reinforcement("good") is False


def _at(w, t):
    while w.time < t - 1e-9:
        w.step()


def test_a_packet_a_tick_late_does_not_cost_the_next_its_slot_but_the_rate_stays_one_per_second():
    """The simulator node tolerates one control tick of lateness (a packet can land a tick after its robot's
    answer): the next on-time packet is taken; a sender trying to go faster still gets at most 1 Hz."""
    tick = radio_world().config["physics"]["control_dt"]
    w = radio_world()
    _at(w, 1.1)  # the packet of t = 1.0, taken a tick late
    assert w.radio_send(1, PKT, late_tolerance_s=tick)
    _at(w, 2.0)
    assert w.radio_send(1, PKT, late_tolerance_s=tick), "the on-time packet after a late one was dropped"
    strict = radio_world()
    _at(strict, 1.1)
    assert strict.radio_send(1, PKT)
    _at(strict, 2.0)
    assert not strict.radio_send(1, PKT), "headless (no tolerance), packets must be a whole period apart"
    fast = radio_world()
    sent = 0
    for k in range(1, 101):  # tries every 0.9 s for 90 s
        _at(fast, 0.9 * k)
        sent += fast.radio_send(1, PKT, late_tolerance_s=tick)
    assert sent <= 90 + 1, f"{sent} packets taken in 90 s"
    assert fast.stats[1]["radio_dropped_rate"] == 100 - sent > 0
