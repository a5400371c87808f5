"""The message contract: schemas, codec errors that name the field, 6-byte radio packets."""

import pytest
from hypothesis import given, strategies as st

from msgs_json import codec, radio
from msgs_json.codec import PayloadError
from msgs_json.radio import RadioPacketError


def test_every_schema_is_a_valid_json_schema():
    assert {"sensors", "gripper_command", "world_snapshot", "learner_state", "experiment_event"} <= set(codec.kinds())
    for kind in codec.kinds():
        codec._validator(kind)  # check_schema raises on an invalid schema


def test_gripper_command_round_trip():
    text = codec.encode("gripper_command", {"grip": "close", "lift": "up"})
    assert codec.decode("gripper_command", text) == {"grip": "close", "lift": "up"}


def test_malformed_json_is_rejected_with_the_topic():
    with pytest.raises(PayloadError) as e:
        codec.decode("gripper_command", '{"grip": "close"', topic="/robot_1/gripper/command")
    assert "/robot_1/gripper/command" in str(e.value) and "not valid JSON" in str(e.value)


@pytest.mark.parametrize("payload, field", [
    ('{"grip": "squeeze"}', "grip"),
    ('{"lift": 3}', "lift"),
    ('{"grip": "open", "speed": 1}', "speed"),
])
def test_invalid_field_is_named(payload, field):
    with pytest.raises(PayloadError) as e:
        codec.decode("gripper_command", payload, topic="/robot_2/gripper/command")
    assert e.value.field == field, str(e.value)
    assert f"field '{field}'" in str(e.value)


def test_missing_required_field_is_named():
    bundle = {"robot": 1, "stamp": 0.0, "seq": 0}
    with pytest.raises(PayloadError) as e:
        codec.validate("sensors", bundle)
    assert e.value.field == "ir", str(e.value)


def test_nested_field_path_is_named():
    snap = {"stamp": 0, "day": True, "day_phase": 0.1, "arena": {"width": 5, "height": 5, "home": [0, 0, 1, 1]},
            "robots": [{"id": 1, "x": 0, "y": 0, "theta": 0, "gripper": {"position": 1, "height": 0},
                        "carrying": "puck"}], "pucks": []}
    with pytest.raises(PayloadError) as e:
        codec.validate("world_snapshot", snap)
    assert e.value.field == "robots.0.carrying", str(e.value)


def test_nan_is_rejected_both_ways():
    with pytest.raises(PayloadError):
        codec.decode("experiment_event", '{"stamp": NaN, "robot": 1, "event": "x"}')
    with pytest.raises(PayloadError):
        codec.encode("experiment_event", {"stamp": 1.0, "robot": 1, "event": "x", "reinforcement": float("nan")})


def test_unknown_kind_is_a_clear_error():
    with pytest.raises(PayloadError) as e:
        codec.decode("no_such_kind", "{}")
    assert "no schema named 'no_such_kind'" in str(e.value)


def test_packing_seven_bytes_raises():
    with pytest.raises(RadioPacketError, match="exactly 6 bytes"):
        radio.check_packet(bytes(7))
    with pytest.raises(RadioPacketError, match="exactly 6 bytes"):
        radio.unpack(bytes(7))
    with pytest.raises(RadioPacketError, match="exactly 6 bytes"):
        radio.unpack([1, 2, 3, 4, 5])


def test_field_out_of_range_raises():
    with pytest.raises(RadioPacketError, match="out of range"):
        radio.pack("signal", 1, signal=256, iteration=0)
    with pytest.raises(RadioPacketError, match="sender"):
        radio.pack("signal", 16, signal=1, iteration=0)
    with pytest.raises(RadioPacketError, match="missing"):
        radio.pack("signal", 1, signal=1)


@given(sender=st.integers(1, 15), signal=st.integers(0, 255), it=st.integers(0, 255))
def test_signal_round_trip(sender, signal, it):
    data = radio.pack("signal", sender, signal=signal, iteration=it)
    assert len(data) == radio.PACKET_BYTES
    assert radio.unpack(data) == ("signal", sender, {"signal": signal, "iteration": it})


def test_layouts_table_documents_every_byte():
    table = radio.layouts_table()
    assert "| signal (type 1) | 0 | header |" in table
    assert "padding" in table


