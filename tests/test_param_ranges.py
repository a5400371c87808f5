"""The foraging robot's parameter ranges and choices (ForagingParams, SocialLearnerParams field metadata).

Every number has a range and every string option its choices; they hold every value the project itself uses
(defaults, shipped arena configs and params files, presets, every sweep grid, the stored sweeps, run_all.sh's
--set values, the README's -p examples), the choices are exactly what the dataclass's own check accepts, a live
robot refuses a value outside them at start in one line (exit 2), and DescribeParameters reports them.
"""
from __future__ import annotations

import dataclasses
import json
import re
import shlex
import subprocess

import pytest
import yaml

from graph import REPO, SOCBOTS
from learner_nodes.social import REINFORCEMENT_FUNCTIONS, SocialLearnerParams
from msgs_json.params import ParameterError, coerce, dataclass_specs
from robot_nodes.foraging import ForagingParams

CLASSES = {"forage": ForagingParams, "learner": SocialLearnerParams}
SPECS = {"forage": dataclass_specs(ForagingParams), "learner": dataclass_specs(SocialLearnerParams)}


def _numeric(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if f.type in ("float", "int", "float | None")]


def _strings(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if f.type == "str"]


def test_every_number_has_a_range_and_every_string_option_its_choices():
    assert len(_numeric(ForagingParams)) == 54 and len(_strings(ForagingParams)) == 8
    for scope, cls in CLASSES.items():
        for name in _numeric(cls):
            spec = SPECS[scope][name]
            assert spec.min is not None or spec.max is not None, f"{scope}.{name} has no range"
        for name in _strings(cls):
            assert SPECS[scope][name].choices, f"{scope}.{name} lists no choices"


@pytest.mark.parametrize("scope", CLASSES)
def test_the_choices_are_what_the_dataclass_accepts(scope):
    cls = CLASSES[scope]
    for name in _strings(cls):
        choices = SPECS[scope][name].choices
        for c in choices:
            assert getattr(cls(**{name: c}), name) == c
        with pytest.raises(ValueError, match=name):
            cls(**{name: "not-" + choices[0]})
    assert SPECS["learner"]["reinforcement"].choices == REINFORCEMENT_FUNCTIONS


# ------------------------------------------------------------------ every value the project uses

def _grid_values() -> list[tuple[str, str, str, object]]:
    """(where, scope, name, value) of every forage./learner. value the project's presets and grids set."""
    from socbots_tools import forage_signals
    from socbots_tools.forage_run import PRESETS
    from socbots_tools.forage_sweep import BUILT_IN_GRIDS, variant_overrides
    out = []
    for pname, pre in PRESETS.items():
        for scope in CLASSES:
            out += [(f"preset {pname}", scope, k, v) for k, v in pre[scope].items()]
    grids = {name: build() for name, build in BUILT_IN_GRIDS.items()}
    for path in sorted(REPO.glob("results/*/*/sweep.json")):  # what the stored sweeps ran
        data = json.loads(path.read_text())
        grids[str(path.relative_to(REPO))] = {"variants": [{"name": r["variant"], "set": r.get("set") or {},
                                                            "preset": r.get("preset", "default")}
                                                           for r in data.get("rows", [])]}
    for gname, grid in grids.items():
        for v in grid["variants"]:
            forage, learner, _ = variant_overrides(v)
            out += [(f"grid {gname}: {v['name']}", "forage", k, x) for k, x in forage.items()]
            out += [(f"grid {gname}: {v['name']}", "learner", k, x) for k, x in learner.items()]
    out += [("forage_signals.UNIFORM", "learner", k, v) for k, v in forage_signals.UNIFORM.items()]
    return out


def _shipped_values() -> list[tuple[str, str, str, object]]:
    """Defaults (for every function and shipped arena config), the params files, run_all.sh's --set values and the
    README's -p examples."""
    from msgs_json.arena import load_config
    out = []
    for cfg_path in sorted((REPO / "msgs_json" / "msgs_json" / "config").glob("arena_*.json")):
        fp = ForagingParams.from_arena_config(load_config(str(cfg_path)))
        out += [(cfg_path.name, "forage", f.name, getattr(fp, f.name)) for f in dataclasses.fields(fp)]
    for fn in REINFORCEMENT_FUNCTIONS:
        lp = SocialLearnerParams(reinforcement=fn)
        out += [(f"defaults {fn}", "learner", f.name, getattr(lp, f.name)) for f in dataclasses.fields(lp)]
    for path in sorted((REPO / "robot_nodes" / "robot_nodes" / "config").glob("*.yaml")):
        for node, body in yaml.safe_load(path.read_text()).items():
            scope = {"behaviour": "forage", "learner": "learner"}.get(node.rsplit("/", 1)[-1])
            for k, v in (body.get("ros__parameters") or {}).items():
                if scope and k in SPECS[scope]:
                    out.append((path.name, scope, k, v))
    for path in sorted(REPO.glob("results/*/run_all.sh")):
        words = shlex.split(path.read_text(), comments=True)
        for flag, item in zip(words, words[1:]):
            if flag == "--set" and item.split(".", 1)[0] in CLASSES:
                key, val = item.split("=", 1)
                try:
                    val = json.loads(val)  # as forage_cli reads a --set value
                except json.JSONDecodeError:
                    pass
                out.append((str(path.relative_to(REPO)), *key.split(".", 1), val))
            elif flag == "--reinforcement" and item != "all":
                out.append((str(path.relative_to(REPO)), "learner", "reinforcement", item))
    for name, val in re.findall(r"-p (\w+):=([^\s`]+)", (REPO / "README.md").read_text()):
        for scope in CLASSES:
            if name in SPECS[scope]:
                out.append(("README.md", scope, name, yaml.safe_load(val)))
    return out


