"""Parameters the ROS way, checked from another process through the parameter services (what
`ros2 param describe/get/set` call): descriptors, integer-for-float, read-only, live changes,
params files, code defaults losing to the command line, and one-line errors."""
import subprocess
import sys

import pytest
import yaml
from rcl_interfaces.msg import ParameterType

from graph import REPO, SOCBOTS, wait_until
from learner_nodes.social import SocialLearnerParams
from msgs_json.params import as_param, dataclass_specs
from robot_nodes.foraging import ForagingParams
from sim_bridge.sim_node import PARAMETERS

SIM = {k: as_param(v) for k, v in PARAMETERS.items()}

SIM_YAML = REPO / "sim_bridge" / "sim_bridge" / "config" / "sim.yaml"
FORAGER_YAML = REPO / "robot_nodes" / "robot_nodes" / "config" / "forager.yaml"
TROUPE_YAML = REPO / "robot_nodes" / "robot_nodes" / "config" / "troupe.yaml"


def quiet_sim(*extra):
    return [SOCBOTS, "sim", "--robots", "1", "--ros-args", "-p", "startup_timeout_s:=0.0", *extra]


def test_sim_describes_every_parameter_and_takes_an_integer_rtf_live(ros, procs):
    sim = procs.start(quiet_sim("-p", "rtf:=2"), name="sim")  # an integer for a float parameter
    try:
        desc = ros.describe_parameters("/sim", list(SIM))
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{sim.describe()}") from None
    for name, spec in SIM.items():
        d = desc[name]
        assert d.description == spec.description, f"{name}: description {d.description!r}"
        assert d.read_only == (not spec.live), f"{name}: read_only {d.read_only}, live {spec.live}"
    rng = desc["rtf"].floating_point_range
    assert len(rng) == 1 and (rng[0].from_value, rng[0].to_value) == (0.0, 1000.0), rng
    assert desc["rtf"].type == ParameterType.PARAMETER_DOUBLE
    assert desc["robots"].integer_range[0].from_value == 1 and desc["robots"].integer_range[0].to_value == 15
    got = ros.get_parameters("/sim", ["rtf", "robots"])
    assert got == {"rtf": 2.0, "robots": 1} and isinstance(got["rtf"], float), got
    # ros2 param set /sim rtf 5: an integer, accepted live
    res = ros.set_parameter("/sim", "rtf", 5)
    assert res.successful, res.reason
    assert ros.get_parameters("/sim", ["rtf"])["rtf"] == 5.0
    wait_until(lambda: "parameter rtf set to 5.0" in sim.output(), 10, "the simulator to log the live rtf change")
    res = ros.set_parameter("/sim", "rtf", -1.0)
    assert not res.successful and "rtf" in res.reason and "1000" in res.reason, res.reason
    res = ros.set_parameter("/sim", "robots", 3)
    assert not res.successful and "read-only" in res.reason, res.reason
    assert sim.alive(), sim.describe()


def test_a_wrong_value_is_one_line_naming_the_parameter_and_range(spawns):
    cases = [
        ([SOCBOTS, "sim", "--ros-args", "-p", "rtf:=-1"], "rtf", "[0, 1000]"),
        ([SOCBOTS, "sim", "--ros-args", "-p", "robots:=abc"], "robots", "[1, 15]"),
        ([SOCBOTS, "robot", "--id", "1", "--behaviour", "pattern", "--ros-args", "-p", "v:=5"], "v", "[-1, 1]"),
        ([SOCBOTS, "robot", "--id", "1", "--role", "leader", "--ros-args", "-p", "prior:=maybe"], "prior",
         "failure, untried, success, half"),
    ]
    for argv, name, allowed in cases:
        out = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
        assert out.returncode == 2, f"{argv}: exit {out.returncode}\n{out.stderr}"
        assert "Traceback" not in out.stderr and len(lines) == 1, f"{argv}: not one line:\n{out.stderr}"
        assert f"parameter {name}" in lines[0] and allowed in lines[0], lines[0]


