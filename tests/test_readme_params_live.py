"""The README's parameter tables are what the running nodes declare.

`scripts/readme_tables --check` proves the tables match the code's specs; this test asks the live nodes themselves,
through the parameter services `ros2 param list/describe/get` call, so that a node that declares a parameter the
table lacks, skips one, starts from another default, or describes it otherwise, is caught. One process of each kind
(the simulator, a forager with its learner, a troupe leader, a pattern robot, the instructor), started without
options, as a user reading the table would start them.
"""
from __future__ import annotations

import importlib.util
import re
from importlib.machinery import SourceFileLoader

from graph import REPO, SOCBOTS

# scripts/readme_tables has no .py suffix, so its loader is named explicitly
_spec = importlib.util.spec_from_loader("readme_tables",
                                        SourceFileLoader("readme_tables", str(REPO / "scripts" / "readme_tables")))
readme_tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(readme_tables)

#: README table -> the live node it documents
TABLES = {
    "sim-parameters": "/sim",
    "forage-behaviour-parameters": "/robot_1/behaviour",
    "forage-learner-parameters": "/robot_1/learner",
    "troupe-behaviour-parameters": "/robot_2/behaviour",
    "troupe-learner-parameters": "/robot_2/learner",
    "pattern-parameters": "/robot_3/pattern",
    "instructor-parameters": "/instructor",
}
#: what rclpy declares on every node by itself (not SocBots' to document)
RCLPY_OWN = {"use_sim_time", "start_type_description_service"}
#: set on the command line below (the simulator would otherwise wait for four robots): its default is not compared
OVERRIDDEN = {("/sim", "startup_timeout_s")}


def readme_rows(table: str) -> dict[str, tuple[str, str, str]]:
    """{name: (default, allowed, meaning)} of one generated README table, as the README shows them."""
    text = (REPO / "README.md").read_text()
    body = re.search(rf"<!-- BEGIN generated:{table} -->\n(.*?)<!-- END generated:{table} -->", text, re.S)
    assert body, f"README.md has no generated:{table} table"
    rows = {}
    for line in body.group(1).splitlines()[2:]:
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        rows[cells[0].strip("`")] = (cells[1], cells[2].replace("\\|", "|"), cells[3])
    return rows


def allowed_text(d) -> str:
    """The README's "allowed" cell rebuilt from a live ParameterDescriptor."""
    if d.additional_constraints:
        out = d.additional_constraints
    elif d.floating_point_range:
        r = d.floating_point_range[0]
        out = f"[{r.from_value:g}, {r.to_value:g}]"
    elif d.integer_range:
        r = d.integer_range[0]
        lo = "-inf" if r.from_value == -2**63 else f"{r.from_value}"
        hi = "inf" if r.to_value == 2**63 - 1 else f"{r.to_value}"
        out = f"[{lo}, {hi}]"
    else:
        out = ""
    return ", ".join(x for x in (out, "" if d.read_only else "live") if x)


def test_every_readme_parameter_table_is_what_the_live_node_declares(ros, procs):
    from rcl_interfaces.srv import ListParameters
    started = [
        procs.start([SOCBOTS, "sim", "--ros-args", "-p", "startup_timeout_s:=0.0"], name="sim"),
        procs.start([SOCBOTS, "robot", "--id", "1", "--learner", "A_dov"], name="forager"),
        procs.start([SOCBOTS, "robot", "--id", "2", "--role", "leader"], name="troupe leader"),
        procs.start([SOCBOTS, "robot", "--id", "3", "--behaviour", "pattern"], name="pattern robot"),
        procs.start([SOCBOTS, "instructor"], name="instructor"),
    ]
    problems = []
    for table, node in TABLES.items():
        rows = readme_rows(table)
        try:
            listed = ros.call(ListParameters, f"{node}/list_parameters", ListParameters.Request()).result.names
            live = [n for n in listed if n not in RCLPY_OWN and not n.startswith("qos_overrides.")]
            desc = ros.describe_parameters(node, live)
            values = ros.get_parameters(node, live)
        except AssertionError as exc:
            raise AssertionError(f"{node}: {exc}\n" + "\n".join(p.describe() for p in started)) from None
        missing, extra = sorted(set(rows) - set(live)), sorted(set(live) - set(rows))
        if missing:
            problems.append(f"{node} does not declare what README table {table} lists: {missing}")
        if extra:
            problems.append(f"{node} declares parameters README table {table} lacks: {extra}")
        for name in sorted(set(rows) & set(live)):
            default, allowed, meaning = rows[name]
            value = default if (node, name) in OVERRIDDEN else readme_tables.fmt(values[name])
            got = (value, allowed_text(desc[name]), desc[name].description)
            if got != (default, allowed, meaning):
                problems.append(f"{node} {name}: README says (default, allowed, meaning) {(default, allowed, meaning)}"
                                f", the node {got}")
    assert not problems, "\n".join(problems)
