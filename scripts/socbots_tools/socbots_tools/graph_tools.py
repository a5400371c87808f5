"""``socbots topics`` and ``socbots echo``: monitoring without the ros2 command line.

``echo`` finds a topic's type from the graph, subscribes with a QoS that matches
its publishers, and prints each message exactly as ``ros2 topic echo`` does
(:mod:`msgs_json.rosyaml`, the rules of rosidl_runtime_py's convert module).
``--json`` prints one JSON object per line instead, JSON payloads of std_msgs/String parsed, in full unless
``--truncate-length`` is given; ``--no-arr``, ``--no-str`` and ``--truncate-length`` shorten it as they shorten
the YAML. A topic that does not appear within ``--timeout`` ends with a message naming it and exit status 1.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from socbots_tools.argtypes import POSITIVE, integer, number

DEFAULT_TIMEOUT_S = 10.0
DEFAULT_TRUNCATE_LENGTH = 128  # as ros2 topic echo (msgs_json.rosyaml)
#: `socbots topics`: the longest it waits for discovery to settle after --wait, s
SETTLE_LIMIT_S = 10.0
#: `socbots echo`: still running this long after --timeout without a message (or after its last one, stopping): stuck
ECHO_STUCK_S = 15.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("topics", help="list topics with types, publisher/subscriber counts, optionally rates",
                       description="List the graph's topics: name, type, publishers, subscribers; --hz also measures "
                       "each topic's rate over --window seconds.")
    p.add_argument("--hz", action="store_true", help="measure each topic's message rate (wall-clock Hz)")
    p.add_argument("--window", type=POSITIVE, default=3.0, help="seconds to measure rates over (default 3)")
    p.add_argument("--wait", type=number(0.0), default=1.5,
                   help="seconds to listen before the first look at the graph (default 1.5)")
    p.add_argument("--settle", type=number(0.0), default=1.0,
                   help="then list once the topics and their counts have not changed for this long, at most "
                        f"{SETTLE_LIMIT_S:g} s more (a note says when they still changed); 0: list at once "
                        "(default 1.0)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(func=cmd_topics)

    e = sub.add_parser("echo", help="print the messages on a topic, as `ros2 topic echo` does",
                       description="Print the messages on TOPIC exactly as `ros2 topic echo` does (YAML, `---` after "
                       "each; strings, bytes and arrays cut at --truncate-length). --json prints one JSON object per "
                       "line instead.")
    e.add_argument("topic", help="topic name, e.g. /clock or /robot_1/sensors")
    e.add_argument("--once", action="store_true", help="print one message and exit")
    e.add_argument("--count", type=integer(0), default=0, help="exit after N messages (default: run until Ctrl-C)")
    e.add_argument("--field", default=None, metavar="A.B",
                   help="print only this field ('.' selects sub-fields), e.g. --field pose.pose.position")
    e.add_argument("--full-length", "-f", action="store_true", help="do not truncate strings, bytes and arrays")
    e.add_argument("--truncate-length", "-l", type=integer(0), default=None,
                   help=f"cut strings, bytes and arrays after this many elements (default {DEFAULT_TRUNCATE_LENGTH}; "
                        "with --json: not cut unless given, a JSON payload is cut after it is parsed)")
    e.add_argument("--no-arr", action="store_true", help="do not print array fields of messages (also with --json)")
    e.add_argument("--no-str", action="store_true", help="do not print string fields of messages (also with --json)")
    e.add_argument("--flow-style", action="store_true", help="YAML flow style")
    e.add_argument("--json", action="store_true",
                   help="one JSON object per line: {topic, type, received, message}, received being the wall-clock Unix "
                   "time (s) it arrived; a "
                   "std_msgs/String holding JSON has its payload parsed in message.data; with --field, message is "
                   "that field's value")
    e.add_argument("--timeout", type=POSITIVE, default=DEFAULT_TIMEOUT_S,
                   help=f"seconds to wait for the topic and its first message (default {DEFAULT_TIMEOUT_S:g})")
    e.add_argument("--type", dest="type_name", default=None,
                   help="message type (e.g. std_msgs/msg/String) if the topic has no publisher yet")
    e.set_defaults(func=cmd_echo)


def _json_payload(text: str):
    if not text or text[0] not in "{[":
        return None
    try:  # echo prints any String; a payload too deep for json (RecursionError) is printed as text
        return json.loads(text)
    except (ValueError, RecursionError):
        return None


def json_message(value, type_name: str, cut: int | None = None, no_arr: bool = False, no_str: bool = False,
                 field_type=None):
    """``message`` of ``echo --json``: ``value`` as JSON values, a std_msgs/String's JSON payload parsed.

    ``value`` is a message of type ``type_name``, or (``field_type``: its rosidl type, see :func:`field_type`)
    the field ``--field`` selected. ``cut`` (``--truncate-length``), ``no_arr`` and ``no_str`` shorten strings,
    bytes and arrays as the YAML output does (:mod:`msgs_json.rosyaml`; bytes then become characters, as there),
    a parsed payload's strings and lists after parsing."""
    from msgs_json.rosutil import message_to_dict
    from msgs_json.rosyaml import convert_value, to_ordereddict
    if field_type is None and type_name == "std_msgs/msg/String" and not no_str:
        payload = _json_payload(value.data)
        if payload is not None:
            return {"data": payload if cut is None else convert_value(payload, None, cut)}
    if cut is None and not no_arr and not no_str:
        return message_to_dict(value)
    if hasattr(value, "get_fields_and_field_types"):
        return to_ordereddict(value, cut, no_arr, no_str)
    return convert_value(value, field_type, cut, no_arr, no_str)


