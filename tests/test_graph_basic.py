"""Foundation: real processes talking over real DDS, watched by `socbots echo` as a third process."""
import json
import subprocess
import sys

from graph import SOCBOTS, REPO, wait_until
from msgs_json.rosenv import child_env
from std_msgs.msg import String

CHATTER = [sys.executable, str(REPO / "tests" / "nodes" / "chatter.py")]


def test_two_processes_exchange_and_echo_prints_it(ros, procs):
    talker = procs.start(CHATTER + ["talk", "--ros-args", "-r", "__ns:=/demo"], name="talker")
    relay = procs.start(CHATTER + ["relay", "--ros-args", "-r", "__ns:=/demo"], name="relay")
    ros.subscribe("/demo/chatter_relayed", String)
    msgs = ros.wait_for("/demo/chatter_relayed", 3, timeout=30, procs=[talker, relay])
    first = json.loads(msgs[0].data)
    assert first["from"] == "/demo/talker" and first["relayed_by"] == "/demo/relay", first

    out = subprocess.run([SOCBOTS, "echo", "/demo/chatter_relayed", "--once", "--json", "--timeout", "20"],
                         capture_output=True, text=True, timeout=60, env=child_env())
    assert out.returncode == 0, f"socbots echo failed: {out.stderr}"
    line = json.loads(out.stdout.strip().splitlines()[0])
    assert line["type"] == "std_msgs/msg/String"
    assert line["message"]["data"]["relayed_by"] == "/demo/relay", line

    # plain (ros2 topic echo style) output of the same topic
    out = subprocess.run([SOCBOTS, "echo", "/demo/chatter", "--count", "2", "--timeout", "20"],
                         capture_output=True, text=True, timeout=60, env=child_env())
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("---") == 2 and '"count"' in out.stdout, out.stdout


def test_echo_on_missing_topic_fails_with_a_message(spawns):
    out = subprocess.run([SOCBOTS, "echo", "/no_such_topic", "--timeout", "3"], capture_output=True, text=True,
                         timeout=60, env=child_env())
    assert out.returncode != 0
    assert "/no_such_topic" in out.stderr and "did not appear" in out.stderr, out.stderr


def test_topics_lists_types_counts_and_rates(procs):
    talker = procs.start(CHATTER + ["talk", "--ros-args", "-r", "__ns:=/rate"], name="talker")

    def listed():
        out = subprocess.run([SOCBOTS, "topics", "--json", "--hz", "--window", "2"], capture_output=True, text=True,
                             timeout=60, env=child_env())
        assert out.returncode == 0, out.stderr
        rows = {r["name"]: r for r in json.loads(out.stdout)["topics"]}
        return rows.get("/rate/chatter")
    row = wait_until(listed, 40, "/rate/chatter in `socbots topics`" + ("" if talker.alive() else talker.describe()))
    assert row["type"] == "std_msgs/msg/String" and row["publishers"] == 1
    assert 5 <= row["hz"] <= 13, f"talker publishes at 10 Hz, measured {row['hz']}"


def test_topics_sees_rosout_of_other_processes(procs):
    """topics works on any topic: every node publishes /rosout."""
    procs.start(CHATTER + ["talk", "--ros-args", "-r", "__ns:=/ro"], name="talker")

    def rosout_type():
        out = subprocess.run([SOCBOTS, "topics", "--json"], capture_output=True, text=True, timeout=60,
                             env=child_env())
        return {r["name"]: r for r in json.loads(out.stdout)["topics"]}.get("/rosout")
    row = wait_until(rosout_type, 40, "/rosout in `socbots topics`")
    assert row["type"] == "rcl_interfaces/msg/Log" and row["publishers"] >= 1, row


def test_an_echo_stuck_past_its_timeout_prints_its_stacks_and_exits(spawns):
    """Stuck (here: a set-up that never returns), `socbots echo --timeout T` exits 1 ECHO_STUCK_S after T with
    every thread's stack on stderr, instead of hanging."""
    import time
    code = ("import argparse, threading, socbots_tools.graph_tools as g\n"
            "g.ECHO_STUCK_S = 1.0\n"
            "def stuck_setup(args):\n"
            "    threading.Event().wait()  # never set: blocked for good\n"
            "g._echo = stuck_setup\n"
            "g.cmd_echo(argparse.Namespace(timeout=0.5))\n")
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=child_env())
    took = time.monotonic() - t0
    assert out.returncode == 1 and took < 20, f"exit {out.returncode} after {took:.1f} s\n{out.stderr[-2000:]}"
    assert "Timeout" in out.stderr and "stuck_setup" in out.stderr, out.stderr[-2000:]
