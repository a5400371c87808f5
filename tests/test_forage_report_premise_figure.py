"""The learning premise as a picture: the report draws learning_premise.png from signals.json (one panel per
condition) and lists it, also when a short run left a cell unchosen (no total, no SE)."""
import copy
import json
from pathlib import Path

from socbots_tools.forage_report import _signals_section

SIGNALS = Path(__file__).resolve().parents[1] / "results" / "forage" / "signals.json"


def test_the_report_draws_the_learning_premise_figure_and_names_it(tmp_path):
    sg = json.loads(SIGNALS.read_text())
    (tmp_path / "signals.json").write_text(json.dumps(sg))
    figs, summary = [], {}
    lines = _signals_section(str(tmp_path), figs, summary)
    png = tmp_path / "learning_premise.png"
    assert figs == ["learning_premise.png"] and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", (figs, png.exists())
    assert any("learning_premise.png" in ln for ln in lines), "the section's text does not point to the figure"
    assert summary["signals"]["desired_best_in"] == sg["desired_best_in"]


def test_the_learning_premise_figure_draws_a_cell_that_was_never_chosen(tmp_path):
    sg = copy.deepcopy(json.loads(SIGNALS.read_text()))
    cell = sg["conditions"]["finding_food"]["behaviours"]["yield"]
    cell.update(n=0, direct=None, observational=None, vicarious=None, total=None, total_se=None)
    (tmp_path / "signals.json").write_text(json.dumps(sg))
    figs = []
    _signals_section(str(tmp_path), figs, {})
    assert (tmp_path / "learning_premise.png").stat().st_size > 0