def test_every_value_the_project_uses_lies_in_its_range_or_choices():
    values = _grid_values() + _shipped_values()
    seen = {(scope, name) for _, scope, name, _ in values}
    # the open magnitudes each appear at half and at double their default (the region grid): they were collected
    for key in (("learner", "m"), ("learner", "w"), ("forage", "sigma_interfere"), ("forage", "yield_max_s")):
        assert key in seen, key
    sources = {where.split(":")[0] for where, *_ in values}
    for want in ("preset stop7", "preset interference", "grid region", "grid mechanisms", "grid combinations",
                 "grid hardware", "grid collisions", "grid near_misses", "grid jams", "grid results/forage/sweep/sweep.json",
                 "forager.yaml", "troupe.yaml",
                 "results/forage/run_all.sh", "README.md", "arena_default.json", "defaults A_d"):
        assert want in sources, f"no values collected from {want}"
    bad = []
    for where, scope, name, value in values:
        if value is None:  # alpha/beta/gamma None: the function's default weights
            continue
        try:
            coerce(name, value, SPECS[scope][name])  # what the ROS parameter checks at start
        except ParameterError as exc:
            bad.append(f"{where}: {scope}.{name}={value!r}: {exc}")
    assert not bad, "values the project uses that the parameter ranges/choices refuse:\n" + "\n".join(bad)


# ------------------------------------------------------------------ a live robot

@pytest.mark.parametrize("arg,message", [
    ("v_cruise:=-5.0", "parameter v_cruise: -5.0 is outside the allowed range [0.001, inf]"),
    ("yield_until:=forever", "parameter yield_until: 'forever' is not one of range, interfere"),
], ids=["range", "choices"])
def test_a_robot_refuses_a_value_outside_the_range_or_choices_at_start_in_one_line(arg, message, spawns):
    argv = [SOCBOTS, "robot", "--id", "1", "--ros-args", "-p", arg]
    try:
        out = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{' '.join(argv[1:])}: the robot started (still running after 60 s)") from None
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert out.returncode == 2, f"{arg}: exit {out.returncode}\n{out.stderr}"
    assert len(lines) == 1 and "Traceback" not in out.stderr, f"{arg}: not one line:\n{out.stderr}"
    assert message in lines[0], lines[0]


def test_describe_parameters_reports_the_ranges_and_choices(ros, procs):
    bot = procs.start([SOCBOTS, "robot", "--id", "1", "--learner", "A_dov"], name="robot_1")
    try:
        b = ros.describe_parameters("/robot_1/behaviour", ["v_cruise", "w_max", "local_search_speed", "yield_until"])
        lr = ros.describe_parameters("/robot_1/learner", ["m", "n", "p_best", "reinforcement"])
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{bot.describe()}") from None

    def frange(d):
        assert len(d.floating_point_range) == 1, (d.name, d.floating_point_range)
        return d.floating_point_range[0].from_value, d.floating_point_range[0].to_value

    assert frange(b["v_cruise"]) == (0.001, float("inf"))
    assert frange(b["w_max"]) == (0.001, float("inf"))
    assert frange(b["local_search_speed"]) == (0.001, 1.0)
    assert frange(lr["p_best"]) == (0.0, 1.0)
    m, n = lr["m"].integer_range, lr["n"].integer_range
    assert len(m) == 1 and (m[0].from_value, m[0].to_value) == (1, 2**63 - 1), m
    assert len(n) == 1 and (n[0].from_value, n[0].to_value) == (-2**63, -1), n
    assert b["yield_until"].additional_constraints == "one of range, interfere"
    assert lr["reinforcement"].additional_constraints == "one of A_d, A_do, A_dov"
    assert "(> 0)" in lr["m"].description
