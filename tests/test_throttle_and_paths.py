"""The shared pieces behind the refusals: a per-cause warning throttle, and the checks that a folder or a file can
be made where the user asked."""
import os

from msgs_json.paths import file_problem, folder_problem
from msgs_json.throttle import PerCause


def test_a_throttle_passes_each_cause_at_once_then_once_per_period():
    now = [0.0]
    gate = PerCause(1.0, steady=lambda: now[0])
    assert gate.ready("a") and gate.ready("b"), "the first of each cause passes"
    now[0] = 0.5
    assert not gate.ready("a") and not gate.ready("b"), "held back within the period"
    now[0] = 1.0
    assert gate.ready("a") and not gate.ready("a"), "passes again once the period is over, then holds"


def test_a_file_under_a_file_or_onto_a_folder_is_a_problem_and_missing_folders_are_not(tmp_path):
    (tmp_path / "afile").write_text("x")
    assert file_problem("") is None
    assert file_problem(str(tmp_path / "new" / "deeper" / "s.json")) is None
    said = file_problem(str(tmp_path / "afile" / "s.json"))
    assert said and "is a file, not a folder" in said and str(tmp_path / "afile") in said, said
    assert "is a folder, not a file" in file_problem(str(tmp_path))
    assert folder_problem(str(tmp_path / "afile")) == "is a file, not a folder"
    assert os.listdir(tmp_path) == ["afile"], "the checks left something behind"
