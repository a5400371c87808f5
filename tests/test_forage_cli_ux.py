"""`socbots forage ...` says what it does: its help matches its behaviour, its messages read right, its report
states only what it measured."""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from socbots_tools.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "results" / "forage"


def _subparser(*names: str):
    p = build_parser()
    for name in names:
        sub = next(a for a in p._actions if a.__class__.__name__ == "_SubParsersAction")
        p = sub.choices[name]
    return p


def _help_of(parser, option: str) -> str:
    return next(a.help for a in parser._actions if option in a.option_strings)


class _Stop(Exception):
    pass


#: the smallest run of each forage command that keeps trials
SMALL = {
    "control": ["--seeds", "1", "--minutes", "0.05"],
    "learn": ["--trials", "1", "--minutes", "0.05"],
    "ablate": ["--seeds", "1", "--minutes", "0.05", "--conditions", "finding_food"],
    "signals": ["--trials", "1", "--minutes", "0.05"],
    "encounters": ["--trials", "1", "--minutes", "0.05"],
    "crossings": ["--angles", "90", "--offsets", "0", "--seeds", "2"],
    "sweep": ["--grid", "region", "--trials", "1", "--minutes", "0.05", "--functions", "A_dov"],
}


@pytest.mark.parametrize("command", sorted(SMALL))
def test_each_commands_cache_help_states_the_cache_it_uses_without_cache(command, tmp_path, monkeypatch):
    """The --cache help of each command names the default the command really takes when --cache is not given."""
    import socbots_tools.executor as executor
    used = []

    def run_jobs(fn, items, keys, executor=None, cache_dir=None, **kw):
        used.append(cache_dir)
        raise _Stop

    monkeypatch.setattr(executor, "run_jobs", run_jobs)
    out = tmp_path / "out"
    with pytest.raises(_Stop):
        main(["forage", command, *SMALL[command], "--workers", "1", "--quiet", "--out", str(out)])
    text = _help_of(_subparser("forage", command), "--cache")
    if used[0] is None:
        assert "(default: none" in text and "<out>/trials" not in text, f"{command} keeps no trials; help: {text}"
    else:
        assert used[0] == str(out / "trials"), used
        assert "(default: <out>/trials" in text, f"{command} keeps its trials in <out>/trials; help: {text}"


def test_report_offers_no_seed_or_other_option_it_does_not_use(capsys):
    report = _subparser("forage", "report")
    assert {o for a in report._actions for o in a.option_strings} == {"-h", "--help", "--out", "--json"}
    with pytest.raises(SystemExit) as exc:
        main(["forage", "report", "--seed", "1"])
    assert exc.value.code == 2 and "unrecognized arguments: --seed" in capsys.readouterr().err


@pytest.mark.parametrize("argv, says", [
    (["--ros", "--preset", "stop7"], "forage learn --ros: --preset applies to headless trials only"),
    (["--ros", "--preset", "stop7", "--checkpoints", "x"],
     "forage learn --ros: --preset, --checkpoints apply to headless trials only"),
    (["--hosts", "3"], "forage learn: --hosts applies to the node graph (--ros)"),
])
def test_learn_refusals_naming_one_option_or_several_read_right(argv, says, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["forage", "learn", *argv, "--quiet", "--out", str(tmp_path / "out")])
    assert exc.value.code.startswith(says), exc.value.code


@pytest.mark.parametrize("item, says", [
    ("forage.nope=1", "forage.nope is not a forage parameter (ForagingParams); none has a similar name"),
    ("forage.sigma_interfer=0.5", "forage.sigma_interfer is not a forage parameter (ForagingParams); did you mean "
                                  "forage.sigma_interfere"),
    ("learner.stabilty_window_s=60", "learner.stabilty_window_s is not a learner parameter (SocialLearnerParams); "
                                     "did you mean learner.stability_window_s?"),
])
def test_an_unknown_set_name_is_refused_with_its_section_and_the_closest_valid_names(item, says, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["forage", "learn", "--set", item, "--quiet", "--out", str(tmp_path / "out")])
    assert says in exc.value.code and "\n" not in exc.value.code, exc.value.code
    assert not (tmp_path / "out").exists()


