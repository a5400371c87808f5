"""No message crashes a node: every subscription callback of the simulator and of each robot process kind
is fed arbitrary messages of its ROS type, in process, and each reject is counted.

Hypothesis builds the messages from the types' own field lists (random strings, JSON nested far beyond the
depth cap, megabyte payloads, NaN and inf, random byte arrays). About 10,500 examples in all (see N_*).
"""
from __future__ import annotations

import argparse
import json
import math

import jsonschema
import pytest
import rclpy
from hypothesis import HealthCheck, given, settings, strategies as st
from rclpy.context import Context

from msgs_json import codec
from msgs_json.codec import PayloadError
from tiers import fuzz_examples
from msgs_json.rosutil import message_class

N_DECODE = 1000   # the codec alone
N_SIM = 400       # per simulator subscription (2 robots: 3 each, plus 2 instructor topics -> 8)
N_ROBOT = 350     # per robot-process subscription (forage 6, troupe leader 6, follower 6, pattern 2; /clock included)
# 1000 + 8 * 400 + 20 * 350 = 11,200 examples in the whole suite; a quarter in the fast loop (tiers.py)
FUZZ = settings(max_examples=N_SIM, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# ---- payloads -------------------------------------------------------------------------------------
def _deep(n: int, opener: str) -> str:
    closer = {"[": "]", "{": "}"}[opener]
    if opener == "{":
        return '{"a":' * n + "1" + closer * n
    return opener * n + closer * n


json_text = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False, allow_infinity=False) | st.integers() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=20).map(json.dumps)
_num = st.floats(min_value=0, max_value=1e308) | st.integers(0, 10**30)
sensors_shaped = st.fixed_dictionaries({  # schema-valid bundles with extreme values: they reach the controller
    "robot": st.integers(1, 2**40), "stamp": _num, "seq": st.integers(0, 2**70),
    "ir": st.lists(_num, min_size=8, max_size=8), "ir_gripper": st.lists(_num, min_size=2, max_size=2),
    "bump": st.lists(st.booleans(), min_size=8, max_size=8), "break_beam": st.lists(st.booleans(), min_size=2, max_size=2),
    "gripper": st.fixed_dictionaries({"position": st.floats(0, 1), "height": st.floats(0, 1),
                                      "force": st.lists(_num, min_size=2, max_size=2)}),
    "motor_current": st.lists(st.floats(-1e308, 1e308), min_size=2, max_size=2),
    "wheel_speed": st.lists(st.floats(-1e308, 1e308), min_size=2, max_size=2),
    "battery": st.fixed_dictionaries({"voltage": _num, "current": st.floats(-1e308, 1e308)}),
}).map(json.dumps)
nasty_text = st.one_of(
    sensors_shaped,
    st.text(max_size=200),
    json_text,
    st.builds(_deep, st.integers(33, 60_000), st.sampled_from("[{")),        # the 50 kB gripper command
    st.builds(lambda n: "x" * n, st.integers(codec.MAX_BYTES + 1, codec.MAX_BYTES + 4096)),  # over the size cap
    st.sampled_from(['{"stamp": NaN}', '{"stamp": Infinity}', '[-Infinity]', '{"grip": "open"', '\ud800', '"\\ud800"',
                     '{"grip": "open"}', '{"lift": "up"}', '{"grip": "close", "lift": "down"}']),
)


