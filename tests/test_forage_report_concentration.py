"""The report's lock-in table: per condition, the median share of a robot's choices its most-chosen behaviour took,
and how often that behaviour is also its greedy choice at the end."""
from learner_nodes.social import BEHAVIOURS, CONDITIONS
from socbots_tools.forage_report import _concentration, _concentration_lines


def _robot(row_c0, greedy_c0):
    counts = [[0] * len(BEHAVIOURS) for _ in CONDITIONS]
    counts[0] = row_c0
    return {"counts": counts, "greedy": {CONDITIONS[0]: greedy_c0}}


def test_the_concentration_is_the_median_top_share_and_counts_a_top_that_is_the_greedy_choice():
    robots = [_robot([1, 1, 2, 6], "store"),      # top store 60 %, greedy store
              _robot([8, 1, 1, 0], "proceed"),    # top yield 80 %, greedy proceed: not counted
              _robot([3, 3, 0, 0], "yield"),      # a tie for most chosen (50 %): not counted
              _robot([0, 0, 0, 0], "yield")]      # never chose under it: left out
    assert _concentration(robots, CONDITIONS[0]) == "60% (1/3)"
    assert _concentration(robots, CONDITIONS[1]) == "-", "a condition no robot chose under shows '-'"


def test_the_table_has_one_row_per_function_and_leaves_out_results_without_choice_counts():
    learn = {"A_d": {"trials": [{"robots": {"1": _robot([0, 0, 9, 1], "broadcast")}}]},
             "A_dov": {"trials": [{"robots": {"1": {"matrix": [[0.0] * 4] * 6}}}]}}  # a graph state: no counts
    lines = _concentration_lines(learn)
    rows = [ln for ln in lines if ln.startswith("| A_")]
    assert rows == ["| A_d | 90% (1/1) | " + " | ".join(["-"] * (len(CONDITIONS) - 1)) + " |"], lines
    assert _concentration_lines({"A_dov": learn["A_dov"]}) == [], "no robot with choice counts: no table"
