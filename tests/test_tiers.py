"""The test tiers hold (conftest.py), and the code passes its linter."""
import subprocess
import sys

import pytest

from graph import REPO


def test_a_test_that_does_not_ask_for_spawns_cannot_start_a_process():
    with pytest.raises(AssertionError, match="does not ask for the `spawns`"):
        subprocess.run([sys.executable, "-c", "pass"], check=False)


def test_tests_that_start_processes_are_in_the_graph_tier_and_the_others_are_not(request):
    marked = {item.nodeid.split("[")[0] for item in request.session.items if item.get_closest_marker("graph")}
    for nodeid in ("tests/test_forage_graph.py::test_four_learning_robots_forage_in_lockstep",
                   "tests/test_colcon_workspace.py::test_every_executable_is_where_ros2_run_looks",
                   "tests/test_tiers.py::test_the_code_passes_ruff"):
        if any(i.nodeid.startswith(nodeid) for i in request.session.items):  # collected in this session
            assert nodeid in marked, f"{nodeid} starts processes but is not marked graph"
    assert request.node.nodeid not in marked
    assert "tests/test_layering.py::test_every_package_imports_only_what_the_layering_allows" not in marked


def test_the_code_passes_ruff(spawns):
    ruff = [sys.executable, "-m", "ruff", "check", "--no-cache", str(REPO)]
    out = subprocess.run(ruff, capture_output=True, text=True, cwd=str(REPO), timeout=120)
    assert out.returncode == 0, f"ruff check (configured in pyproject.toml) found problems:\n{out.stdout[-4000:]}"