def test_learn_warns_once_on_stderr_and_still_runs_when_a_trial_is_not_longer_than_the_stability_window(capsys):
    assert main(["forage", "learn", "--trials", "1", "--minutes", "0.05", "--workers", "1", "--out", "", "--json",
                 "--quiet"]) == 0
    captured = capsys.readouterr()
    warnings = [ln for ln in captured.err.splitlines() if "warning" in ln]
    assert len(warnings) == 1 and "stability_window_s = 120 s" in warnings[0] and "--minutes 0.05" in warnings[0], \
        captured.err
    assert json.loads(captured.out)["trials_n"] == 1, "the run did not go on after the warning"
    # a window shorter than the trial: no warning
    assert main(["forage", "learn", "--trials", "1", "--minutes", "0.05", "--workers", "1", "--out", "", "--json",
                 "--quiet", "--set", "learner.stability_window_s=1"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_learn_ros_warns_on_a_short_trial_unless_the_ros_arguments_shorten_the_window(tmp_path, monkeypatch, capsys):
    from socbots_tools import forage_graph
    monkeypatch.setattr(forage_graph, "run", lambda args: 0)
    assert main(["forage", "learn", "--ros", "--minutes", "1", "--out", "", "--quiet"]) == 0
    assert "stability_window_s = 120 s" in capsys.readouterr().err
    assert main(["forage", "learn", "--ros", "--minutes", "1", "--out", "", "--quiet",
                 "--ros-args", "-p", "stability_window_s:=30"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_learn_ros_puts_each_trials_folder_under_out_and_else_under_runs(tmp_path, monkeypatch):
    from socbots_tools import forage_graph
    seen = []
    monkeypatch.setattr(forage_graph, "run", lambda args: seen.append(forage_graph.trials_dir(args)) or 0)
    out = tmp_path / "out"
    assert main(["forage", "learn", "--ros", "--minutes", "3", "--out", str(out), "--quiet"]) == 0
    assert seen[-1] == str(out / "ros_trials"), seen
    monkeypatch.chdir(tmp_path)  # without --out: a new folder under runs/, as before
    for no_out in ([], ["--out", ""]):
        assert main(["forage", "learn", "--ros", "--minutes", "3", "--quiet", *no_out]) == 0
        assert re.fullmatch(r"runs/forage-ros-\d{8}-\d{6}-\d+", seen[-1]), seen
    # the --help of learn says where they go
    lr = _subparser("forage", "learn")
    assert "<out>/ros_trials/" in _help_of(lr, "--ros") and "<out>/ros_trials/" in lr.description


def test_learn_ros_run_again_into_the_same_out_starts_each_trial_from_an_empty_folder(tmp_path, monkeypatch):
    """A trial folder left by an earlier run holds its learners' checkpoints, which the robots would resume from:
    the trial would report learning it did not do."""
    from socbots_tools import run_cli
    out = tmp_path / "out"
    stale = out / "ros_trials" / "A_dov_seed0" / "learner_1.json"
    stale.parent.mkdir(parents=True)
    stale.write_text("{}")
    seen = []

    def graph_trial(cfg, quiet=False):
        folder = Path(cfg.graph.output)
        seen.append(sorted(p.name for p in folder.iterdir()) if folder.exists() else [])
        return {"ok": False, "state": "failed:sim", "output": str(folder)}, None
    monkeypatch.setattr(run_cli, "graph_trial", graph_trial)
    assert main(["forage", "learn", "--ros", "--trials", "1", "--minutes", "3", "--out", str(out), "--quiet"]) == 1
    assert seen == [[]], f"the trial started in a folder holding {seen}"


def test_learn_ros_writes_the_report_and_figures_from_its_graph_result(tmp_path, monkeypatch):
    """The report of `learn --ros` is the headless one, built from learn_ros_<fn>.json (here the committed graph
    result), leaving out only the counts the graph does not record."""
    from socbots_tools import forage_graph
    src = COMMITTED / "ros" / "learn_ros_A_dov.json"

    def run(args):
        Path(args.out).mkdir(parents=True, exist_ok=True)
        shutil.copy(src, Path(args.out) / src.name)
        return 0

    monkeypatch.setattr(forage_graph, "run", run)
    out = tmp_path / "out"
    assert main(["forage", "learn", "--ros", "--out", str(out), "--quiet"]) == 0
    report = (out / "report.md").read_text()
    assert "Generated by `socbots forage learn --ros`" in report
    assert "## Learning experiment (Fig. 4), over the ROS graph" in report and "| A_dov | 4 | 30 |" in report
    assert "(4 trials x 4 robots)" in report and "**A_dov**: finding_food ->" in report, report
    assert "condition onsets, signals delivered" not in report  # not recorded over the graph
    assert (out / "learning_curves.png").stat().st_size > 0 and (out / "rule_learned_times.png").stat().st_size > 0


def test_a_one_minute_learn_report_counts_its_trials_and_leaves_10_and_20_min_unmeasured(tmp_path):
    out = tmp_path / "out"
    assert main(["forage", "learn", "--trials", "1", "--minutes", "1", "--workers", "1", "--out", str(out),
                 "--quiet"]) == 0
    report = (out / "report.md").read_text()
    assert "Generated by `socbots forage learn` from the JSON files" in report, report[:300]
    assert "Fraction of robot-trials (1 trial x 4 robots)" in report and "10 trials" not in report
    row = next(ln for ln in report.splitlines() if ln.startswith("| A_dov | 1 | 1 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[5:7] == ["-", "-"], f"10 and 20 min of a 1-minute trial must show '-': {row}"
    assert main(["forage", "report", "--out", str(out)]) == 0
    assert "Generated by `socbots forage report` from the JSON files" in (out / "report.md").read_text()


def test_report_rebuilds_the_committed_forage_report_unchanged_from_its_json(tmp_path):
    copy = tmp_path / "forage"
    shutil.copytree(COMMITTED, copy)  # (the report names a crossings.png it finds)
    assert main(["forage", "report", "--out", str(copy)]) == 0
    assert (copy / "report.md").read_text() == (COMMITTED / "report.md").read_text()
