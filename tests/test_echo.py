"""`socbots echo` prints what `ros2 topic echo` prints: byte fields as characters, arrays as YAML
lists, truncation at 128 with '...', --no-arr abbreviations, --field selection, and --json keys."""
import json
import subprocess

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped
from std_msgs.msg import String, UInt8MultiArray

from graph import SOCBOTS
from msgs_json.rosenv import child_env
from msgs_json.rosyaml import echo_text


def test_byte_field_is_printed_as_its_character_like_ros2_topic_echo():
    m = DiagnosticStatus(level=DiagnosticStatus.ERROR, name="sim: robot_1", hardware_id="robot_1",
                         values=[KeyValue(key="watchdog_stops", value="1")])
    assert echo_text(m) == ('level: "\\x02"\nname: \'sim: robot_1\'\nmessage: \'\'\nhardware_id: robot_1\n'
                            "values:\n- key: watchdog_stops\n  value: '1'\n---\n")
    assert echo_text(DiagnosticStatus()).startswith('level: "\\0"\n')


def test_uint8_arrays_strings_and_fixed_arrays_follow_the_convert_rules():
    u = UInt8MultiArray()
    u.data = bytes([1, 2, 255])
    assert echo_text(u) == "layout:\n  dim: []\n  data_offset: 0\ndata:\n- 1\n- 2\n- 255\n---\n"
    long = "x" * 130
    assert echo_text(String(data=long)) == f"data: {'x' * 128}...\n---\n"
    assert echo_text(String(data=long), truncate_length=None) == f"data: {long}\n---\n"
    p = PoseWithCovarianceStamped()
    assert "  covariance:\n  - 0.0\n  - 0.0\n  - '...'\n" in echo_text(p, truncate_length=2)
    assert "  covariance: '<array type: double[36]>'\n" in echo_text(p, no_arr=True)
    assert "frame_id: '<string length: <0>>'" in echo_text(p, no_str=True)
    assert echo_text(2.5) == "2.5\n---\n"  # a selected plain field: print(value)


def test_echo_prints_diagnostics_bytes_a_field_and_json_keys_from_its_help(procs):
    procs.start([SOCBOTS, "sim", "--robots", "1", "--rtf", "2", "--ros-args", "-p", "startup_timeout_s:=0.0",
                 "-p", "answer_timeout_s:=0.1"], name="sim")
    # the first status may come before the simulator has waited answer_timeout_s for the robot (level OK);
    # within three (1 Hz) the silent robot_1 is an ERROR, whose level byte prints as ros2 topic echo prints it
    out = subprocess.run([SOCBOTS, "echo", "/diagnostics", "--count", "3", "--timeout", "30"], capture_output=True,
                         text=True, timeout=60, env=child_env())
    assert out.returncode == 0, out.stderr
    assert '- level: "\\x02"' in out.stdout and "hardware_id: robot_1" in out.stdout, out.stdout
    out = subprocess.run([SOCBOTS, "echo", "/robot_1/ground_truth", "--once", "--field", "pose.pose.position",
                          "--timeout", "30"], capture_output=True, text=True, timeout=60, env=child_env())
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert [ln.split(":")[0] for ln in lines] == ["x", "y", "z", "---"], out.stdout
    out = subprocess.run([SOCBOTS, "echo", "/robot_1/ground_truth", "--once", "--field", "pose.nope"],
                         capture_output=True, text=True, timeout=60, env=child_env())
    assert out.returncode == 1 and "nope" in out.stderr, out.stderr
    help_text = subprocess.run([SOCBOTS, "echo", "--help"], capture_output=True, text=True, timeout=60).stdout
    out = subprocess.run([SOCBOTS, "echo", "/clock", "--once", "--json", "--timeout", "30"], capture_output=True,
                         text=True, timeout=60, env=child_env())
    assert out.returncode == 0, out.stderr
    obj = json.loads(out.stdout.splitlines()[0])
    help_keys = help_text.split("{", 1)[1].split("}", 1)[0]
    assert set(obj) == {k.split("(")[0].strip() for k in help_keys.split(",")}, (set(obj), help_keys)
    assert set(obj["message"]["clock"]) == {"sec", "nanosec"}


def test_echo_json_applies_truncate_length_and_no_str(procs, tmp_path):
    """--json shortens as the YAML does when asked (a String's JSON payload is cut after it is parsed), and is
    whole otherwise; a replayed /sim/world snapshot is the publisher."""
    from bag_helpers import moving_robots, snapshot, write_world_bag
    bag = tmp_path / "world"
    snap = snapshot(0.0, moving_robots(0))
    write_world_bag(bag, [snap], with_clock=False)

    def echoed(*flags):
        rep = procs.start([SOCBOTS, "replay", str(bag), "--clock", "off", "--delay", "0", "--quiet",
                           "--wait-for-subscriber", "/sim/world", "--wait-timeout", "60"], name="replay")
        out = subprocess.run([SOCBOTS, "echo", "/sim/world", "--once", "--json", "--timeout", "60", *flags],
                             capture_output=True, text=True, timeout=90, env=child_env())
        assert out.returncode == 0, out.stderr + rep.describe()
        return json.loads(out.stdout.splitlines()[0])["message"]

    assert echoed() == {"data": snap}, "no flag: the whole payload"
    cut = echoed("-l", "1")["data"]
    assert cut["robots"] == [snap["robots"][0], "..."] and len(snap["robots"]) == 3
    assert cut["arena"]["home"] == [0.0, "..."]
    text = json.dumps(snap)
    assert echoed("--no-str") == {"data": f"<string length: <{len(text)}>>"}
