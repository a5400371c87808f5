"""``socbots param``: list, get, describe and set a running node's parameters without the ros2 command line.

It calls the parameter services that every rclpy node serves (rcl_interfaces/srv/ListParameters,
GetParameters, DescribeParameters, SetParameters: what ``ros2 param`` calls), prints what ``ros2 param``
prints, and parses a value as ``ros2 param set`` does (a YAML scalar or flow list: ``5`` is an integer,
``5.0`` a double, ``true`` a boolean, ``[1, 2]`` an integer array, anything else a string).

A node whose services do not appear within ``--timeout`` ends with one line naming it and the nodes that
are visible, and exit status 1. Fast DDS can drop a service's response when the server has not yet matched
the client's response reader, so list, get and describe (idempotent) send their request again every
``RETRY_S`` until the deadline; set sends its request once, and without an answer says that the outcome is
unknown.

The text and JSON conversions are the plain functions at the top (no ROS in them); the ROS calls are below.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time

from socbots_tools.argtypes import POSITIVE

DEFAULT_TIMEOUT_S = 5.0
RETRY_S = 2.0  # an idempotent request without an answer is sent again after this long
MIN_ANSWER_S = 2.0  # the one set request waits at least this long for its answer, whatever is left of --timeout
PROG = "socbots param"
OWN_NODE = "socbots_param"

# rcl_interfaces/msg/ParameterType (the constants, without importing the message here)
NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = range(10)

#: the type names ``ros2 param describe`` prints (ros2param.api.get_parameter_type_string); also the JSON "type"
TYPE_NAMES = {
    NOT_SET: "not set", BOOL: "boolean", INTEGER: "integer", DOUBLE: "double", STRING: "string",
    BYTE_ARRAY: "byte array", BOOL_ARRAY: "boolean array", INTEGER_ARRAY: "integer array",
    DOUBLE_ARRAY: "double array", STRING_ARRAY: "string array",
}

#: what ``ros2 param get`` prints before the value
VALUE_LABELS = {
    NOT_SET: "Parameter not set.", BOOL: "Boolean value is:", INTEGER: "Integer value is:",
    DOUBLE: "Double value is:", STRING: "String value is:", BYTE_ARRAY: "Byte values are:",
    BOOL_ARRAY: "Boolean values are:", INTEGER_ARRAY: "Integer values are:", DOUBLE_ARRAY: "Double values are:",
    STRING_ARRAY: "String values are:",
}

_NAME_TOKEN = r"[A-Za-z_][A-Za-z0-9_]*"
_NODE_NAME = re.compile(rf"(/{_NAME_TOKEN})+")


# --------------------------------------------------------------------------- plain conversions (no ROS)

def node_name(text: str) -> str:
    """A fully qualified node name: ``sim`` and ``/sim/`` are ``/sim``, ``robot_1/forager`` is
    ``/robot_1/forager``. An argparse type: anything else is refused in one line."""
    full = "/" + text.strip().strip("/")
    if not _NODE_NAME.fullmatch(full):
        raise argparse.ArgumentTypeError(f"not a node name: {text!r} (expected e.g. /sim or /robot_1/forager)")
    return full


def parse_value(text: str) -> tuple[int, object]:
    """(type, value) of a value typed on the command line, as ``ros2 param set`` reads it
    (rclpy.parameter.get_parameter_value): a YAML scalar or flow list. Lists must hold one type; any other
    YAML (a mapping, a mixed list, null, text YAML cannot parse) is the string as typed."""
    import yaml
    try:
        v = yaml.safe_load(text)
    except yaml.YAMLError:
        return STRING, text
    if isinstance(v, bool):
        return BOOL, v
    if isinstance(v, int):
        return INTEGER, v
    if isinstance(v, float):
        return DOUBLE, v
    if isinstance(v, str):
        return STRING, v
    if isinstance(v, list):
        if all(isinstance(x, bool) for x in v):
            return BOOL_ARRAY, v
        if all(isinstance(x, int) and not isinstance(x, bool) for x in v):
            return INTEGER_ARRAY, v
        if all(isinstance(x, float) for x in v):
            return DOUBLE_ARRAY, v
        if all(isinstance(x, str) for x in v):
            return STRING_ARRAY, v
    return STRING, text


def type_name(ptype: int) -> str:
    return TYPE_NAMES.get(ptype, f"unknown type {ptype}")


def value_text(ptype: int, value) -> str:
    """A value as ``ros2 param get`` prints it (Python's str of it; arrays as lists)."""
    if ptype in (BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY):
        return str(list(value))
    return str(value)


def get_text(ptype: int, value, hide_type: bool = False) -> str:
    """The line ``ros2 param get`` prints: ``Double value is: 5.0`` (``hide_type``: ``5.0``)."""
    if ptype == NOT_SET:
        return VALUE_LABELS[NOT_SET] if not hide_type else "None"
    if hide_type:
        return value_text(ptype, value)
    return f"{VALUE_LABELS.get(ptype, type_name(ptype) + ' value is:')} {value_text(ptype, value)}"


def json_number(x):
    """A float JSON can carry: +-inf (an open range's end) and NaN become strings, as JSON has none."""
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return x


def get_json(name: str, ptype: int, value) -> dict:
    """``get --json``: {"name", "type", "value"}; "type" as ``describe`` names it, "value" None when not set."""
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        value = [json_number(x) for x in list(value)]
    return {"name": name, "type": type_name(ptype), "value": json_number(value)}


def descriptor_dict(d) -> dict:
    """A ParameterDescriptor (any object with its fields) as plain values: the JSON of ``describe --json``."""
    def ranges(rs):
        return [{"from_value": json_number(r.from_value), "to_value": json_number(r.to_value),
                 "step": json_number(r.step)} for r in rs]
    return {
        "name": d.name, "type": type_name(d.type), "description": d.description,
        "additional_constraints": d.additional_constraints, "read_only": bool(d.read_only),
        "dynamic_typing": bool(getattr(d, "dynamic_typing", False)),
        "floating_point_range": ranges(d.floating_point_range), "integer_range": ranges(d.integer_range),
    }


def describe_text(d: dict) -> str:
    """What ``ros2 param describe`` prints for one descriptor (a :func:`descriptor_dict`)."""
    lines = [f"Parameter name: {d['name']}", f"  Type: {d['type']}"]
    if d["description"]:
        lines.append(f"  Description: {d['description']}")
    lines.append("  Constraints:")
    if d["read_only"]:
        lines.append("    Read only: true")
    if d.get("dynamic_typing"):
        lines.append("    Dynamic typing: true")
    ranges = d["floating_point_range"] + d["integer_range"]
    if ranges:
        r = ranges[0]
        lines += [f"    Min value: {r['from_value']}", f"    Max value: {r['to_value']}"]
        if r["step"]:
            lines.append(f"    Step: {r['step']}")
    if d["additional_constraints"]:
        lines.append(f"    Additional constraints: {d['additional_constraints']}")
    return "\n".join(lines)


def set_outcome(successful: bool, reason: str) -> tuple[str, int]:
    """(the line ``ros2 param set`` prints, exit status): 0 and ``Set parameter successful``, or 1 and
    ``Setting parameter failed: <the node's reason>``."""
    reason = " ".join(str(reason).split())  # one line
    if successful:
        return "Set parameter successful" + (f": {reason}" if reason else ""), 0
    return "Setting parameter failed" + (f": {reason}" if reason else " (the node gave no reason)"), 1


def full_node_names(names_and_namespaces) -> list[str]:
    """Sorted fully qualified names from ``get_node_names_and_namespaces()``'s (name, namespace) pairs."""
    return sorted({f"{ns.rstrip('/')}/{n}" for n, ns in names_and_namespaces})


def missing_service_text(node: str, service: str, timeout: float, visible: list[str]) -> str:
    """One line for a node's parameter service that never appeared: names the node and what is visible."""
    if node in visible:
        return (f"{PROG}: node {node} is running but its service {service} did not appear within {timeout:g} s "
                "(started with start_parameter_services=False?)")
    seen = ", ".join(visible) if visible else "none (is anything running on this ROS_DOMAIN_ID?)"
    return f"{PROG}: node {node} did not appear within {timeout:g} s (visible nodes: {seen})"


# --------------------------------------------------------------------------- the command line

def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("param", help="list, get, describe and set a running node's parameters, as `ros2 param` does",
                       description="List, get, describe and set the parameters of a running node through its "
                       "parameter services, printing what `ros2 param` prints (e.g. socbots param describe /sim rtf; "
                       "socbots param set /sim rtf 5). A node that does not appear within --timeout ends with one "
                       "line naming it and the visible nodes, and exit status 1.")
    verbs = p.add_subparsers(dest="param_cmd", metavar="VERB")

    def common(v, node_help="node name, e.g. /sim or /robot_1/forager (the leading / may be left out)"):
        v.add_argument("node", type=node_name, metavar="NODE", help=node_help)
        v.add_argument("--timeout", type=POSITIVE, default=DEFAULT_TIMEOUT_S,
                       help=f"seconds to wait for the node's parameter services and their answer "
                            f"(default {DEFAULT_TIMEOUT_S:g})")

    ls = verbs.add_parser("list", help="the node's parameter names, one per line",
                          description="Print the names of NODE's parameters, one per line, sorted (as ros2 param list).")
    common(ls)
    ls.add_argument("--json", action="store_true", help="print one JSON list of names")
    ls.set_defaults(func=cmd_list)

    g = verbs.add_parser("get", help="a parameter's value, as `ros2 param get` prints it",
                         description="Print NAME's value on NODE as ros2 param get does (e.g. `Double value is: 1.0`).")
    common(g)
    g.add_argument("name", metavar="NAME", help="parameter name, e.g. rtf")
    g.add_argument("--hide-type", action="store_true", help="print the value only (e.g. 1.0)")
    g.add_argument("--json", action="store_true", help='print {"name": .., "type": .., "value": ..}')
    g.set_defaults(func=cmd_get)

    d = verbs.add_parser("describe", help="a parameter's type, description, range or choices, read-only",
                         description="Print NAME's descriptor on NODE as ros2 param describe does: type, description, "
                         "constraints (read-only, min/max/step, allowed values).")
    common(d)
    d.add_argument("name", metavar="NAME", help="parameter name, e.g. rtf")
    d.add_argument("--json", action="store_true",
                   help="print the descriptor as one JSON object (name, type, description, additional_constraints, "
                        "read_only, dynamic_typing, floating_point_range, integer_range)")
    d.set_defaults(func=cmd_describe)

    s = verbs.add_parser("set", help="set a parameter on a running node, as `ros2 param set` does",
                         description="Set NAME on NODE to VALUE, read as ros2 param set reads it: a YAML scalar or "
                         "flow list (5: integer, 5.0: double, true: boolean, [1, 2]: integer array, anything else: "
                         "string). Prints `Set parameter successful`, or the node's reason for refusing it and exits 1.")
    common(s)
    s.add_argument("name", metavar="NAME", help="parameter name, e.g. rtf")
    s.add_argument("value", metavar="VALUE", help="the new value, e.g. 5, 0.5, true, hello, '[1, 2]' (a negative "
                   "value in exponent form, such as -1e3, goes after --, with the options before it: "
                   "set --timeout 2 NODE NAME -- -1e3)")
    s.add_argument("--json", action="store_true",
                   help='print {"name", "type", "value", "successful", "reason"} (type and value as sent)')
    s.set_defaults(func=cmd_set)

    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _fail(text: str) -> int:
    print(text, file=sys.stderr)
    return 1


class _Params:
    """One short-lived node calling another node's parameter services, every wait bounded by one deadline."""

    def __init__(self, session, target: str, timeout: float):
        import rclpy
        self.session = session
        self.target = target
        self.timeout = timeout
        self.deadline = time.monotonic() + timeout
        self.attempts = 0
        self.node = session.add(rclpy.create_node(OWN_NODE, context=session.context, start_parameter_services=False))

    def client(self, srv_type, verb: str):
        return self.node.create_client(srv_type, f"{self.target}/{verb}")

    def visible_nodes(self) -> list[str]:
        own = f"{self.node.get_namespace().rstrip('/')}/{self.node.get_name()}"
        return [n for n in full_node_names(self.node.get_node_names_and_namespaces()) if n != own]

    def _spin_until(self, done, until: float) -> bool:
        while not done():
            if time.monotonic() >= until:
                return bool(done())
            self.session.executor.spin_once(timeout_sec=0.05)
        return True

    def wait_ready(self, *clients) -> str | None:
        """None once every client has matched its service (``service_is_ready``), else the one-line error."""
        if self._spin_until(lambda: all(c.service_is_ready() for c in clients), self.deadline):
            return None
        missing = next((c for c in clients if not c.service_is_ready()), clients[0])  # (one may have just come)
        return missing_service_text(self.target, missing.srv_name, self.timeout, self.visible_nodes())

    def call_idempotent(self, client, request):
        """The response, sending ``request`` again every RETRY_S without one (a dropped response); None at the
        deadline."""
        self.attempts = 0
        while True:  # at least once, even when waiting for the service took all the time
            self.attempts += 1
            fut = client.call_async(request)
            if self._spin_until(fut.done, min(self.deadline, time.monotonic() + RETRY_S)):
                return fut.result()
            client.remove_pending_request(fut)
            if time.monotonic() >= self.deadline:
                return None

    def call_once(self, client, request):
        """The response, or None; it waits until the deadline, and at least ``MIN_ANSWER_S`` (a set sent late in
        the timeout still gets time for its one answer)."""
        fut = client.call_async(request)
        return fut.result() if self._spin_until(fut.done, max(self.deadline, time.monotonic() + MIN_ANSWER_S)) else None

    def no_answer(self, client) -> str:
        return (f"{PROG}: no answer from {client.srv_name} to {self.attempts} request(s) within "
                f"{self.timeout:g} s")


def _session(args):
    from msgs_json.rosutil import RosSession
    return RosSession(getattr(args, "ros_args", []), own_context=True)  # a context of its own: main() may run again


def _with_params(args, body) -> int:
    with _session(args) as session:
        return body(_Params(session, args.node, args.timeout))
    return 130  # stopped (Ctrl-C): the session swallowed it


def cmd_list(args) -> int:
    from rcl_interfaces.srv import ListParameters

    def body(P: _Params) -> int:
        c = P.client(ListParameters, "list_parameters")
        err = P.wait_ready(c)
        if err:
            return _fail(err)
        res = P.call_idempotent(c, ListParameters.Request())
        if res is None:
            return _fail(P.no_answer(c))
        names = sorted(res.result.names)
        print(json.dumps(names) if args.json else "\n".join(names))
        return 0
    return _with_params(args, body)


def _one(P: "_Params", srv_type, srv_name: str, request, field: str, args):
    """(the first item of the answer's ``field``, None) for a request about one parameter, or (None, exit status)
    after saying why there is none: no services, no answer, or no such parameter."""
    c = P.client(srv_type, srv_name)
    err = P.wait_ready(c)
    if err:
        return None, _fail(err)
    res = P.call_idempotent(c, request)
    if res is None:
        return None, _fail(P.no_answer(c))
    items = getattr(res, field)
    if not items:
        return None, _fail(f"{PROG}: node {args.node} has no parameter {args.name!r} (see: socbots param list "
                           f"{args.node})")
    return items[0], None


def cmd_get(args) -> int:
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    def body(P: _Params) -> int:
        pv, rc = _one(P, GetParameters, "get_parameters", GetParameters.Request(names=[args.name]), "values", args)
        if pv is None:
            return rc
        value = parameter_value_to_python(pv)
        print(json.dumps(get_json(args.name, pv.type, value)) if args.json else get_text(pv.type, value, args.hide_type))
        return 0
    return _with_params(args, body)


def cmd_describe(args) -> int:
    from rcl_interfaces.srv import DescribeParameters

    def body(P: _Params) -> int:
        desc, rc = _one(P, DescribeParameters, "describe_parameters", DescribeParameters.Request(names=[args.name]),
                        "descriptors", args)
        if desc is None:
            return rc
        d = descriptor_dict(desc)
        print(json.dumps(d) if args.json else describe_text(d))
        return 0
    return _with_params(args, body)


def _parameter_msg(name: str, ptype: int, value):
    from rcl_interfaces.msg import Parameter, ParameterValue
    field = {BOOL: "bool_value", INTEGER: "integer_value", DOUBLE: "double_value", STRING: "string_value",
             BOOL_ARRAY: "bool_array_value", INTEGER_ARRAY: "integer_array_value",
             DOUBLE_ARRAY: "double_array_value", STRING_ARRAY: "string_array_value"}[ptype]
    return Parameter(name=name, value=ParameterValue(type=ptype, **{field: value}))


def cmd_set(args) -> int:
    from rcl_interfaces.srv import DescribeParameters, SetParameters
    ptype, value = parse_value(args.value)

    def body(P: _Params) -> int:
        setter = P.client(SetParameters, "set_parameters")  # first: its endpoints are announced before the probe's
        probe = P.client(DescribeParameters, "describe_parameters")
        err = P.wait_ready(setter, probe)
        if err:
            return _fail(err)
        # An idempotent round trip first: once the node has answered it, it has (in practice) matched this process's
        # endpoints, so the one SetParameters request is not answered into the void. Nothing is set yet if it fails.
        described = P.call_idempotent(probe, DescribeParameters.Request(names=[args.name]))
        if described is None:
            return _fail(P.no_answer(probe) + "; nothing was set")
        res = P.call_once(setter, SetParameters.Request(parameters=[_parameter_msg(args.name, ptype, value)]))
        if res is None:
            return _fail(f"{PROG}: no answer from {setter.srv_name} within {args.timeout:g} s: the outcome is unknown "
                         f"(check with: socbots param get {args.node} {args.name})")
        result = res.results[0]
        text, rc = set_outcome(result.successful, result.reason)
        if rc and not described.descriptors:  # rclpy's reason for an undeclared name does not name it
            text += f" (node {args.node} has no parameter {args.name!r}; see: socbots param list {args.node})"
        if args.json:
            out = dict(get_json(args.name, ptype, value), successful=bool(result.successful), reason=result.reason)
            print(json.dumps(out))
        else:
            print(text, file=sys.stdout if rc == 0 else sys.stderr)
        return rc
    return _with_params(args, body)
