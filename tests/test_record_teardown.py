"""The recorder's ROS shutdown, once its bag is closed, may not hang the process: after TEARDOWN_S it says so
(the bag is complete; every thread's stack follows) and exits with the recording's own status, instead of being
SIGKILLed by the launcher and failing the run (seen once in CI: `socbots run --record`, the bag complete, the
recorder still in its shutdown 6 s later). A shutdown that returns in time is left alone."""
import subprocess
import sys

SCRIPT = """
import sys, threading
from pathlib import Path
from socbots_tools.bag_nodes import _close_within

class Writer:
    path = Path("/tmp/some.bag")
    counts = {"/clock": 7, "/sim/world": 5}

class Session:
    def close(self):
        if sys.argv[1] == "hangs":
            threading.Event().wait()  # a shutdown that never returns

_close_within(Session(), 0.5, Writer(), exit_code=int(sys.argv[2]))
print("closed", flush=True)
"""


def _run(mode: str, code: int):
    return subprocess.run([sys.executable, "-c", SCRIPT, mode, str(code)], capture_output=True, text=True, timeout=60)


def test_a_recorder_whose_ros_shutdown_hangs_exits_with_its_status_and_says_where_it_hung(spawns):
    for code in (0, 1):
        out = _run("hangs", code)
        assert out.returncode == code, f"exit {out.returncode}, not {code}: {out.stderr[-500:]}"
        assert "closed" not in out.stdout, "the hung shutdown returned"
        assert "the bag /tmp/some.bag is complete (12 messages)" in out.stderr and "after 0.5 s" in out.stderr, \
            out.stderr[-500:]
        assert "File " in out.stderr, "no stack of where it hung"


def test_a_recorder_whose_ros_shutdown_returns_is_left_alone(spawns):
    out = _run("returns", 1)
    assert out.returncode == 0 and out.stdout.strip() == "closed", (out.returncode, out.stdout, out.stderr[-300:])
    assert "ROS shutdown" not in out.stderr, out.stderr
