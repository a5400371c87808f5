"""Limits said up front: the robot count, the arena's parking, children that die with their launcher, and
Fast DDS shared-memory files that killed processes leave behind."""
import fcntl
import os
import signal
import subprocess
import sys
import textwrap

from graph import SOCBOTS, wait_until
from msgs_json.rosenv import clean_stale_fastdds_shm
from msgs_json.arena import MAX_ROBOTS, graph_robot_count_problem


def _run(*argv):
    p = subprocess.run([SOCBOTS, *argv], capture_output=True, text=True, timeout=60)
    return p.returncode, (p.stdout + p.stderr).strip()


def test_too_many_robots_is_one_line_from_sim_and_robot_alike(spawns):
    assert MAX_ROBOTS == 15
    rc, out = _run("sim", "--robots", "16")
    assert rc == 2 and len(out.splitlines()) == 1 and "1..15" in out and "4 bits" in out, out
    rc, out = _run("robot", "--id", "16")
    assert rc == 2 and len(out.splitlines()) == 1 and "1..15" in out, out


def test_an_arena_that_cannot_park_the_robots_is_refused_in_one_line_naming_the_config(spawns):
    rc, out = _run("sim", "--robots", "12")
    assert rc == 2 and len(out.splitlines()) == 1, out
    assert "arena.home" in out and "--config" in out, out
    assert graph_robot_count_problem(9) is None


def test_sim_without_robots_option_takes_the_count_from_parameters_and_checks_it_in_one_line(spawns):
    rc, out = _run("sim", "--duration", "0.2", "--rtf", "max", "--ros-args", "-p", "startup_timeout_s:=0.0")
    assert rc == 0 and "simulating 4 robots" in out, out
    rc, out = _run("sim", "--duration", "0.2", "--ros-args", "-p", "robots:=12")
    assert rc == 2 and len(out.splitlines()) == 1 and "arena.home" in out, out


def test_children_die_with_a_killed_launcher(spawns):
    parent = subprocess.Popen([sys.executable, "-c", textwrap.dedent("""
        import signal, subprocess, sys
        from msgs_json.rosenv import supervised_child
        c = subprocess.Popen([sys.executable, "-c", "import signal; signal.pause()"], start_new_session=True,
                             preexec_fn=supervised_child())
        print(c.pid, flush=True)
        signal.pause()  # until killed
    """)], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    parent.send_signal(signal.SIGKILL)
    parent.wait(timeout=10)

    def gone():
        try:
            with open(f"/proc/{child}/stat") as f:
                return f.read().split()[2] == "Z"  # a zombie waiting for init is dead
        except FileNotFoundError:
            return True
    try:
        wait_until(gone, 10, f"child {child} to die with its SIGKILLed parent")
    finally:
        if not gone():
            os.kill(child, signal.SIGKILL)


def test_a_supervised_child_heeds_sigint_even_when_its_launcher_was_started_with_it_ignored(spawns):
    # as a shell without job control starts `socbots run ... &`: SIGINT ignored, and children inherit that
    out = subprocess.run([sys.executable, "-c", textwrap.dedent("""
        import signal, subprocess, sys
        from msgs_json.rosenv import supervised_child
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        probe = [sys.executable, "-c", "import signal; print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)"]
        plain = subprocess.run(probe, capture_output=True, text=True).stdout.strip()
        supervised = subprocess.run(probe, capture_output=True, text=True, preexec_fn=supervised_child()).stdout.strip()
        print(plain, supervised)
    """)], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    plain, supervised = out.stdout.split()
    assert plain == "True", "the premise: a plain child of a process that ignores SIGINT ignores it too"
    assert supervised == "False", "a child started with supervised_child() still ignores SIGINT, so Ctrl-C or the " \
        "launcher's stop cannot end it"


def test_stale_shared_memory_is_removed_and_live_segments_are_kept(tmp_path):
    for name in ("fastrtps_dead", "fastrtps_dead_el", "fastrtps_live", "fastrtps_live_el", "fastrtps_port7400"):
        (tmp_path / name).write_bytes(b"x")
    fd = os.open(tmp_path / "fastrtps_live_el", os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX)  # as a live participant holds it
    try:
        removed = {os.path.basename(p) for p in clean_stale_fastdds_shm(str(tmp_path))}
    finally:
        os.close(fd)
    assert removed == {"fastrtps_dead", "fastrtps_dead_el"}, removed
    left = {p.name for p in tmp_path.iterdir()}
    assert left == {"fastrtps_live", "fastrtps_live_el", "fastrtps_port7400"}, left