def _scalar(t: str):
    ints = {"uint8": (0, 255), "int8": (-128, 127), "byte": (0, 255), "char": (0, 255), "int16": (-2**15, 2**15 - 1),
            "uint16": (0, 2**16 - 1), "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
            "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1)}
    if t in ints:
        return st.integers(*ints[t])
    if t == "double":
        return st.floats(allow_nan=True, allow_infinity=True)
    if t == "float":
        return st.floats(width=32, allow_nan=True, allow_infinity=True)
    if t == "boolean":
        return st.booleans()
    if t == "string":
        return nasty_text
    return None


def message_strategy(cls):
    """Arbitrary instances of a ROS message class, built from its field list."""
    fields = {}
    for name, t in cls.get_fields_and_field_types().items():
        if t.startswith("sequence<"):
            inner = t[len("sequence<"):-1].split(",")[0]
            fields[name] = (st.binary(max_size=64) if inner in ("uint8", "byte")
                            else st.lists(_scalar(inner) or message_strategy(message_class(inner)), max_size=3))
        elif "[" in t:
            inner, n = t[:-1].split("[")
            fields[name] = st.lists(_scalar(inner), min_size=int(n), max_size=int(n))
        elif _scalar(t) is not None:
            fields[name] = _scalar(t)
        else:
            fields[name] = message_strategy(message_class(t))

    def build(values):
        m = cls()
        for k, v in values.items():
            setattr(m, k, v)
        return m
    return st.fixed_dictionaries(fields).map(build)


def valid(kind: str, text: str) -> bool:
    """An independent oracle (plain json + jsonschema): would a careful reader accept this payload?"""
    try:
        obj = json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
        jsonschema.validate(obj, codec.schema(kind))
        return True
    except Exception:  # noqa: BLE001 - the oracle's only job is yes/no
        return False


# ---- codec -----------------------------------------------------------------------------------------
def test_decode_raises_only_payload_error(request):
    @given(nasty_text)
    @settings(FUZZ, max_examples=fuzz_examples(request.config, N_DECODE))
    def feed(text):
        try:
            codec.decode("gripper_command", text)
        except PayloadError:
            pass
    feed()


def test_deep_and_huge_payloads_are_refused_before_parsing():
    with pytest.raises(PayloadError, match="nested deeper than 32"):
        codec.decode("gripper_command", _deep(10_000, "["))
    with pytest.raises(PayloadError, match="over the 100-byte cap"):
        codec.decode("gripper_command", '{"grip": "open"}' + " " * 100, max_bytes=100)
    with pytest.raises(PayloadError, match="not valid JSON"):
        codec.decode("gripper_command", b'{"grip": "\xff"}')


def test_brackets_inside_strings_do_not_count_as_nesting():
    text = json.dumps({"stamp": 0.0, "robot": 1, "event": "[" * 100 + '\\"{' * 50})
    assert codec.decode("experiment_event", text, max_depth=1)["event"].startswith("[[[")


# ---- nodes -----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def context():
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def _call(sub, msg):
    from rclpy.subscription import Subscription
    if sub._callback_type is Subscription.CallbackType.WithMessageInfo:
        sub.callback(msg, {"publication_sequence_number": 1})
    else:
        sub.callback(msg)


def _finite(*xs) -> bool:
    return all(math.isfinite(x) for x in xs)


def _sim_rejects(node, r):
    c = node.counts[r]
    return sum(c[k] for k in ("rejected_cmd_vel", "rejected_gripper", "radio_dropped"))


CMD_VEL_ODDITIES = ("cmd_vel_wrong_frame", "cmd_vel_future_stamp", "cmd_vel_ignored_axes")


def _sim_oddities(node, r):
    return {k: node.counts[r][k] for k in CMD_VEL_ODDITIES}


def _cmd_vel_oddities(r, msg, now):
    """What a free-running simulator counts for a taken cmd_vel: a frame other than the robot's body frame (or
    'base_link', or ''), a stamp over 1 s ahead of the simulated time, a speed a differential drive cannot do."""
    t, tw = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, msg.twist
    return {"cmd_vel_wrong_frame": int(msg.header.frame_id not in ("", "base_link", f"robot_{r}/base_link")),
            "cmd_vel_future_stamp": int(t > now + 1.0),
            "cmd_vel_ignored_axes": int(any(x != 0 for x in (tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y)))}


@pytest.fixture(scope="module")
def sim(context):
    from rclpy.parameter import Parameter
    from sim_bridge.sim_node import SimNode
    node = SimNode(context=context, parameter_overrides=[Parameter("robots", value=2)])
    yield node
    node.destroy_node()


def _subs(node):
    return sorted(node.subscriptions, key=lambda s: s.topic_name)


SIM_TOPICS = ["/instructor/ir", "/instructor/reinforcement"] + [
    f"/robot_{r}/{t}" for r in (1, 2) for t in ("cmd_vel", "gripper/command", "radio/tx")]


@pytest.mark.parametrize("topic", SIM_TOPICS)
def test_simulator_survives_and_counts_arbitrary_messages(sim, topic, request):
    sub = next((s for s in sim.subscriptions if s.topic_name == topic), None)
    assert sub is not None, f"the simulator has no subscription on {topic}: {[s.topic_name for s in sim.subscriptions]}"
    r = int(topic.split("/")[1].split("_")[1]) if topic.startswith("/robot_") else None

    @given(message_strategy(sub.msg_type))
    @settings(FUZZ, max_examples=fuzz_examples(request.config, N_SIM))
    def feed(msg):
        before = _sim_rejects(sim, r) if r else sum(sim.global_counts.values())
        odd_before = _sim_oddities(sim, r) if r else {}
        _call(sub, msg)
        after = _sim_rejects(sim, r) if r else sum(sim.global_counts.values())
        if topic.endswith("cmd_vel"):  # taken, but counted: what a differential-drive base would not mean
            odd = {k: v - odd_before[k] for k, v in _sim_oddities(sim, r).items()}
            expected = _cmd_vel_oddities(r, msg, sim.world.time)
            assert odd == expected, f"cmd_vel oddities counted {odd}, expected {expected} for {msg.header}, {msg.twist}"
        if topic.endswith("cmd_vel") and not _finite(msg.twist.linear.x, msg.twist.angular.z):
            assert after == before + 1, f"non-finite cmd_vel {msg.twist.linear.x, msg.twist.angular.z} not counted"
        elif topic.endswith("gripper/command") and not valid("gripper_command", msg.data):
            assert after == before + 1, f"invalid gripper command {msg.data[:80]!r} not counted"
        elif topic.endswith("radio/tx") and len(msg.data) != 6:
            assert after == before + 1, f"{len(msg.data)}-byte packet not counted"
        else:
            assert after - before in (0, 1)
    feed()
    # and it runs on: a tick steps, publishes, and answers are still taken
    t0 = sim.world.time
    sim.step()
    assert sim.world.time > t0, "the simulator no longer steps after the fuzzing"


def _robot_nodes(context, **kw):
    from robot_nodes.robot_process import make_nodes
    args = argparse.Namespace(id=2, learner=None, role=None, behaviour=None, seed=0, size=2, checkpoint="", config="")
    vars(args).update(kw)
    return make_nodes(args, context=context)


ROBOT_KINDS = {"forage": {}, "leader": {"role": "leader"}, "follower": {"role": "follower"},
               "pattern": {"behaviour": "pattern"}}


def _rejected(nodes):
    return sum(getattr(n, "rejected", 0) + n.clock_guard.counts["clock_rejected"] for n in nodes)


@pytest.mark.parametrize("kind", ROBOT_KINDS)
def test_robot_process_survives_and_counts_arbitrary_messages(context, kind, request):
    from rclpy.parameter import Parameter
    kw = dict(ROBOT_KINDS[kind])
    nodes = _robot_nodes(context, **kw)
    if kind == "pattern":  # the pattern driver decodes its sensors only when it beacons
        for n in nodes:
            n.destroy_node()
        from robot_nodes.pattern_node import PatternNode
        nodes = [PatternNode(2, context=context, parameter_overrides=[Parameter("beacon_period_s", value=1.0)])]
    try:
        subs = [(n, s) for n in nodes for s in n.subscriptions if not s.topic_name.endswith("parameter_events")]
        assert subs, f"{kind}: no subscriptions found"
        for node, sub in subs:
            @given(message_strategy(sub.msg_type))
            @settings(FUZZ, max_examples=fuzz_examples(request.config, N_ROBOT))
            def feed(msg):
                before = _rejected(nodes)
                _call(sub, msg)
                after = _rejected(nodes)
                name = sub.topic_name
                if name.endswith("/sensors") and not valid("sensors", msg.data):
                    assert after == before + 1, f"{kind}: invalid sensor bundle {msg.data[:80]!r} not counted"
                elif name.endswith("/radio/rx") and len(msg.data) != 6:
                    assert after == before + 1, f"{kind}: {len(msg.data)}-byte packet not counted"
                elif name == "/clock" and msg.clock.sec < 0:
                    assert after == before + 1, f"{kind}: /clock at {msg.clock.sec} s not counted"
                elif name.endswith("/position"):
                    p = msg.pose.pose.position
                    if not _finite(p.x, p.y):
                        assert after == before + 1, f"{kind}: non-finite fix ({p.x}, {p.y}) not counted"
            feed()
    finally:
        for n in nodes:
            n.destroy_node()
