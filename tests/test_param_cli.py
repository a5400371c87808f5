"""``socbots param``: values parsed as ``ros2 param set`` parses them, values and descriptors printed as
``ros2 param get/describe`` print them (plain functions), and, against a running ``socbots sim``, describe,
get and set over the real parameter services, a refusal with the node's reason, and a missing node named in one
line within the timeout."""
from __future__ import annotations

import json
import math
import subprocess
import time
from types import SimpleNamespace

import pytest

from graph import SOCBOTS, wait_until
from msgs_json.params import Param, descriptor
from msgs_json.rosenv import child_env
from sim_bridge.sim_node import PARAMETERS
from socbots_tools import param_cli as P
from socbots_tools.cli import main


# --------------------------------------------------------------------------- plain functions

def test_type_constants_are_rcl_interfaces_parameter_types():
    from rcl_interfaces.msg import ParameterType as T
    ours = {P.NOT_SET: T.PARAMETER_NOT_SET, P.BOOL: T.PARAMETER_BOOL, P.INTEGER: T.PARAMETER_INTEGER,
            P.DOUBLE: T.PARAMETER_DOUBLE, P.STRING: T.PARAMETER_STRING, P.BYTE_ARRAY: T.PARAMETER_BYTE_ARRAY,
            P.BOOL_ARRAY: T.PARAMETER_BOOL_ARRAY, P.INTEGER_ARRAY: T.PARAMETER_INTEGER_ARRAY,
            P.DOUBLE_ARRAY: T.PARAMETER_DOUBLE_ARRAY, P.STRING_ARRAY: T.PARAMETER_STRING_ARRAY}
    wrong = {k: v for k, v in ours.items() if k != v}
    assert not wrong, f"param_cli's type constants differ from rcl_interfaces/msg/ParameterType: {wrong}"


@pytest.mark.parametrize("text, ptype, value", [
    ("5", P.INTEGER, 5), ("-1", P.INTEGER, -1), ("5.0", P.DOUBLE, 5.0), ("0.5", P.DOUBLE, 0.5),
    ("-1.5", P.DOUBLE, -1.5), ("1.0e+3", P.DOUBLE, 1000.0), ("true", P.BOOL, True), ("False", P.BOOL, False),
    ("hello", P.STRING, "hello"), ("'5'", P.STRING, "5"), ('"true"', P.STRING, "true"),
    ("[1,2]", P.INTEGER_ARRAY, [1, 2]), ("[1.5, 2.0]", P.DOUBLE_ARRAY, [1.5, 2.0]),
    ("[true, false]", P.BOOL_ARRAY, [True, False]), ("[a, b]", P.STRING_ARRAY, ["a", "b"]),
])
def test_value_is_parsed_as_ros2_param_set_parses_it(text, ptype, value):
    from rclpy.parameter import get_parameter_value, parameter_value_to_python
    got = P.parse_value(text)
    assert got == (ptype, value) and type(got[1]) is type(value), f"{text!r} parsed as {got}, not {(ptype, value)}"
    ros2 = get_parameter_value(text)  # what `ros2 param set` sends (rclpy.parameter)
    assert (ros2.type, parameter_value_to_python(ros2)) == got, f"{text!r}: ros2 param set sends type {ros2.type}"


@pytest.mark.parametrize("text", ["[1, a]", "[1, 2.5]", "{a: 1}", "a: b: c", "~", "", "[unclosed"])
def test_value_that_is_no_scalar_or_one_type_list_is_the_string_as_typed(text):
    assert P.parse_value(text) == (P.STRING, text), f"{text!r} should be sent as the string typed"


@pytest.mark.parametrize("typed, full", [("sim", "/sim"), ("/sim", "/sim"), ("/sim/", "/sim"),
                                          ("robot_1/forager", "/robot_1/forager"), ("/robot_1/learner", "/robot_1/learner")])
def test_node_name_is_fully_qualified_with_or_without_the_leading_slash(typed, full):
    assert P.node_name(typed) == full, f"{typed!r} should name {full}"


@pytest.mark.parametrize("bad", ["", "/", "1sim", "/robot 1", "/sim//x", "a-b"])
def test_a_bad_node_name_is_refused_at_argument_parsing_in_one_line(capsys, bad):
    with pytest.raises(SystemExit) as exc:
        main(["param", "get", bad, "rtf"])
    err = capsys.readouterr().err
    assert exc.value.code == 2, f"exit {exc.value.code}, not argparse's 2, for node {bad!r}"
    assert "Traceback" not in err and "error: argument NODE: not a node name" in err.splitlines()[-1], err


