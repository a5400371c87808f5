"""Bad command-line input is refused in one line that names the option or file, before any work starts, never
with a traceback: the language, bench, render/replay, echo, run/demo/troupe and hosts commands (run in process;
the commands that would start processes are refused at argument parsing, before any is started)."""
from __future__ import annotations

import json

import pytest

from socbots_tools.cli import main


def refusal(capsys, *argv) -> str:
    """Run ``socbots argv`` in process; assert it exits non-zero without a traceback; return its one-line message
    (argparse's ``error:`` line, a ``SystemExit`` message, or the one line a command printed on stderr)."""
    try:
        rc = main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err
    assert rc not in (0, None), f"socbots {' '.join(argv)} was not refused (exit {rc!r})"
    assert "Traceback" not in err, err
    if isinstance(rc, str):  # raise SystemExit("socbots ...: ..."): Python prints the message and exits 1
        msg = rc
    else:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert lines, f"socbots {' '.join(argv)} exited {rc} saying nothing"
        msg = lines[-1]
        if err.startswith("usage:"):  # argparse: its usage lines, then the one error line
            assert msg.startswith("socbots") and "error: argument " in msg, err
        else:
            assert len(lines) == 1, err
    assert "\n" not in msg.strip(), msg
    return msg


def _no_kernel(monkeypatch):
    """plain and batched only: no numba compile in a quick test"""
    from learner_nodes import language_kernel
    monkeypatch.setattr(language_kernel, "numba", None)


