"""`socbots forage ...` refuses, in one line and before any trial runs, what it could not do or would ignore."""
from __future__ import annotations

import json

import pytest

from socbots_tools.cli import main


def _refused(argv: list[str], tmp_path) -> str:
    """The one-line message a forage command exits with; no output folder may have been made."""
    with pytest.raises(SystemExit) as exc:
        main(["forage", *argv] + ([] if argv[0] == "report" else ["--quiet"])
             + ([] if "--out" in argv else ["--out", str(tmp_path / "out")]))
    assert isinstance(exc.value.code, str), f"exit code {exc.value.code!r}, not a message"
    assert "\n" not in exc.value.code, exc.value.code
    assert not (tmp_path / "out").exists(), "a trial ran (or its folder was made) before the refusal"
    return exc.value.code


@pytest.mark.parametrize("argv, says", [
    # values the parameters or the arena do not take (a worker's traceback before)
    (["signals", "--set", "config.arena.width=3.0"], "invalid arena config at 'pucks.cluster_center'"),
    (["encounters", "--set", "forage.sigma_interfere=2.0"], "sigma_interfere < sigma_observe"),
    (["ablate", "--config", "/nonexistent/arena.json"], "cannot read arena config"),
    (["learn", "--set", "learner.p_best=-1"], "selection probabilities"),
    (["learn", "--reinforcement", "all", "--set", "learner.gamma=0.1"], "A_d uses D only"),
    (["learn", "--set", "learner.reinforcement=A_d"], "learner.reinforcement comes from --reinforcement"),
    # values of the wrong type or sign (accepted silently before)
    (["learn", "--set", "forage.bump_regress=maybe"], "forage.bump_regress=\"maybe\": expected bool"),
    (["learn", "--set", "forage.info_credit=2"], "forage.info_credit=2: expected bool"),
    (["learn", "--set", "learner.m=2.5"], "learner.m=2.5: expected int"),
    (["learn", "--set", "forage.credit_window_s=-1"], "forage.credit_window_s=-1: a duration or distance"),
    # values the command would ignore while its JSON named them as used
    (["signals", "--set", "learner.p_best=0.5", "--set", "learner.p_random=0.5"],
     "learner.p_best, learner.p_random would be ignored: the command chooses every behaviour at random"),
    (["control", "--set", "learner.m=7"], "learner.m would be ignored: the command runs no learner"),
    (["encounters", "--set", "learner.m=3"], "learner.m would be ignored: the command chooses at random"),
    (["ablate", "--set", "learner.alpha=0.8"], "learner.alpha would be ignored: the command runs no learner"),
    (["learn", "--hosts", "3", "--loss", "10"], "--hosts, --loss apply to the node graph (--ros)"),
    (["learn", "--ros", "--preset", "stop7"], "--preset applies to headless trials only"),
    (["learn", "--ros", "--checkpoints", "x"], "--checkpoints applies to headless trials only"),
    (["sweep", "--grid", "region", "--functions", "A_x"], "unknown function(s) ['A_x']"),
    # crossings: fixed rules, no learner, the pucks lined up out of the way, paths inside the arena
    (["crossings", "--set", "learner.m=5"], "learner.m would be ignored: the command runs fixed rules, no learner"),
    (["crossings", "--pucks", "4"], "--pucks would be ignored"),
    (["crossings", "--set", "config.pucks.count=4"], "config.pucks values would be ignored"),
    (["crossings", "--leg", "2.5"], "too near the walls"),
    (["sweep", "--grid", "hardware", "--measure", "crossings", "--functions", "A_d"],
     "--functions and --minutes would be ignored"),
    (["sweep", "--grid", "hardware", "--measure", "crossings", "--trials", "1"], "must be at least 2"),
])
def test_forage_commands_refuse_before_any_trial(argv, says, tmp_path):
    msg = _refused(argv, tmp_path)
    assert says in msg, msg


def test_an_output_or_cache_folder_that_is_a_file_is_refused_before_the_trials(tmp_path):
    f = tmp_path / "results.json"
    f.write_text("{}")
    assert "--out " + str(f) + ": is a file, not a folder" in _refused(["control", "--out", str(f)], tmp_path)
    assert f"{f} is a file, not a folder" in _refused(["learn", "--out", str(f / "sub")], tmp_path)
    assert "--cache" in _refused(["signals", "--cache", str(f)], tmp_path)


def test_a_folder_that_cannot_be_made_is_refused_before_the_trials_even_for_root(tmp_path):
    """/proc takes no new folders, though os.access says root may write there."""
    assert "--out /proc/socbots-x: nothing can be made in /proc" in _refused(["learn", "--out", "/proc/socbots-x"],
                                                                             tmp_path)
    assert "--cache /proc/socbots-x: nothing can be made in /proc" in _refused(
        ["ablate", "--cache", "/proc/socbots-x"], tmp_path)


@pytest.mark.parametrize("argv, says", [
    (["signals", "--seed", "-5"], "argument --seed: must be >= 0, got -5"),
    (["learn", "--trials", "0"], "argument --trials: must be >= 1, got 0"),
    (["control", "--seeds", "0"], "argument --seeds: must be >= 1, got 0"),
    (["control", "--stop-fraction", "1.5"], "argument --stop-fraction: must be in [0, 1], got 1.5"),
    (["ablate", "--minutes", "0"], "argument --minutes: must be > 0, got 0"),
    (["learn", "--workers", "0"], "argument --workers: must be >= 1, got 0"),
    (["learn", "--loss", "120"], "argument --loss: must be in [0, 100], got 120"),
    # crossings: distinct angles in (0, 180]; two seeds for a cell's SE; a leg that starts outside the goal radius
    (["crossings", "--angles", "0"], "argument --angles: must be in (0, 180], got 0"),
    (["crossings", "--angles", "181"], "argument --angles: must be in (0, 180], got 181"),
    (["crossings", "--angles", "90,90"], "argument --angles: a value is listed twice in '90,90'"),
    (["crossings", "--angles", ""], "argument --angles: expected comma-separated numbers, got ''"),
    (["crossings", "--angles", "a"], "argument --angles: expected a number, got 'a'"),
    (["crossings", "--seeds", "1"], "argument --seeds: must be >= 2, got 1"),
    (["crossings", "--leg", "0.3"], "argument --leg: must be >= 0.5, got 0.3"),
])
def test_a_bad_count_or_range_is_refused_by_the_argument_parser(argv, says, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["forage", *argv, "--out", ""])
    assert exc.value.code == 2
    assert says in capsys.readouterr().err


def test_report_refuses_a_missing_folder_and_names_a_results_file_that_is_not_json(tmp_path):
    assert "is not a folder of forage results" in _refused(["report", "--out", str(tmp_path / "none")], tmp_path)
    (tmp_path / "control.json").write_text("{not json")
    msg = _refused(["report", "--out", str(tmp_path)], tmp_path)
    assert msg.startswith("forage report: ") and "control.json is not JSON" in msg, msg


def test_ablate_json_has_no_nan_with_one_seed(tmp_path, capsys):
    assert main(["forage", "ablate", "--seeds", "1", "--minutes", "0.05", "--conditions", "finding_food",
                 "--workers", "1", "--out", "", "--json", "--quiet"]) == 0
    out = capsys.readouterr().out
    res = json.loads(out, parse_constant=lambda c: pytest.fail(f"--json printed {c}, which JSON does not have"))
    alt = next(iter(res["rules"]["finding_food"]["alternatives"].values()))
    assert alt["paired_se"] is None and alt["beats"] is False