@pytest.mark.parametrize("argv", [["list", "/sim", "--timeout", "0"], ["get", "/sim", "rtf", "--timeout", "-1"],
                                  ["set", "/sim", "rtf", "5", "--timeout", "nan"]])
def test_a_timeout_that_is_not_positive_and_finite_is_refused(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(["param", *argv])
    last = capsys.readouterr().err.splitlines()[-1]
    assert exc.value.code == 2 and "argument --timeout" in last, f"exit {exc.value.code}: {last}"


def test_param_without_a_verb_prints_its_help_and_exits_2(capsys):
    assert main(["param"]) == 2, "socbots param alone must exit 2"
    out = capsys.readouterr().out
    missing = [v for v in ("list", "get", "describe", "set") if v not in out]
    assert not missing, f"socbots param's help does not list {missing}:\n{out}"


@pytest.mark.parametrize("ptype, value, line, bare", [
    (P.DOUBLE, 5.0, "Double value is: 5.0", "5.0"), (P.INTEGER, 3, "Integer value is: 3", "3"),
    (P.BOOL, True, "Boolean value is: True", "True"), (P.STRING, "a b", "String value is: a b", "a b"),
    (P.DOUBLE_ARRAY, [1.0, 2.0], "Double values are: [1.0, 2.0]", "[1.0, 2.0]"),
    (P.STRING_ARRAY, ["x"], "String values are: ['x']", "['x']"), (P.NOT_SET, None, "Parameter not set.", "None"),
])
def test_get_prints_the_value_as_ros2_param_get_does(ptype, value, line, bare):
    assert P.get_text(ptype, value) == line, f"expected {line!r}"
    assert P.get_text(ptype, value, hide_type=True) == bare, f"--hide-type: expected {bare!r}"


def test_get_json_names_the_parameter_type_and_value_and_carries_infinities_as_strings():
    assert P.get_json("rtf", P.DOUBLE, 5.0) == {"name": "rtf", "type": "double", "value": 5.0}
    assert P.get_json("ids", P.INTEGER_ARRAY, (1, 2)) == {"name": "ids", "type": "integer array", "value": [1, 2]}
    assert P.get_json("x", P.NOT_SET, None) == {"name": "x", "type": "not set", "value": None}
    text = json.dumps(P.get_json("m", P.DOUBLE, math.inf), allow_nan=False)  # strict JSON: no Infinity token
    assert json.loads(text)["value"] == "inf", text


def declared(name: str, spec: Param, ptype: int):
    """The descriptor a node serves for ``spec``: msgs_json.params builds it, declare_parameter fills in the type."""
    d = descriptor(name, spec)
    d.type = ptype
    return d


def test_describe_prints_type_description_range_as_ros2_param_describe():
    d = P.descriptor_dict(declared("rtf", PARAMETERS["rtf"], P.DOUBLE))  # the simulator's own descriptor
    assert P.describe_text(d).splitlines() == [
        "Parameter name: rtf", "  Type: double", f"  Description: {PARAMETERS['rtf'].description}",
        "  Constraints:", "    Min value: 0.0", "    Max value: 1000.0"]
    assert d["read_only"] is False and d["floating_point_range"] == [{"from_value": 0.0, "to_value": 1000.0,
                                                                     "step": 0.0}], d


def test_describe_prints_read_only_integer_step_and_choices():
    robots = P.describe_text(P.descriptor_dict(declared("robots", PARAMETERS["robots"], P.INTEGER))).splitlines()
    for want in ("  Type: integer", "    Read only: true", "    Min value: 1", "    Max value: 15", "    Step: 1"):
        assert want in robots, f"{want!r} missing from describe robots:\n" + "\n".join(robots)
    prior = declared("prior", Param("half", "prior of an untried pair", choices=("failure", "half")), P.STRING)
    text = P.describe_text(P.descriptor_dict(prior))
    assert f"    Additional constraints: {prior.additional_constraints}" in text.splitlines(), text
    assert prior.additional_constraints and "Min value" not in text, text


def test_describe_json_has_every_descriptor_field_and_open_ranges_stay_strict_json():
    d = SimpleNamespace(name="v", type=P.DOUBLE, description="", additional_constraints="", read_only=True,
                        dynamic_typing=False, integer_range=[],
                        floating_point_range=[SimpleNamespace(from_value=-math.inf, to_value=1.0, step=0.0)])
    got = json.loads(json.dumps(P.descriptor_dict(d), allow_nan=False))
    assert set(got) == {"name", "type", "description", "additional_constraints", "read_only", "dynamic_typing",
                        "floating_point_range", "integer_range"}, set(got)
    assert got["floating_point_range"] == [{"from_value": "-inf", "to_value": 1.0, "step": 0.0}], got
    assert "    Min value: -inf" in P.describe_text(P.descriptor_dict(d)), "an open range's end prints as -inf"


def test_set_outcome_is_ros2_param_sets_line_and_exit_1_with_the_reason_on_refusal():
    assert P.set_outcome(True, "") == ("Set parameter successful", 0)
    text, rc = P.set_outcome(False, "Parameter rtf out of range\nMin: 0.0")
    assert rc == 1 and text == "Setting parameter failed: Parameter rtf out of range Min: 0.0", (text, rc)
    assert P.set_outcome(False, "")[1] == 1, "a refusal without a reason still exits 1"


def test_missing_node_message_names_the_node_and_the_visible_ones_in_one_line():
    text = P.missing_service_text("/nope", "/nope/list_parameters", 2.0, ["/robot_1/behaviour", "/sim"])
    assert "\n" not in text and "node /nope did not appear within 2 s" in text, text
    assert "visible nodes: /robot_1/behaviour, /sim" in text, text
    assert "ROS_DOMAIN_ID" in P.missing_service_text("/nope", "/nope/list_parameters", 2.0, []), \
        "with no node visible the message should point at the domain"
    served = P.missing_service_text("/x", "/x/get_parameters", 1.0, ["/x"])
    assert "running" in served and "/x/get_parameters" in served, served
    assert P.full_node_names([("sim", "/"), ("behaviour", "/robot_1"), ("sim", "/")]) == ["/robot_1/behaviour", "/sim"]


class FakeClient:
    """A client whose first ``lost`` requests are never answered (a response Fast DDS dropped)."""

    srv_name = "/sim/get_parameters"

    def __init__(self, lost: int):
        self.lost, self.sent, self.removed = lost, [], []

    def call_async(self, request):
        answered = len(self.sent) >= self.lost
        fut = SimpleNamespace(done=lambda: answered, result=lambda: f"answer to {request}")
        self.sent.append(request)
        return fut

    def remove_pending_request(self, fut):
        self.removed.append(fut)


def fake_params(monkeypatch, timeout: float):
    monkeypatch.setattr(P, "RETRY_S", 0.05)
    caller = object.__new__(P._Params)  # no node: only the waiting and resending are under test
    caller.session = SimpleNamespace(executor=SimpleNamespace(spin_once=lambda timeout_sec: None))
    caller.timeout, caller.deadline, caller.attempts = timeout, time.monotonic() + timeout, 0
    return caller


def test_an_unanswered_idempotent_request_is_sent_again_until_answered(monkeypatch):
    c = FakeClient(lost=2)
    assert fake_params(monkeypatch, 5.0).call_idempotent(c, "req") == "answer to req", "no answer after resending"
    assert len(c.sent) == 3 and len(c.removed) == 2, f"sent {len(c.sent)}, dropped {len(c.removed)}: expected 3 and 2"


def test_an_idempotent_request_never_answered_gives_up_at_the_deadline_counting_attempts(monkeypatch):
    c, caller = FakeClient(lost=10**6), fake_params(monkeypatch, 0.3)
    t0 = time.monotonic()
    assert caller.call_idempotent(c, "req") is None, "an unanswered request must give None"
    assert time.monotonic() - t0 < 2.0, "did not stop at the 0.3 s deadline"
    assert caller.attempts == len(c.sent) >= 2, f"{caller.attempts} attempts counted, {len(c.sent)} sent"
    assert f"to {len(c.sent)} request(s) within 0.3 s" in caller.no_answer(c), caller.no_answer(c)


def test_set_is_sent_once_even_without_an_answer(monkeypatch):
    c = FakeClient(lost=10**6)
    assert fake_params(monkeypatch, 0.2).call_once(c, "set") is None, "an unanswered set must give None"
    assert c.sent == ["set"], f"set was sent {len(c.sent)} times, not once"


# --------------------------------------------------------------------------- against a running simulator

def param(*argv, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([SOCBOTS, "param", *argv], capture_output=True, text=True, timeout=timeout,
                          env=child_env())


def shown(out: subprocess.CompletedProcess) -> str:
    return f"exit {out.returncode}\n--- stdout ---\n{out.stdout}\n--- stderr ---\n{out.stderr}"


def start_sim(procs):
    return procs.start([SOCBOTS, "sim", "--robots", "1", "--ros-args", "-p", "startup_timeout_s:=0.0",
                        "-p", "rtf:=2"], name="sim")


def test_param_describes_gets_and_sets_rtf_of_a_running_sim_and_refuses_out_of_range(procs):
    sim = start_sim(procs)
    # (a) describe and get: the first call waits (its --timeout, polling) for the simulator to come up
    out = param("describe", "sim", "rtf", "--timeout", "60")
    assert out.returncode == 0, f"describe /sim rtf failed\n{shown(out)}\n{sim.describe()}"
    for want in ("Parameter name: rtf", "  Type: double", f"  Description: {PARAMETERS['rtf'].description}",
                 "    Min value: 0.0", "    Max value: 1000.0"):
        assert want in out.stdout.splitlines(), f"describe /sim rtf lacks {want!r}\n{shown(out)}"
    assert "Read only" not in out.stdout, f"rtf is live, describe says read-only\n{shown(out)}"
    out = param("get", "/sim", "rtf", "--json", "--timeout", "20")
    assert out.returncode == 0 and json.loads(out.stdout) == {"name": "rtf", "type": "double", "value": 2.0}, \
        f"get /sim rtf --json is not rtf=2.0 (started with -p rtf:=2)\n{shown(out)}"
    out = param("list", "/sim", "--json", "--timeout", "20")
    assert out.returncode == 0 and set(PARAMETERS) <= set(json.loads(out.stdout)), \
        f"list /sim lacks {set(PARAMETERS) - set(json.loads(out.stdout or '[]'))}\n{shown(out)}"

    # (b) a valid value: an integer for the float parameter, as `ros2 param set /sim rtf 5`; read back
    out = param("set", "/sim", "rtf", "5", "--timeout", "20")
    assert (out.returncode, out.stdout.strip()) == (0, "Set parameter successful"), f"set rtf 5\n{shown(out)}"
    out = param("get", "/sim", "rtf", "--hide-type", "--timeout", "20")
    assert (out.returncode, out.stdout.strip()) == (0, "5.0"), f"rtf did not read back as 5.0 after set\n{shown(out)}"
    wait_until(lambda: "parameter rtf set to 5.0" in sim.output(), 20, "the simulator to log rtf set to 5.0")

    # (c) out of range: exit 1 with the node's reason, the value unchanged
    out = param("set", "/sim", "rtf", "2000", "--timeout", "20")
    assert out.returncode == 1, f"set rtf 2000 (range [0, 1000]) was not refused with exit 1\n{shown(out)}"
    reason = out.stderr.strip()
    assert reason.startswith("Setting parameter failed: ") and "rtf" in reason and "1000" in reason, \
        f"the refusal does not carry the node's reason naming rtf and its maximum\n{shown(out)}"
    out = param("get", "/sim", "rtf", "--hide-type", "--timeout", "20")
    assert out.stdout.strip() == "5.0", f"a refused set changed rtf\n{shown(out)}"
    assert sim.alive(), sim.describe()


def test_param_for_a_node_that_does_not_exist_is_one_line_naming_it_within_the_timeout(procs):
    sim = start_sim(procs)
    out = param("list", "/sim", "--timeout", "60")  # the simulator is up and discoverable
    assert out.returncode == 0, f"list /sim failed\n{shown(out)}\n{sim.describe()}"
    timeout = 3.0
    t0 = time.monotonic()
    out = param("get", "no_such_node", "rtf", "--timeout", str(timeout))
    took = time.monotonic() - t0
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert out.returncode == 1, f"a missing node should exit 1\n{shown(out)}"
    assert len(lines) == 1 and "Traceback" not in out.stderr, f"not one line on stderr\n{shown(out)}"
    assert "node /no_such_node did not appear within 3 s" in lines[0], f"the line does not name the node\n{shown(out)}"
    assert "/sim" in lines[0].split("visible nodes:")[-1], f"the line does not list the visible /sim\n{shown(out)}"
    # waited for the node (polling until the deadline), and not much past it (process start-up aside)
    assert timeout <= took < timeout + 20, f"took {took:.1f} s for --timeout {timeout:g}\n{shown(out)}"