def field_type(msg, path: str):
    """The rosidl type of the field at ``path`` (``--field a.b``, valid for ``msg``: see rosyaml.select_field)."""
    *parents, last = [p for p in path.split(".") if p]
    for p in parents:
        msg = getattr(msg, p)
    return msg.SLOT_TYPES[list(msg.get_fields_and_field_types()).index(last)]


def _wait_for_type(node, executor, topic: str, deadline: float):
    while time.monotonic() < deadline:
        for name, types in node.get_topic_names_and_types():
            if name == topic and types:
                return types[0]
        executor.spin_once(timeout_sec=0.05)
    return None


def cmd_echo(args) -> int:
    """``--timeout`` is a hard bound: an echo still without a message ``ECHO_STUCK_S`` after it (stuck in DDS: its
    set-up or a wait), or still stopping that long after its last message, prints every thread's stack on stderr
    and exits 1 (faulthandler's watchdog runs without the GIL) instead of hanging."""
    import faulthandler
    faulthandler.dump_traceback_later(args.timeout + ECHO_STUCK_S, exit=True)
    try:
        return _echo(args)
    finally:
        faulthandler.cancel_dump_traceback_later()


def _echo(args) -> int:
    import faulthandler

    from msgs_json.rosutil import RosSession, message_class, qos_for_subscribing
    from msgs_json.rosyaml import echo_text, select_field
    import rclpy

    topic = args.topic if args.topic.startswith("/") else "/" + args.topic
    limit = 1 if args.once else max(0, args.count)
    received = 0
    with RosSession(getattr(args, "ros_args", [])) as session:  # Ctrl-C or an external shutdown: a clean stop
        node = session.add(rclpy.create_node("socbots_echo", context=session.context, start_parameter_services=False))
        deadline = time.monotonic() + args.timeout
        type_name = args.type_name or _wait_for_type(node, session.executor, topic, deadline)
        if type_name is None:
            print(f"socbots echo: topic {topic} did not appear within {args.timeout:g} s "
                  f"(known topics: {', '.join(sorted(n for n, _ in node.get_topic_names_and_types()))})",
                  file=sys.stderr)
            return 1
        try:
            cls = message_class(type_name)
        except ValueError as exc:
            print(f"socbots echo: {exc}", file=sys.stderr)
            return 1

        if args.full_length:
            cut = None
        elif args.truncate_length is not None:
            cut = args.truncate_length
        else:  # ros2 topic echo's default for YAML; JSON is whole unless asked
            cut = None if args.json else DEFAULT_TRUNCATE_LENGTH
        selected_type = None
        if args.field is not None:
            try:
                select_field(cls(), args.field)
            except ValueError as exc:
                print(f"socbots echo: {exc} (type {type_name})", file=sys.stderr)
                return 1
            selected_type = field_type(cls(), args.field)

        def on_msg(msg):
            nonlocal received
            if limit and received >= limit:
                return
            if received == 0:
                faulthandler.cancel_dump_traceback_later()  # messages flow: run on (--count 0: until Ctrl-C)
            received += 1
            value = msg if args.field is None else select_field(msg, args.field)
            if args.json:
                data = json_message(value, type_name, cut, args.no_arr, args.no_str, selected_type)
                print(json.dumps({"topic": topic, "type": type_name, "received": time.time(), "message": data}),
                      flush=True)
            else:
                print(echo_text(value, cut, args.no_arr, args.no_str, args.flow_style), end="", flush=True)

        node.create_subscription(cls, topic, on_msg, qos_for_subscribing(node, topic))
        while not limit or received < limit:
            session.executor.spin_once(timeout_sec=0.1)
            if received == 0 and time.monotonic() > deadline:
                print(f"socbots echo: no message on {topic} ({type_name}) within {args.timeout:g} s", file=sys.stderr)
                return 1
        faulthandler.dump_traceback_later(ECHO_STUCK_S, exit=True)  # the teardown, after the last message
    return 0