def test_the_shipped_sim_params_file_is_true_and_a_changed_copy_changes_the_simulator(ros, procs, tmp_path):
    shipped = yaml.safe_load(SIM_YAML.read_text())["/sim"]["ros__parameters"]
    assert set(shipped) <= set(SIM), f"sim.yaml names unknown parameters {set(shipped) - set(SIM)}"
    for k, v in shipped.items():
        assert v == SIM[k].default and type(v) is type(SIM[k].default), f"sim.yaml {k}: {v!r} is not the default"
    mine = dict(shipped, rtf=3, robots=2, world_rate_hz=4)  # integers for float parameters, as people write
    f = tmp_path / "sim.yaml"
    f.write_text(yaml.safe_dump({"/sim": {"ros__parameters": mine}}))
    sim = procs.start([SOCBOTS, "sim", "--ros-args", "--params-file", str(f), "-p", "startup_timeout_s:=0.0"],
                      name="sim")
    try:
        got = ros.get_parameters("/sim", ["rtf", "robots", "world_rate_hz", "lockstep"])
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{sim.describe()}") from None
    assert got == {"rtf": 3.0, "robots": 2, "world_rate_hz": 4.0, "lockstep": False}, got


def test_installed_sim_executable_takes_socbots_sim_options_and_refuses_unknown_ones(ros, procs):
    exe = [sys.executable, "-m", "sim_bridge.sim_node"]  # what `ros2 run sim_bridge sim` runs
    out = subprocess.run([*exe, "--bogus"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "unrecognized arguments: --bogus" in out.stderr, out.stderr
    sim = procs.start([*exe, "--robots", "3", "--ros-args", "-p", "startup_timeout_s:=0.0"], name="sim")
    try:
        got = ros.get_parameters("/sim", ["robots"])
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{sim.describe()}") from None
    assert got == {"robots": 3}, f"ros2 run sim_bridge sim --robots 3 gave {got}"


@pytest.mark.parametrize("yaml_file", [FORAGER_YAML, TROUPE_YAML], ids=["forager", "troupe"])
def test_a_robots_params_file_given_to_a_whole_run_leaves_the_simulator_on_its_own_clock(yaml_file, ros, procs):
    """`socbots run --ros-args --params-file forager.yaml` passes it to the simulator too (the README's example):
    the simulator owns /clock, so the file must not switch use_sim_time on there."""
    data = yaml.safe_load(yaml_file.read_text())
    assert "/**" not in data, f"{yaml_file.name} has a /** section, which reaches the simulator: {data['/**']}"
    sim = procs.start([SOCBOTS, "sim", "--robots", "1", "--ros-args", "-p", "startup_timeout_s:=0.0",
                       "--params-file", str(yaml_file)], name="sim")
    try:
        got = ros.get_parameters("/sim", ["use_sim_time"])
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{sim.describe()}") from None
    assert got == {"use_sim_time": False}, f"the simulator with {yaml_file.name}: {got}"


def test_command_line_beats_code_defaults_for_use_sim_time_and_troupe_size(ros, procs):
    bot = procs.start([SOCBOTS, "robot", "--id", "1", "--role", "leader", "--size", "3", "--checkpoint", "",
                       "--ros-args", "-p", "size:=4", "-p", "use_sim_time:=false", "-p", "checkpoint:=/tmp/x.json",
                       "--params-file", str(TROUPE_YAML)], name="leader")
    try:
        learner = ros.get_parameters("/robot_1/learner", ["size", "use_sim_time", "checkpoint", "z"])
        behaviour = ros.get_parameters("/robot_1/behaviour", ["use_sim_time", "act_s"])
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{bot.describe()}") from None
    # troupe.yaml comes last and sets use_sim_time: true for both robot nodes, as its comment says
    assert learner == {"size": 4, "use_sim_time": True, "checkpoint": "/tmp/x.json", "z": 1.0}, learner
    assert behaviour == {"use_sim_time": True, "act_s": 2.0}, behaviour
    bot.stop()
    bot2 = procs.start([SOCBOTS, "robot", "--id", "2", "--role", "follower", "--size", "3",
                        "--ros-args", "-p", "use_sim_time:=false"], name="follower")
    try:
        got = ros.get_parameters("/robot_2/learner", ["size", "use_sim_time"])
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{bot2.describe()}") from None
    assert got == {"size": 3, "use_sim_time": False}, got


def test_forager_params_file_reaches_both_nodes_and_every_dataclass_field_is_described(ros, procs, tmp_path):
    data = yaml.safe_load(FORAGER_YAML.read_text())
    behaviour_keys = set(data["/**/behaviour"]["ros__parameters"]) - {"use_sim_time"}
    learner_keys = set(data["/**/learner"]["ros__parameters"]) - {"use_sim_time"}
    assert behaviour_keys <= set(dataclass_specs(ForagingParams)), behaviour_keys - set(dataclass_specs(ForagingParams))
    learner_all = set(dataclass_specs(SocialLearnerParams)) | {"checkpoint", "state_period_s"}
    assert learner_keys <= learner_all, learner_keys - learner_all
    data["/**/behaviour"]["ros__parameters"]["sigma_interfere"] = 0.5
    data["/**/learner"]["ros__parameters"]["stability_window_s"] = 90  # an integer for a float
    f = tmp_path / "forager.yaml"
    f.write_text(yaml.safe_dump(data))
    bot = procs.start([SOCBOTS, "robot", "--id", "2", "--ros-args", "--params-file", str(f)], name="robot_2")
    try:
        b = ros.get_parameters("/robot_2/behaviour", ["sigma_interfere", "use_sim_time"])
        lr = ros.get_parameters("/robot_2/learner", ["stability_window_s"])
        desc = ros.describe_parameters("/robot_2/behaviour", list(dataclass_specs(ForagingParams)))
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{bot.describe()}") from None
    assert b == {"sigma_interfere": 0.5, "use_sim_time": True} and lr == {"stability_window_s": 90.0}, (b, lr)
    for name, spec in dataclass_specs(ForagingParams).items():
        assert desc[name].description == spec.description and desc[name].description, name
        assert desc[name].read_only, f"{name} is read at start only, so it must be read-only"
    res = ros.set_parameter("/robot_2/behaviour", "use_sim_time", False)  # its clock is fixed while it runs
    assert not res.successful and "read-only" in res.reason, f"use_sim_time changed on a running robot: {res}"


def test_socbots_run_passes_ros_args_to_every_process(ros, procs, tmp_path):
    run = procs.start([SOCBOTS, "run", "--robots", "2", "--minutes", "30", "--rtf", "1", "--quiet",
                       "--output", str(tmp_path / "run"), "--ros-args", "-p", "sigma_interfere:=0.5",
                       "-p", "world_rate_hz:=1"], name="run")
    try:
        for rid in (1, 2):
            got = ros.get_parameters(f"/robot_{rid}/behaviour", ["sigma_interfere"])
            assert got == {"sigma_interfere": 0.5}, f"robot_{rid}: {got}"
        assert ros.get_parameters("/sim", ["world_rate_hz"]) == {"world_rate_hz": 1.0}
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{run.describe()}") from None
    run.stop(timeout=30)  # Ctrl-C: the run stops every process it started
    wait_until(lambda: not processes_mentioning(str(tmp_path / "run")), 10,
               f"the interrupted run's processes to exit (left: {processes_mentioning(str(tmp_path / 'run'))})")


def processes_mentioning(text: str) -> list[str]:
    from pathlib import Path
    found = []
    for d in Path("/proc").iterdir():
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmd:
            found.append(f"{d.name}: {cmd[:120]}")
    return found


def test_the_instructors_options_are_read_only_parameters_that_the_command_line_overrides(ros, procs):
    inst = procs.start([SOCBOTS, "instructor", "--size", "3", "--max-iterations", "9", "--ros-args",
                        "-p", "max_iterations:=7"], name="instructor")
    try:
        got = ros.get_parameters("/instructor", ["size", "members", "max_iterations", "lockstep"])
        desc = ros.describe_parameters("/instructor", ["size", "max_iterations"])
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{inst.describe()}") from None
    assert got == {"size": 3, "members": 2, "max_iterations": 7, "lockstep": False}, got
    size = desc["size"]
    assert size.read_only and size.integer_range and (size.integer_range[0].from_value,
                                                      size.integer_range[0].to_value) == (2, 6), size
    out = subprocess.run([SOCBOTS, "instructor", "--ros-args", "-p", "size:=9"], capture_output=True, text=True,
                         timeout=60)
    err = out.stderr.strip()
    assert out.returncode == 2 and len(err.splitlines()) == 1 and "size" in err, f"exit {out.returncode}:\n{err}"