# ---------------------------------------------------------------- 1: language bench compares the runs both did
def test_language_bench_compares_only_the_runs_both_timings_did(capsys, monkeypatch):
    _no_kernel(monkeypatch)
    assert main(["language", "bench", "--sizes", "2", "--runs", "2", "--plain-runs", "5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["compared_runs"] == 2
    assert out["sizes"]["2"]["first_runs_identical"] is True, "the two shared runs are identical"
    assert main(["language", "bench", "--sizes", "2", "--runs", "4", "--plain-runs", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["compared_runs"] == 2 and out["sizes"]["2"]["first_runs_identical"] is True


# ---------------------------------------------------------------- 2, 3: language trace
@pytest.mark.parametrize("argv, option", [
    (["--size", "4", "--max-lines", "0"], "--max-lines"), (["--size", "4", "--max-lines", "-4"], "--max-lines"),
    (["--run", "-1"], "--run"), (["--run", "-3"], "--run"),
    (["--size", "1"], "--size"), (["--members", "1"], "--members"),
])
def test_language_trace_refuses(capsys, argv, option):
    assert f"argument {option}" in refusal(capsys, "language", "trace", *argv)


def test_language_trace_max_lines_shows_that_many_iterations(capsys):
    assert main(["language", "trace", "--size", "4", "--max-lines", "3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [ln for ln in lines[1:] if ln.split() and ln.split()[0].isdigit()]
    assert len(rows) == 3 and any("iterations not shown" in ln for ln in lines), lines


def test_language_trace_run_is_the_run_of_the_seeds_run_streams():
    """--run r takes run r's stream directly (a large --run does not make the r streams before it): the r-th child
    that SeedSequence.spawn gives, as run_generators always had it."""
    import numpy as np
    from learner_nodes.language import run_generator, run_generators
    spawned = [np.random.Generator(np.random.PCG64(c)) for c in np.random.SeedSequence(7, spawn_key=(3, 4)).spawn(5)]
    gens = run_generators(7, 3, 4, 5)
    for r in range(5):
        want = spawned[r].random(4).tolist()
        assert run_generator(7, 3, 4, r).random(4).tolist() == want and gens[r].random(4).tolist() == want, r


# ---------------------------------------------------------------- 4: language bench / sweep / table counts
@pytest.mark.parametrize("argv, option", [
    (["bench", "--runs", "0"], "--runs"), (["bench", "--plain-runs", "0"], "--plain-runs"),
    (["bench", "--members", "1"], "--members"),
    (["sweep", "--runs", "0"], "--runs"), (["sweep", "--members", "1"], "--members"),
    (["sweep", "--jobs", "-2"], "--jobs"),
    (["table", "--runs", "0"], "--runs"), (["table", "--members", "1"], "--members"),
    (["table", "--jobs", "0"], "--jobs"),
    (["adapt", "--runs", "0"], "--runs"), (["bootstrap", "--runs", "0"], "--runs"),
    (["compose", "--runs", "0"], "--runs"),
])
def test_language_counts_are_refused_by_argparse(capsys, argv, option):
    msg = refusal(capsys, "language", *argv)
    assert f"argument {option}" in msg, msg


def test_bench_language_refuses_like_language_bench(capsys):
    assert "argument --plain-runs" in refusal(capsys, "bench", "language", "--plain-runs", "0")


# ---------------------------------------------------------------- 5: language plot's input files
def _table(path):
    path.write_text(json.dumps({"command": "table", "config": {"cap": 100}, "sizes": {
        "2": {"iterations": [3, 5], "mean": 4.0, "not_converged": 0, "dialects": {"a": 2}, "distinct_dialects": 1}}}))
    return path


def test_language_plot_refuses_a_missing_file_naming_it(capsys, tmp_path):
    missing, out = tmp_path / "none.json", tmp_path / "plots"
    msg = refusal(capsys, "language", "plot", "--tables", str(missing), "--outdir", str(out))
    assert str(missing) in msg and "cannot read" in msg, msg
    assert not out.exists(), "nothing is written for a refused input"


def test_language_plot_refuses_a_file_that_is_not_json(capsys, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    msg = refusal(capsys, "language", "plot", "--tables", f"mine={bad}", "--outdir", str(tmp_path / "p"))
    assert str(bad) in msg and "not valid JSON" in msg, msg


def test_language_plot_refuses_a_table_given_as_trace_and_a_trace_as_table(capsys, tmp_path):
    table = _table(tmp_path / "table.json")
    out = tmp_path / "plots"
    msg = refusal(capsys, "language", "plot", "--tables", str(table), "--trace", str(table), "--outdir", str(out))
    assert "--trace" in msg and str(table) in msg and "language table" in msg, msg
    trace = tmp_path / "trace.json"
    trace.write_text(json.dumps({"command": "trace", "trace": []}))
    msg = refusal(capsys, "language", "plot", "--tables", str(trace), "--outdir", str(out))
    assert "--tables" in msg and str(trace) in msg and "language trace" in msg, msg
    assert not out.exists()


# ---------------------------------------------------------------- 6: seeds
@pytest.mark.parametrize("argv", [
    ["language", "trace", "--seed", "-1"],
    ["language", "table", "--seed", "-1"],
    ["language", "plot", "--tables", "x.json", "--seed", "-1"],
    ["bench", "sim", "--seed", "-1"],
    ["bench", "floor", "--seed", "-1"],
    ["run", "--seed", "-1"],
    ["demo", "--seed", "-1"],
    ["troupe", "--seed", "-1"],
    ["hosts", "up", "--seed", "-1"],
])
def test_a_negative_seed_is_refused(capsys, argv):
    assert "argument --seed: must be >= 0" in refusal(capsys, *argv)


# ---------------------------------------------------------------- 7: bench sim / floor
def test_bench_sim_refuses_a_missing_config_naming_it(capsys):
    msg = refusal(capsys, "bench", "sim", "--seconds", "0.5", "--config", "/nonexistent.json", "--no-floor")
    assert "--config" in msg and "/nonexistent.json" in msg, msg


def test_bench_floor_refuses_a_bad_puck_count_and_config(capsys, tmp_path):
    assert "argument --pucks" in refusal(capsys, "bench", "floor", "--seconds", "0.5", "--pucks", "0")
    cfg = tmp_path / "arena.json"
    cfg.write_text(json.dumps({"pucks": {"count": 0}}))
    msg = refusal(capsys, "bench", "floor", "--seconds", "0.5", "--config", str(cfg))
    assert str(cfg) in msg and "pucks.count" in msg, msg


@pytest.mark.parametrize("seconds", ["1e-12", "0.05", "0", "-1", "inf", "nan"])
def test_bench_sim_refuses_seconds_without_a_control_tick(capsys, seconds):
    assert "--seconds" in refusal(capsys, "bench", "sim", "--seconds", seconds)


def test_bench_sim_runs_one_control_tick(capsys):
    assert main(["bench", "sim", "--robots", "1", "--seconds", "0.1", "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ticks"] == 1 and out["vs_floor"] > 0


# ---------------------------------------------------------------- 8, 9: render and replay
@pytest.mark.parametrize("argv, option", [
    (["--fps", "1e-9"], "--fps"), (["--fps", "inf"], "--fps"), (["--fps", "0"], "--fps"), (["--fps", "5000"], "--fps"),
    (["--speedup", "inf"], "--speedup"), (["--speedup", "0"], "--speedup"), (["--speedup", "nan"], "--speedup"),
    (["--from=-inf"], "--from"), (["--to", "nan"], "--to"), (["--ring-life", "0"], "--ring-life"),
])
def test_render_refuses_rates_and_times_that_are_not_finite_and_bounded(capsys, tmp_path, argv, option):
    msg = refusal(capsys, "render", str(tmp_path / "no-bag"), "-o", str(tmp_path / "x.gif"), *argv)
    assert f"argument {option}" in msg, msg


def test_render_counts_the_frames_before_listing_them(capsys, tmp_path, monkeypatch):
    from bag_helpers import moving_robots, snapshot, write_world_bag
    from socbots_tools import render as R
    bag = tmp_path / "hour"
    write_world_bag(bag, [snapshot(0.0, moving_robots(0)), snapshot(3600.0, moving_robots(1))])
    monkeypatch.setattr(R, "frame_times", lambda *a: pytest.fail("3.6e9 frame times listed before being counted"))
    msg = refusal(capsys, "render", str(bag), "-o", str(tmp_path / "x.gif"), "--speedup", "0.001", "--fps", "1000")
    assert "--max-frames" in msg and "3600000001 frames" in msg, msg
    assert R.frame_count(0.0, 3600.0, 0.001, 1000) == 3600000001 and R.frame_count(2.0, 1.0, 1.0) == 0


@pytest.mark.parametrize("argv, option", [
    (["--rate", "inf", "--json"], "--rate"), (["--rate", "nan"], "--rate"), (["--rate", "0"], "--rate"),
    (["--from", "inf"], "--from"), (["--delay", "-1"], "--delay"),
])
def test_replay_refuses_a_rate_or_time_that_is_not_finite(capsys, tmp_path, argv, option):
    msg = refusal(capsys, "replay", str(tmp_path / "no-bag"), *argv)
    assert f"argument {option}" in msg, msg


@pytest.mark.parametrize("argv, option", [
    (["--duration", "inf"], "--duration"), (["--duration", "0"], "--duration"), (["--poll", "0"], "--poll"),
])
def test_record_refuses_durations_that_are_not_finite_and_positive(capsys, tmp_path, argv, option):
    msg = refusal(capsys, "record", "--all", "-o", str(tmp_path / "bag"), *argv)
    assert f"argument {option}" in msg, msg


# ---------------------------------------------------------------- 10: echo --json and its shortening flags
def test_echo_json_message_is_shortened_as_the_yaml_is():
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from std_msgs.msg import String
    from socbots_tools.graph_tools import field_type, json_message
    p = PoseWithCovarianceStamped()
    kind = "geometry_msgs/msg/PoseWithCovarianceStamped"
    whole = json_message(p, kind)
    assert len(whole["pose"]["covariance"]) == 36 and whole["header"]["frame_id"] == "", "no flag: the whole message"
    assert json.loads(json.dumps(json_message(p, kind, cut=2)))["pose"]["covariance"] == [0.0, 0.0, "..."]
    short = json.loads(json.dumps(json_message(p, kind, no_arr=True, no_str=True)))
    assert short["pose"]["covariance"] == "<array type: double[36]>"
    assert short["header"]["frame_id"] == "<string length: <0>>"
    cov = field_type(p, "pose.covariance")
    assert json_message(p.pose.covariance, kind, no_arr=True, field_type=cov) == "<array type: double[36]>"
    assert json_message(p.pose.covariance, kind, cut=1, field_type=cov) == [0.0, "..."]
    s = String(data=json.dumps({"name": "x" * 10, "values": list(range(10))}))
    assert json_message(s, "std_msgs/msg/String") == {"data": {"name": "x" * 10, "values": list(range(10))}}
    assert json_message(s, "std_msgs/msg/String", cut=3) == {"data": {"name": "xxx...", "values": [0, 1, 2, "..."]}}
    assert dict(json_message(s, "std_msgs/msg/String", no_str=True)) == {"data": f"<string length: <{len(s.data)}>>"}
    assert dict(json_message(String(data="y" * 9), "std_msgs/msg/String", cut=4)) == {"data": "yyyy..."}


@pytest.mark.parametrize("argv, option", [(["-l", "-1"], "--truncate-length/-l"), (["--count", "-2"], "--count")])
def test_echo_refuses_negative_lengths_and_counts(capsys, argv, option):
    assert f"argument {option}" in refusal(capsys, "echo", "/clock", *argv)


# ---------------------------------------------------------------- 11: run / demo / troupe / hosts
@pytest.mark.parametrize("argv, option", [
    (["run", "--minutes", "0"], "--minutes"), (["run", "--minutes", "-1"], "--minutes"),
    (["demo", "--minutes", "inf"], "--minutes"), (["run", "--timeout", "-1"], "--timeout"),
    (["troupe", "--timeout", "-5"], "--timeout"), (["troupe", "--max-iterations", "0"], "--max-iterations"),
    (["hosts", "up", "--only", "abc"], "--only"), (["hosts", "up", "--only", "-1"], "--only"),
    (["hosts", "up", "-n", "0"], "-n/--hosts"), (["hosts", "impair", "-1"], "host"),
    (["hosts", "up", "--delay-ms", "nan"], "--delay-ms"), (["hosts", "impair", "1", "--loss", "101"], "--loss"),
])
def test_graph_commands_refuse_at_argument_parsing(capsys, argv, option):
    msg = refusal(capsys, *argv)
    assert f"argument {option}" in msg, msg


def test_hosts_up_refuses_only_indices_beyond_the_hosts_before_building_any(capsys, monkeypatch):
    from socbots_tools import hosts as H
    monkeypatch.setattr(H, "up", lambda *a, **kw: pytest.fail("hosts were built"))
    msg = refusal(capsys, "hosts", "up", "-n", "2", "--only", "1,5")
    assert "--only 1,5" in msg and "0..1" in msg, msg


def test_run_parser_takes_good_values():
    from socbots_tools.cli import build_parser
    a = build_parser().parse_args(["run", "--minutes", "0.5", "--timeout", "0", "--seed", "3"])
    assert (a.minutes, a.timeout, a.seed) == (0.5, 0.0, 3)
    a = build_parser().parse_args(["hosts", "up", "--only", "1,2"])
    assert a.only == [1, 2] and build_parser().parse_args(["hosts", "up"]).only is None
