"""Every measured world under every magnitude at once: the report counts each world once (its forage and arena
settings and its trials; a row that changes only learner values is its base's world, and a sweep's default row is
signals.json's), histograms the exact search's most conditions at once, and draws premise_worlds.png."""
import copy
import json
from pathlib import Path

from socbots_tools.forage_report import _premise_worlds, _premise_worlds_section

COMMITTED = Path(__file__).resolve().parents[1] / "results" / "forage"


def _row(variant: str, settings: dict, most: int, never: list[str]) -> dict:
    return {"variant": variant, "set": settings, "preset": "default",
            "magnitudes": {"A_dov": {"most_at_once": most, "conditions": [], "never_first": never}}}


def _tree(tmp_path: Path, rows: list[dict]) -> str:
    sg = json.loads((COMMITTED / "signals.json").read_text())
    (tmp_path / "signals.json").write_text(json.dumps(sg))
    (tmp_path / "sweep_premise_x").mkdir()
    sweep = {"measure": "signals", "trials": sg["trials"], "minutes": sg["minutes"], "seed": sg["seeds"][0],
             "rows": rows}
    (tmp_path / "sweep_premise_x" / "sweep.json").write_text(json.dumps(sweep))
    return str(tmp_path)


def test_a_world_counts_once_whatever_learner_values_its_rows_change_and_unreadable_rows_are_left_out(tmp_path):
    sg = json.loads((COMMITTED / "signals.json").read_text())
    default = len(sg["magnitudes"]["functions"]["A_dov"]["exact"]["largest_joint"]["conditions"])
    out = _tree(tmp_path, [
        _row("default", {}, default, []),                                 # signals.json's world
        _row("m half (5)", {"learner.m": 5}, default, []),                # the same world
        _row("pucks 48", {"config.pucks.count": 48}, 5, ["finding_food"]),
        _row("pucks 48 + v 20", {"config.pucks.count": 48, "learner.v": 20}, 5, ["finding_food"]),  # the same
        _row("yield_min_s 1", {"forage.yield_min_s": 1.0}, 4, ["finding_food", "too_near_moving"]),
        {"variant": "no search", "set": {"forage.vicarious_target": "peer"}, "preset": "default"},  # left out
        _row("an older grid's", {"forage.no_such_parameter": 1}, 6, []),    # not read by this code: left out
    ])
    worlds = _premise_worlds(out)
    assert [w["group"] for w in worlds] == ["default", "sweep_premise_x", "sweep_premise_x"], worlds
    assert sorted(w["most_at_once"] for w in worlds) == sorted([default, 5, 4])


def test_the_section_histograms_the_worlds_and_draws_its_figure(tmp_path):
    out = _tree(tmp_path, [_row("pucks 48", {"config.pucks.count": 48}, 5, ["finding_food"]),
                           _row("yield_min_s 1", {"forage.yield_min_s": 1.0}, 5, ["finding_food", "too_near_moving"])])
    figs, summary = [], {}
    lines = _premise_worlds_section(out, figs, summary)
    png = tmp_path / "premise_worlds.png"
    assert figs == ["premise_worlds.png"] and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", (figs, png.exists())
    pw = summary["premise_worlds"]
    assert pw["worlds"] == 3 and pw["most_at_once"][5] == 2 and sum(pw["most_at_once"]) == 3, pw
    assert pw["never_first"]["finding_food"] >= 2 and pw["never_first"]["too_near_moving"] >= 1, pw
    assert any("3 distinct worlds" in ln and "5 in 2" in ln and "premise_worlds.png" in ln for ln in lines), lines


def test_a_world_measured_once_draws_no_section(tmp_path):
    sg = copy.deepcopy(json.loads((COMMITTED / "signals.json").read_text()))
    (tmp_path / "signals.json").write_text(json.dumps(sg))
    figs = []
    assert _premise_worlds_section(str(tmp_path), figs, {}) == [] and figs == []