def test_every_process_gets_local_discovery_and_the_fast_dds_profile_unless_the_user_set_them():
    import xml.etree.ElementTree as ET
    from msgs_json.rosenv import ensure_local_dds, profiles_file
    env: dict[str, str] = {}
    assert ensure_local_dds(env) == "LOCALHOST"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == profiles_file()
    for var in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        mine = {var: "/my/profiles.xml", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
        assert ensure_local_dds(mine) == "SUBNET"
        assert mine == {var: "/my/profiles.xml", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, mine
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    writer = ET.parse(profiles_file()).getroot().find("f:profiles/f:data_writer", ns)
    assert writer is not None and writer.get("is_default_profile") == "true", "no default data_writer profile"
    hb = writer.find("f:times/f:heartbeatPeriod", ns)
    period = int(hb.find("f:sec", ns).text) + int(hb.find("f:nanosec", ns).text) * 1e-9
    assert 0 < period <= 0.005, f"the reliable writers' heartbeat period is {period} s"
    reader = ET.parse(profiles_file()).getroot().find("f:profiles/f:data_reader", ns)
    assert reader is not None and reader.get("is_default_profile") == "true", "no default data_reader profile"
    delay = reader.find("f:times/f:heartbeatResponseDelay", ns)
    assert int(delay.find("f:sec", ns).text) == int(delay.find("f:nanosec", ns).text) == 0, "readers answer late"


def test_a_position_fix_survives_its_pose_message_bit_for_bit():
    """The graph's robot reads its fix from a PoseWithCovarianceStamped (heading as a quaternion); a headless robot
    gets the world's dict. One seed gives one run only if the two are equal to the last bit."""
    import math
    import numpy as np
    from msgs_json.conversions import fix_to_pose, pose_to_fix
    from msgs_json.geometry import fix_yaw
    from sim_bridge.world import World
    w = World(n_robots=4, seed=5)
    fixes = [f for _ in range(600) for f in w.step().positions.values()]
    rng = np.random.default_rng(1)
    fixes += [{"x": 1.0, "y": 2.0, "theta": fix_yaw(float(a)), "cov": [0.01, 0.02, 0.03]}
              for a in [math.pi, -math.pi, *rng.uniform(-7.0, 7.0, 20000)]]
    assert len(fixes) > 20100
    for f in fixes:
        assert pose_to_fix(fix_to_pose(f, 12.3)) == {k: f[k] for k in ("x", "y", "theta", "cov")}, f


def test_fix_yaw_keeps_every_finite_heading_inside_plus_minus_pi_and_returns_nan_for_the_rest():
    """A fuzzed pose once hung the robot in fix_yaw (NaN never lands inside (-pi, pi)); a heading that is not
    finite comes back as NaN, for the reader to reject."""
    import math
    from msgs_json.geometry import fix_yaw
    for a in (math.pi, -math.pi, math.pi - 1e-10, -math.pi + 1e-10, 1e300, -1e300, 0.0, 7.0):
        y = fix_yaw(a)
        assert -math.pi < y < math.pi and y == round(y, 9), (a, y)
    for a in (math.nan, math.inf, -math.inf):
        assert math.isnan(fix_yaw(a)), a


def test_a_child_process_that_dies_of_a_fatal_signal_leaves_its_python_stack(spawns, monkeypatch):
    """child_env (every process SocBots starts) turns on Python's fault handler unless the user set it: a segfault
    in a C extension at shutdown then leaves the stack of the crashing thread in the child's log, not just an exit
    status."""
    import subprocess
    import sys
    from msgs_json.rosenv import child_env
    monkeypatch.setenv("PYTHONFAULTHANDLER", "")
    assert child_env()["PYTHONFAULTHANDLER"] == "", "the user's own PYTHONFAULTHANDLER was overridden"
    monkeypatch.delenv("PYTHONFAULTHANDLER")
    code = "import ctypes\ndef crash_in_a_c_call():\n    ctypes.string_at(0)\ncrash_in_a_c_call()\n"
    p = subprocess.run([sys.executable, "-c", code], env=child_env(), capture_output=True, text=True, timeout=60)
    assert p.returncode == -11, f"the child was to die of SIGSEGV: exit {p.returncode}\n{p.stderr[-2000:]}"
    assert "Fatal Python error: Segmentation fault" in p.stderr and "crash_in_a_c_call" in p.stderr, \
        f"no Python stack in the child's stderr:\n{p.stderr[-2000:]}"
