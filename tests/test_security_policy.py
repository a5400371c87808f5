"""The shipped SROS2 policy: valid against the SROS2 policy schema, generated from the topic contract, and it
says what the issue asks: the simulator alone publishes /clock, sensors and deliveries; robot N only under
/robot_N/."""
from pathlib import Path

import pytest

from msgs_json.radio import MAX_SENDER
from socbots_tools.security_policy import policy_xml

etree = pytest.importorskip("lxml.etree")  # in the test extra; never skipped after scripts/setup
HERE = Path(__file__).resolve().parents[1] / "robot_nodes" / "config" / "security"
POLICY, XSD = HERE / "policy.xml", HERE / "policy.xsd"


def _publishers(doc) -> dict[str, set[str]]:
    """topic -> the enclaves allowed to publish it"""
    out: dict[str, set[str]] = {}
    for ctx in doc.iter("context"):
        for topics in ctx.iter("topics"):
            if topics.get("publish") == "ALLOW":
                for t in topics.iter("topic"):
                    out.setdefault(t.text, set()).add(ctx.get("path"))
    return out


def test_policy_is_valid_against_the_sros2_policy_schema():
    schema = etree.XMLSchema(etree.parse(str(XSD)))
    doc = etree.parse(str(POLICY))
    assert schema.validate(doc), f"{POLICY} is not a valid SROS2 policy: {schema.error_log}"


def test_schema_rejects_what_sros2_rejects():
    schema = etree.XMLSchema(etree.parse(str(XSD)))
    bad = etree.fromstring('<policy version="0.2.0"><contexts><context path="/x"><profiles>'
                           '<profile ns="/" node="n"><topics publish="MAYBE"><topic>t</topic></topics></profile>'
                           '</profiles></context></contexts></policy>')
    assert not schema.validate(bad), "a qualifier other than ALLOW/DENY must be invalid"
    no_node = etree.fromstring('<policy version="0.2.0"><contexts><context path="/x"><profiles><profile ns="/"/>'
                               '</profiles></context></contexts></policy>')
    assert not schema.validate(no_node), "a profile without a node must be invalid"


def test_shipped_policy_is_the_generated_one():
    assert POLICY.read_text() == policy_xml(), \
        "config/security/policy.xml is stale: python -m socbots_tools.security_policy > robot_nodes/config/security/policy.xml"


def test_only_the_simulator_publishes_clock_sensors_and_deliveries_and_robots_stay_in_their_namespace():
    doc = etree.parse(str(POLICY))
    pubs = _publishers(doc)
    for t in ("/clock", "/sim/epoch", "/tf", "/sim/world", "/sim/markers"):
        assert pubs.get(t) == {"/socbots/sim"}, (t, pubs.get(t))
    for r in range(1, MAX_SENDER + 1):
        for t in ("sensors", "position", "radio/rx", "ir/rx", "reinforcement", "ir/scan", "battery", "motor_current",
                  "gripper/force"):
            assert pubs[f"/robot_{r}/{t}"] == {"/socbots/sim"}, (t, pubs[f"/robot_{r}/{t}"])
        assert pubs[f"/robot_{r}/cmd_vel"] == {f"/socbots/robot_{r}"}, pubs[f"/robot_{r}/cmd_vel"]
    for ctx in doc.iter("context"):
        path = ctx.get("path")
        if not path.startswith("/socbots/robot_"):
            continue
        ns = "/" + path.rsplit("/", 1)[1]
        for topics in ctx.iter("topics"):
            if topics.get("publish") == "ALLOW":
                outside = [t.text for t in topics.iter("topic")
                           if not t.text.startswith(ns + "/")
                           and t.text not in ("/rosout", "/parameter_events", "/diagnostics")]
                assert not outside, f"{path} may publish outside {ns}/: {outside}"
