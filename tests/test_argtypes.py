"""One-line refusals of bad command-line values (socbots_tools.argtypes)."""
import argparse

import pytest

from socbots_tools.argtypes import COUNT, POSITIVE, SEED, integer, number


def _parser():
    p = argparse.ArgumentParser(prog="x")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--trials", type=COUNT, default=1)
    p.add_argument("--fps", type=POSITIVE, default=1.0)
    p.add_argument("--p", type=number(0.0, 1.0), default=0.5)
    p.add_argument("--port", type=integer(1, 65535), default=80)
    return p


@pytest.mark.parametrize("argv, says", [
    (["--seed", "-5"], "argument --seed: must be >= 0, got -5"),
    (["--seed", "1.5"], "argument --seed: expected an integer, got '1.5'"),
    (["--trials", "0"], "argument --trials: must be >= 1, got 0"),
    (["--fps", "0"], "argument --fps: must be > 0, got 0"),
    (["--fps", "inf"], "argument --fps: must be a finite number, got 'inf'"),
    (["--fps", "nan"], "argument --fps: must be a finite number, got 'nan'"),
    (["--p", "1.5"], "argument --p: must be in [0, 1], got 1.5"),
    (["--port", "70000"], "argument --port: must be in [1, 65535], got 70000"),
])
def test_a_bad_value_is_refused_in_one_line_naming_the_option(argv, says, capsys):
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(argv)
    assert exc.value.code == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("x: error")]
    assert err == [f"x: error: {says}"], err


def test_good_values_pass_with_their_types():
    a = _parser().parse_args(["--seed", "0", "--trials", "3", "--fps", "1e-3", "--p", "1", "--port", "1"])
    assert (a.seed, a.trials, a.fps, a.p, a.port) == (0, 3, 1e-3, 1.0, 1)
    assert type(a.seed) is int and type(a.p) is float


@pytest.mark.parametrize("argv", [["sim", "--seed", "-2"], ["robot", "--id", "1", "--seed", "-1"],
                                  ["instructor", "--seed", "-1"]])
def test_every_process_refuses_a_negative_master_seed_at_its_argument_parser(argv, capsys):
    """numpy's SeedSequence takes no negative seed; a process refuses one before it starts, in one line."""
    from socbots_tools.cli import build_parser
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(argv)
    assert exc.value.code == 2
    assert "argument --seed: must be >= 0" in capsys.readouterr().err


@pytest.mark.parametrize("argv, says", [
    (["render", "x.mcap", "-o", "x.gif", "--width", "0"], "argument --width: must be in [16, 8192], got 0"),
    (["render", "x.mcap", "-o", "x.gif", "--max-frames", "-1"], "argument --max-frames: must be >= 1, got -1"),
    (["topics", "--window", "0"], "argument --window: must be > 0, got 0"),
    (["echo", "/clock", "--timeout", "-1"], "argument --timeout: must be > 0, got -1"),
])
def test_range_checked_options_of_render_topics_and_echo(argv, says, capsys):
    from socbots_tools.cli import build_parser
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(argv)
    assert exc.value.code == 2 and says in capsys.readouterr().err


@pytest.mark.parametrize("argv, says", [
    (["record", "--topics", "/clock", "--exclude", "rosout", "--output", "{tmp}/bag"],
     "--exclude leaves topics out of --all"),
    (["language", "table", "--sizes", "2", "--runs", "1", "--inputs", "bag", "--unbiased"],
     "--unbiased is --inputs unbiased; it contradicts --inputs bag"),
    (["bench", "sim", "--ros", "--robots", "4", "--no-floor", "--seconds", "1"], "--no-floor apply to the headless"),
    (["bench", "sim", "--ros", "--robots", "4", "--plot", "{tmp}/x.png", "--seconds", "1"],
     "--plot draws the real-time factor per robot count"),
])
def test_contradicting_or_ignored_options_are_refused_before_anything_runs(argv, says, tmp_path, capsys):
    from socbots_tools.cli import main
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc, msg = exc.code, exc.code if isinstance(exc.code, str) else capsys.readouterr().err
    else:
        msg = capsys.readouterr().err
    assert rc not in (0, None), f"{argv} ran (exit {rc})"
    assert says in msg, msg
    assert not list(tmp_path.iterdir()), "something was written before the refusal"