def settle(look, spin, quiet_s: float, limit_s: float, clock=time.monotonic):
    """(what ``look()`` returns once it has not changed for ``quiet_s``, whether it settled): ``spin()`` between
    looks, for at most ``limit_s``; ``quiet_s`` 0 takes the first look."""
    seen = look()
    now = clock()
    changed, limit = now, now + limit_s
    while now - changed < quiet_s and now < limit:
        spin()
        now = clock()
        again = look()
        if again != seen:
            seen, changed = again, now
    return seen, now - changed >= quiet_s


def _topic_rows(node) -> list[dict]:
    """The graph as this node sees it now: per topic its type and the publishers and subscribers of other nodes."""
    own = {"/parameter_events", "/rosout"}
    rows = []
    for name, types in sorted(node.get_topic_names_and_types()):
        pubs = [i for i in node.get_publishers_info_by_topic(name) if i.node_name != "socbots_topics"]
        subs = [i for i in node.get_subscriptions_info_by_topic(name) if i.node_name != "socbots_topics"]
        if name in own and not pubs and not subs:
            continue
        rows.append({"name": name, "type": types[0] if types else "", "publishers": len(pubs),
                     "subscribers": len(subs)})
    return rows


def cmd_topics(args) -> int:
    from msgs_json.rosutil import RosSession, message_class, qos_for_subscribing
    import rclpy

    session = RosSession(getattr(args, "ros_args", [])).open()
    node = session.add(rclpy.create_node("socbots_topics", context=session.context, start_parameter_services=False))
    try:
        end = time.monotonic() + args.wait
        while time.monotonic() < end:
            session.executor.spin_once(timeout_sec=0.05)
        # discovery on a loaded machine can take seconds: list once the graph has stopped changing
        rows, settled = settle(lambda: _topic_rows(node), lambda: session.executor.spin_once(timeout_sec=0.05),
                               args.settle, SETTLE_LIMIT_S)
        if not settled:
            print(f"socbots topics: note: the graph still changed {SETTLE_LIMIT_S:g} s after --wait; the counts "
                  "may be incomplete", file=sys.stderr)
        if args.hz:
            counts: dict[str, int] = {}
            subs = []
            for r in rows:
                try:
                    cls = message_class(r["type"])
                except ValueError:
                    continue
                counts[r["name"]] = 0

                def cb(_msg, n=r["name"]):
                    counts[n] += 1
                subs.append(node.create_subscription(cls, r["name"], cb, qos_for_subscribing(node, r["name"], 100)))
            t0 = time.monotonic()
            while time.monotonic() - t0 < args.window:
                session.executor.spin_once(timeout_sec=0.02)
            span = time.monotonic() - t0
            for r in rows:
                if r["name"] in counts:
                    r["hz"] = round(counts[r["name"]] / span, 2)
        if args.json:
            print(json.dumps({"topics": rows}))
        else:
            if not rows:
                print("no topics (is anything running on this ROS_DOMAIN_ID?)", file=sys.stderr)
            w = max([len(r["name"]) for r in rows] + [5])
            tw = max([len(r["type"]) for r in rows] + [4])
            head = f"{'topic':<{w}}  {'type':<{tw}}  pubs  subs" + ("      hz" if args.hz else "")
            print(head)
            for r in rows:
                line = f"{r['name']:<{w}}  {r['type']:<{tw}}  {r['publishers']:>4}  {r['subscribers']:>4}"
                if args.hz:
                    line += f"  {r.get('hz', float('nan')):>6.1f}"
                print(line)
        return 0
    finally:
        session.close()
