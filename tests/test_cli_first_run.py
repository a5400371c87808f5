"""What a user meets first: `socbots run` stopped by a signal still writes its summary; one-line refusals."""
from __future__ import annotations

import json
import signal
import sys

import pytest
from graph import SOCBOTS, wait_until
from rosgraph_msgs.msg import Clock

from msgs_json import qos

#: start a command with SIGINT ignored, as a shell without job control starts a background job (`cmd &`)
IGNORING_SIGINT = [sys.executable, "-c", "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                   "os.execv(sys.argv[1], sys.argv[1:])"]


@pytest.mark.parametrize("sig, inherited, times", [(signal.SIGINT, "ignored", 1), (signal.SIGTERM, "default", 1),
                                                   (signal.SIGINT, "default", 2)])
def test_a_signalled_run_stops_its_processes_and_writes_its_summary(sig, inherited, times, ros, procs, tmp_path):
    """Also with a second Ctrl-C while it stops (which then kills what still runs at once)."""
    ros.subscribe("/clock", Clock, qos.CLOCK)
    out = tmp_path / "run"
    argv = [SOCBOTS, "run", "--robots", "2", "--minutes", "30", "--rtf", "5", "--quiet", "--output", str(out)]
    run = procs.start((IGNORING_SIGINT if inherited == "ignored" else []) + argv, name="run")
    wait_until(lambda: len(ros.got("/clock")) >= 20 or not run.alive(), 60, f"the run's /clock\n{run.describe()}")
    assert run.alive(), f"the run ended before the signal\n{run.describe()}"
    run.kill(sig)
    if times == 2:  # while the run waits for its processes to stop
        wait_until(lambda: "stopped at t=" in (out / "logs" / "sim.log").read_text() or not run.alive(), 20,
                   f"the simulator to stop\n{run.describe()}")
        run.kill(sig)
    rc = run.wait(40)
    summary = out / "summary.json"
    assert summary.exists(), f"no summary.json after {sig.name} (exit {rc})\n{run.describe()}"
    s = json.loads(summary.read_text())
    assert s["state"] == "interrupted" and rc == 1, f"after {sig.name}: state {s['state']!r}, exit {rc}"
    assert all(c is not None for c in s["exit_codes"].values()), f"a process was left running: {s['exit_codes']}"
    if times == 2:  # what robots killed by the forced stop left in /dev/shm, before the next test's graph
        from msgs_json.rosenv import clean_stale_fastdds_shm
        clean_stale_fastdds_shm()
    if times == 1:  # (a second signal may kill a robot before its final save)
        assert (out / "learner_1.json").exists() and (out / "learner_2.json").exists(), "a robot kept no checkpoint"


def test_a_run_whose_recording_folder_exists_is_refused_before_anything_starts(tmp_path):
    from socbots_tools.cli import main
    bag, out = tmp_path / "bag", tmp_path / "run"
    bag.mkdir()
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--minutes", "1", "--record", str(bag), "--output", str(out)])
    assert f"--record {bag} already exists" in str(exc.value), exc.value
    assert not out.exists(), "the run made its output folder (and so started) before refusing the recording"


def test_too_many_robots_for_a_run_is_one_line_naming_the_command(tmp_path):
    from socbots_tools.cli import main
    with pytest.raises(SystemExit) as exc:
        main(["run", "--robots", "16", "--output", str(tmp_path / "run")])
    assert str(exc.value).startswith("socbots run: --robots must be 1..15, got 16"), exc.value
    assert not (tmp_path / "run").exists(), "the refused run made its output folder"


@pytest.mark.parametrize("argv, usage", [(["sim", "--bogus"], "usage: socbots sim"),
                                         (["forage", "learn", "--bogus"], "usage: socbots forage learn"),
                                         (["--bogus"], "usage: socbots [-h]")])
def test_an_unknown_option_is_refused_with_the_usage_of_the_command_it_was_given_to(argv, usage, capsys):
    from socbots_tools.cli import main
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.startswith(usage) and "unrecognized arguments: --bogus" in err, err
