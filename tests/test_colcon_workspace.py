"""ros2_ws/ builds with colcon, and `ros2 run` would find every executable where it looks."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from graph import REPO, Proc
from msgs_json.rosenv import child_env

EXECUTABLES = {
    "sim_bridge": ["sim"],
    "robot_nodes": ["robot", "instructor"],
    "socbots_tools": ["socbots"],
}


@pytest.fixture(scope="module")
def workspace(spawns, tmp_path_factory):
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        pytest.fail("colcon is not installed in the venv (colcon-common-extensions is a test dependency)")
    d = tmp_path_factory.mktemp("ws")
    out = subprocess.run([str(colcon), "--log-base", str(d / "log"), "build", "--base-paths", str(REPO / "ros2_ws" / "src"),
                          "--build-base", str(d / "build"), "--install-base", str(d / "install")],
                         capture_output=True, text=True, timeout=300, cwd=str(d), env=child_env())
    assert out.returncode == 0, f"colcon build failed:\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    assert "5 packages finished" in out.stdout, out.stdout
    return d / "install"


def _installed_env(install: Path) -> dict:
    paths = [str(p) for p in sorted(install.glob("*/lib/python3*/site-packages"))]
    return child_env({"PYTHONPATH": os.pathsep.join(paths)})


def test_every_executable_is_where_ros2_run_looks(workspace):
    for pkg in ("msgs_json", "learner_nodes"):  # libraries: importable from the install tree, no executables
        assert list(workspace.glob(f"{pkg}/lib/python3*/site-packages/{pkg}/__init__.py")), f"{pkg} not installed"
    for pkg, exes in EXECUTABLES.items():
        for exe in exes:
            path = workspace / pkg / "lib" / pkg / exe
            assert path.is_file() and os.access(path, os.X_OK), f"ros2 run {pkg} {exe} would not find {path}"
        assert (workspace / pkg / "share" / pkg / "package.xml").is_file()
        assert (workspace / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg).is_file()
    assert list(workspace.glob("msgs_json/lib/python3*/site-packages/msgs_json/schemas/sensors.schema.json")), \
        "the JSON Schemas were not installed with msgs_json"


def test_the_installed_simulator_runs_as_ros2_run_would_start_it(spawns, workspace, tmp_path, ros):
    from rosgraph_msgs.msg import Clock
    from msgs_json import qos
    exe = workspace / "sim_bridge" / "lib" / "sim_bridge" / "sim"
    ros.subscribe("/clock", Clock, qos.CLOCK)
    p = Proc([str(exe), "--ros-args", "-p", "robots:=1", "-p", "rtf:=0.0", "-p", "startup_timeout_s:=0.0",
              "-p", "duration_s:=600.0"], name="installed-sim", env=_installed_env(workspace))
    try:
        ros.wait_for("/clock", 3, timeout=30, procs=[p])
    finally:
        p.stop()
    assert p.popen.returncode == 0, p.describe()


def test_an_installed_executable_starts_from_the_install_tree(spawns, workspace, tmp_path):
    exe = workspace / "socbots_tools" / "lib" / "socbots_tools" / "socbots"
    out = subprocess.run([str(exe), "echo", "/no_such_topic", "--timeout", "2"], capture_output=True, text=True,
                         timeout=60, cwd=str(tmp_path), env=_installed_env(workspace))
    assert out.returncode == 1 and "did not appear" in out.stderr, out.stderr
    where = subprocess.run([sys.executable, "-c", "import msgs_json.codec as c; print(c.__file__)"],
                           capture_output=True, text=True, cwd=str(tmp_path), env=_installed_env(workspace))
    assert str(workspace) in where.stdout, f"imported from {where.stdout!r}, not the install tree"


def test_config_files_are_installed_under_share_and_found_through_the_ament_index(spawns, workspace, tmp_path):
    for pkg, name in (("sim_bridge", "sim.yaml"), ("msgs_json", "arena_troupe.json"),
                      ("robot_nodes", "forager.yaml"), ("robot_nodes", "troupe.yaml")):
        assert (workspace / pkg / "share" / pkg / "config" / name).is_file(), f"share/{pkg}/config/{name} missing"
    env = _installed_env(workspace)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(str(workspace / p) for p in ("sim_bridge", "robot_nodes"))
    code = ("from msgs_json.share import config_file; "
            "print(config_file('sim_bridge', 'sim.yaml')); print(config_file('robot_nodes', 'troupe.yaml'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=str(tmp_path), env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(workspace / "sim_bridge" / "share" / "sim_bridge" / "config" / "sim.yaml"),
                                  str(workspace / "robot_nodes" / "share" / "robot_nodes" / "config" / "troupe.yaml")]
    # without the ament index (the venv), the package data
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=str(REPO),
                         env=child_env({"AMENT_PREFIX_PATH": ""}))
    assert out.stdout.split()[0] == str(REPO / "sim_bridge" / "sim_bridge" / "config" / "sim.yaml"), out
