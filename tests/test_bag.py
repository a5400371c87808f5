"""socbots record / replay and the bag core: a recorded run read back by two independent readers,
replay onto a live graph, and bad input that must end with a message (never a traceback)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bag_helpers import RELIABLE, clock_cdr, moving_robots, snapshot, string_cdr, write_world_bag
from graph import REPO, SOCBOTS, wait_until
from msgs_json.rosenv import child_env
from socbots_tools import bag as B

FAKE_WORLD = [sys.executable, str(REPO / "tests" / "nodes" / "fake_world.py")]


def stopped_output(proc) -> str:
    """A stopped Proc's output (Proc.stop closes its log file, so read it by name)."""
    return Path(proc.log.name).read_text(errors="replace")


def run(*argv, timeout=60):
    return subprocess.run([SOCBOTS, *argv], capture_output=True, text=True, timeout=timeout, env=child_env())


def assert_clean_failure(out, *words):
    assert out.returncode != 0, f"expected a failure, got exit 0\n{out.stdout}\n{out.stderr}"
    assert "Traceback" not in out.stderr and "Traceback" not in out.stdout, out.stderr
    for w in words:
        assert w in out.stderr, f"{w!r} missing from the message: {out.stderr!r}"


def read_with_mcap(bag_dir):
    """The mcap library's own reader with the mcap_ros2 decoder: {topic: [(log_time, schema, decoded)]}."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    files = list(bag_dir.glob("*.mcap"))
    assert len(files) == 1, f"expected one .mcap in {bag_dir}: {files}"
    out: dict[str, list] = {}
    with open(files[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
            out.setdefault(channel.topic, []).append((message.log_time, schema.name, decoded))
    return out


# ---------------------------------------------------------------- recording a live graph ------------------------------
def test_record_all_counts_types_and_sim_time_read_back_by_two_readers(tmp_path, procs):
    out_dir = tmp_path / "run"
    rec = procs.start([SOCBOTS, "record", "--all", "--output", str(out_dir), "--json"], name="record")
    world = procs.start(FAKE_WORLD + ["--count", "30", "--t0", "100", "--dt", "0.1", "--radio-every", "5",
                                      "--wait-subscribers"], name="fake_world")
    line = wait_until(lambda: next((ln for ln in world.output().splitlines() if ln.startswith("DONE ")), None),
                      60, "the fake world to publish and be acknowledged\n" + world.describe() + rec.describe())
    published = json.loads(line[5:])
    assert published == {"/clock": 30, "/sim/world": 30, "/robot_1/radio/tx": 6}
    rc = rec.stop()  # SIGINT: flush, close, exit 0
    log = stopped_output(rec)
    assert rc == 0 and "Traceback" not in log, f"record exited {rc}:\n{log}"
    summary = json.loads(log.strip().splitlines()[-1])
    assert summary["time_source"] == "sim", summary

    # reader 1: rosbags, through socbots_tools.bag
    with B.Bag(out_dir) as bag:
        assert bag.time_source == "sim"
        for topic, n in published.items():
            assert bag.topics[topic].count == n, f"{topic}: recorded {bag.topics[topic].count}, published {n}"
        assert bag.topics["/clock"].type == "rosgraph_msgs/msg/Clock"
        assert bag.topics["/sim/world"].type == "std_msgs/msg/String"
        assert bag.topics["/robot_1/radio/tx"].type == "std_msgs/msg/UInt8MultiArray"
        # offered QoS as the publishers offered it
        assert bag.topics["/sim/world"].qos[0]["durability"] == "transient_local"
        assert bag.topics["/clock"].qos[0]["reliability"] == "reliable"
        msgs = list(bag.messages(["/clock", "/sim/world"]))
    clock_values = set()
    for topic, type_name, t_ns, data in msgs:
        if topic == "/clock":
            c = B.decode(type_name, data).clock
            value = c.sec * 10**9 + c.nanosec
            assert t_ns == value, f"a /clock message is logged at {t_ns}, not at its own time {value}"
            clock_values.add(value)
    assert len(clock_values) == 30 and min(clock_values) == 100 * 10**9
    stamps = []
    for topic, type_name, t_ns, data in msgs:
        if topic == "/sim/world":
            stamp_ns = round(json.loads(B.decode(type_name, data).data)["stamp"] * 1e9)
            stamps.append(stamp_ns)
            assert t_ns in clock_values, f"snapshot log time {t_ns} is not a /clock value (wall time?)"
            assert stamp_ns - 2 * 10**8 <= t_ns <= stamp_ns, f"snapshot {stamp_ns} logged at {t_ns}"
    assert stamps == sorted(stamps) and len(stamps) == 30

    # reader 2: the mcap library with the mcap_ros2 decoder
    m = read_with_mcap(out_dir)
    for topic, n in published.items():
        assert len(m.get(topic, [])) == n, f"mcap reader: {topic} has {len(m.get(topic, []))}, expected {n}"
    assert {s for _, s, _ in m["/sim/world"]} == {"std_msgs/msg/String"}
    worlds = [json.loads(d.data)["stamp"] for _, _, d in m["/sim/world"]]
    assert worlds == pytest.approx([100 + 0.1 * k for k in range(30)])
    packets = [bytes(d.data) for _, _, d in m["/robot_1/radio/tx"]]
    assert packets == [bytes([1, k, 0, 0, 0, 0]) for k in range(0, 30, 5)]


def test_record_chosen_topics_for_a_simulated_duration(tmp_path, procs):
    """--topics records only those; --duration counts simulated seconds (from /clock) and ends by itself."""
    out_dir = tmp_path / "dur"
    rec = procs.start([SOCBOTS, "record", "--topics", "/clock", "sim/world", "--output", str(out_dir),
                       "--duration", "1.0"], name="record")
    world = procs.start(FAKE_WORLD + ["--count", "40", "--t0", "20", "--dt", "0.1", "--radio-every", "0",
                                      "--wait-subscribers"], name="fake_world")
    rc = rec.wait(60)
    log = stopped_output(rec)
    assert rc == 0 and "Traceback" not in log, f"record exited {rc}:\n{log}\n{world.describe()}"
    with B.Bag(out_dir) as bag:
        assert sorted(bag.topics) == ["/clock", "/sim/world"]
        clocks = [t for _, _, t, _ in bag.messages(["/clock"])]
    assert clocks[0] == 20 * 10**9, "recording starts at the first published /clock"
    assert 1.0 <= (clocks[-1] - clocks[0]) / 1e9 <= 1.0 + 0.1 + 1e-9, clocks


def test_record_interrupted_before_any_message_leaves_a_bag_that_opens(tmp_path, procs):
    out_dir = tmp_path / "early"
    rec = procs.start([SOCBOTS, "record", "--topics", "/sim/world", "--output", str(out_dir)], name="record")
    wait_until(lambda: "Ctrl-C to stop" in rec.output(), 30, "the recorder to start\n" + rec.describe())
    rc = rec.stop()
    log = stopped_output(rec)
    assert "Traceback" not in log and rc == 1 and "/sim/world never appeared" in log, f"exit {rc}:\n{log}"
    with B.Bag(out_dir) as bag:
        assert bag.message_count == 0


def test_record_unknown_topic_says_so_and_still_closes_the_bag(spawns, tmp_path):
    out_dir = tmp_path / "unknown"
    out = run("record", "--topics", "/no_such_topic", "--output", str(out_dir), "--clock", "wall",
              "--duration", "1")
    assert_clean_failure(out, "/no_such_topic", "never appeared")
    with B.Bag(out_dir) as bag:
        assert bag.message_count == 0 and bag.time_source == "wall"


def test_record_refuses_an_existing_output(spawns, tmp_path):
    out = run("record", "--all", "--output", str(tmp_path), "--duration", "1")
    assert_clean_failure(out, "exists already")


# ---------------------------------------------------------------- replay ---------------------------------------------
def _chatter_bag(path, n=20, t0=50.0, dt=0.1):
    with B.BagWriter(path, {B.KEY_TIME_SOURCE: "sim"}) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", [RELIABLE])
        w.add_topic("/replay/chatter", "std_msgs/msg/String", [RELIABLE])
        for k in range(n):
            t_ns = int(round((t0 + k * dt) * 1e9))
            w.write("/clock", t_ns, clock_cdr(t_ns))
            w.write("/replay/chatter", t_ns, string_cdr(json.dumps({"count": k})))
    return [json.dumps({"count": k}) for k in range(n)], [int(round((t0 + k * dt) * 1e9)) for k in range(n)]


def _clock_ns(msg):
    return msg.clock.sec * 10**9 + msg.clock.nanosec


def test_replay_republishes_in_order_with_clock_and_timing(tmp_path, ros, procs):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String
    payloads, times = _chatter_bag(tmp_path / "chat")
    ros.subscribe("/replay/chatter", String)
    ros.subscribe("/clock", Clock)
    rate = 2.0
    rep = procs.start([SOCBOTS, "replay", str(tmp_path / "chat"), "--rate", str(rate), "--delay", "0",
                       "--wait-for-subscriber", "/replay/chatter", "--wait-for-subscriber", "/clock"], name="replay")
    got = ros.wait_for("/replay/chatter", len(payloads), timeout=60, procs=[rep])
    assert [m.data for m in got] == payloads
    assert rep.wait(30) == 0, rep.describe()
    clocks = [_clock_ns(m) for m in ros.got("/clock")]
    assert clocks == times, "the bag's /clock was not replayed as recorded"
    arrivals = ros.stamps["/replay/chatter"]
    span = (times[-1] - times[0]) / 1e9 / rate
    assert arrivals[-1] - arrivals[0] >= 0.5 * span, (
        f"replay at rate {rate} took {arrivals[-1] - arrivals[0]:.3f} s for a {span:.3f} s schedule")


def test_replay_without_recorded_clock_makes_clock_from_log_times(tmp_path, ros, procs):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String
    payloads, times = _chatter_bag(tmp_path / "chat", n=8)
    ros.subscribe("/replay/chatter", String)
    ros.subscribe("/clock", Clock)
    rep = procs.start([SOCBOTS, "replay", str(tmp_path / "chat"), "--rate", "10", "--delay", "0", "--topics",
                       "/replay/chatter", "--wait-for-subscriber", "/replay/chatter", "--wait-for-subscriber",
                       "/clock"], name="replay")
    got = ros.wait_for("/replay/chatter", len(payloads), timeout=60, procs=[rep])
    assert [m.data for m in got] == payloads
    assert rep.wait(30) == 0, rep.describe()
    wait_until(lambda: len(ros.got("/clock")) >= len(times), 10, "a /clock per replayed log time")
    assert [_clock_ns(m) for m in ros.got("/clock")] == times


# ---------------------------------------------------------------- bad input ------------------------------------------
@pytest.fixture
def small_bag(tmp_path):
    path = tmp_path / "small"
    write_world_bag(path, [snapshot(0.5 * k, moving_robots(k)) for k in range(40)])
    return path


@pytest.mark.parametrize("cmd", ["replay", "render"])
def test_missing_bag_folder(spawns, tmp_path, cmd):
    extra = ["--output", str(tmp_path / "x.png")] if cmd == "render" else []
    assert_clean_failure(run(cmd, str(tmp_path / "nope"), *extra), "no bag at", "nope")


@pytest.mark.parametrize("cmd", ["replay", "render"])
def test_folder_without_metadata(spawns, tmp_path, small_bag, cmd):
    (small_bag / "metadata.yaml").unlink()
    extra = ["--output", str(tmp_path / "x.png")] if cmd == "render" else []
    assert_clean_failure(run(cmd, str(small_bag), *extra), "no metadata.yaml", "killed before")


@pytest.mark.parametrize("cmd", ["replay", "render"])
def test_truncated_mcap(spawns, tmp_path, small_bag, cmd):
    mcap = next(small_bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    extra = ["--output", str(tmp_path / "x.png")] if cmd == "render" else []
    assert_clean_failure(run(cmd, str(small_bag), *extra), "cannot read", str(small_bag))


def test_replay_unknown_topic(spawns, small_bag):
    assert_clean_failure(run("replay", str(small_bag), "--topics", "/no/such"), "/no/such", "not in", "/sim/world")


def test_replay_empty_window(spawns, small_bag):
    assert_clean_failure(run("replay", str(small_bag), "--from", "1000"), "empty time window")


def test_render_empty_window(spawns, tmp_path, small_bag):
    assert_clean_failure(run("render", str(small_bag), "--output", str(tmp_path / "x.gif"), "--from", "100",
                             "--to", "200"), "empty time window", "0 to 19.5 s")


def test_render_bag_without_world(spawns, tmp_path):
    path = tmp_path / "chat"
    _chatter_bag(path, n=3)
    assert_clean_failure(run("render", str(path), "--output", str(tmp_path / "x.png")), "no /sim/world")


# ---------------------------------------------------------------- the core, without ROS ------------------------------
def test_bag_round_trip_keeps_types_qos_counts_and_custom_data(tmp_path):
    path = tmp_path / "rt"
    with B.BagWriter(path, {"socbots.note": "x"}) as w:
        w.add_topic("/a", "std_msgs/msg/String", [RELIABLE])
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", [{"reliability": "best_effort", "durability": "volatile"}])
        for k in range(5):
            w.write("/a", 10 + k, string_cdr(str(k)))
        w.write("/clock", 12, clock_cdr(12))
    with B.Bag(path) as bag:
        assert {t: (i.type, i.count) for t, i in bag.topics.items()} == {
            "/a": ("std_msgs/msg/String", 5), "/clock": ("rosgraph_msgs/msg/Clock", 1)}
        assert bag.topics["/clock"].qos[0]["reliability"] == "best_effort"
        assert bag.custom["socbots.note"] == "x"
        order = [(tp, t) for tp, _, t, _ in bag.messages()]
        assert [t for _, t in order] == sorted(t for _, t in order)
        assert [B.decode("std_msgs/msg/String", d).data for _, _, _, d in bag.messages(["/a"], 11, 13)] == \
            ["1", "2", "3"]
        with pytest.raises(B.BagError, match="not in"):
            list(bag.messages(["/b"]))


def test_type_definitions_and_hashes_match_the_installed_types():
    msgdef, rihs = B.type_definition("std_msgs/msg/String")
    assert msgdef.strip() == "string data" and rihs.startswith("RIHS01_")
    with pytest.raises(B.BagError, match="no message definition"):
        B.type_definition("no_pkg/msg/Nothing")


def test_log_timer_stamps_each_message_with_the_clock_in_force_when_it_was_sent():
    lt = B.LogTimer("auto", clock_wait_s=5, hold_s=1.0)
    s = 10**9  # wall ns of sending
    assert lt.message("/a", b"early", src_ns=1 * s, recv_ns=1 * s) == []  # before any /clock: held
    assert lt.poll(10.0, clock_publishers=1, now_ns=1 * s) == []  # a /clock publisher exists: keep waiting
    assert lt.clock(7_000, src_ns=2 * s) == [("/a", 7_000, b"early")] and lt.source == "sim"
    # sent after the clock of 7000 but before the next one: held until a later /clock is received
    # the recorder lags 2 s behind, and the next clock (sent at 4 s) is received after a message sent at 5 s
    assert lt.message("/a", b"m1", src_ns=3 * s, recv_ns=5 * s) == []
    assert lt.message("/b", b"m2", src_ns=5 * s, recv_ns=5 * s + 10) == []
    assert lt.clock(8_000, src_ns=4 * s, recv_ns=5 * s + 20) == [("/a", 7_000, b"m1")]
    assert lt.clock(9_000, src_ns=6 * s, recv_ns=6 * s) == [("/b", 8_000, b"m2")]
    # no later clock (a paused simulator): released after hold_s with the newest clock sent before it
    assert lt.message("/a", b"m3", src_ns=7 * s, recv_ns=7 * s) == []
    assert lt.poll(20.0, 1, now_ns=7 * s + s // 2) == []
    assert lt.poll(20.0, 1, now_ns=8 * s) == [("/a", 9_000, b"m3")]
    assert lt.message("/a", b"m4", src_ns=9 * s, recv_ns=9 * s) == []
    assert lt.flush() == [("/a", 9_000, b"m4")]


def test_log_timer_falls_back_to_wall_time_without_clock():
    lt = B.LogTimer("auto", clock_wait_s=2)
    lt.message("/a", b"1", src_ns=123, recv_ns=150)
    assert lt.poll(1.0, clock_publishers=0, now_ns=200) == []
    assert lt.poll(2.5, clock_publishers=0, now_ns=300) == [("/a", 123, b"1")] and lt.source == "wall"
    assert lt.clock(5, src_ns=400) == [] and lt.late_clock
    assert B.LogTimer("wall").message("/a", b"x", 99, 100) == [("/a", 99, b"x")]
    with pytest.raises(ValueError):
        B.LogTimer("sometimes")


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.integers(0, 10**6)), min_size=1, max_size=60), st.randoms())
def test_log_timer_sim_log_times_are_the_clock_at_sending(events, rnd):
    """A simulator sends clocks (increasing values) and messages in turn; the recorder receives them in any
    interleaving that keeps each topic's order. Every message gets the newest clock value sent before it
    (the first clock's if none), exactly once, in sending order."""
    sent, clock_value = [], 0
    for k, (is_clock, dv) in enumerate(events):
        if is_clock:
            clock_value += dv
            sent.append(("clock", k, clock_value))
        else:
            sent.append(("msg", k, None))
    clocks = [e for e in sent if e[0] == "clock"]
    msgs = [e for e in sent if e[0] == "msg"]
    # receive order: merge the two topic streams at random
    received, ci, mi = [], 0, 0
    while ci < len(clocks) or mi < len(msgs):
        if mi >= len(msgs) or (ci < len(clocks) and rnd.random() < 0.5):
            received.append(clocks[ci])
            ci += 1
        else:
            received.append(msgs[mi])
            mi += 1
    lt = B.LogTimer("sim", hold_s=1e6)
    out = []
    for kind, k, value in received:
        if kind == "clock":
            out += lt.clock(value, src_ns=k)
        else:
            out += lt.message("/m", str(k).encode(), src_ns=k, recv_ns=k)
    out += lt.flush()
    assert [int(d) for _, _, d in out] == [k for _, k, _ in msgs], "each message once, in sending order"
    first = clocks[0][2] if clocks else None
    for _, t, d in out:
        before = [v for _, kc, v in clocks if kc < int(d)]
        want = before[-1] if before else first
        if want is not None:
            assert t == want, f"message sent at {int(d)} logged at {t}, the clock then was {want}"


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(0, 10**12), min_size=1, max_size=40).map(sorted),
       st.floats(0.01, 100, allow_nan=False))
def test_play_schedule_scales_by_rate(times, rate):
    due = list(B.play_schedule(times, rate))
    assert due[0] == 0 and due == sorted(due)
    assert due[-1] == pytest.approx((times[-1] - times[0]) / 1e9 / rate)
