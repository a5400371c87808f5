"""Messages as ``ros2 topic echo`` prints them (rosidl_runtime_py is not installable here).

A reimplementation of the rules of ``rosidl_runtime_py.convert`` (``message_to_ordereddict``,
``message_to_yaml``; ros2/rosidl_runtime_py, Copyright Open Source Robotics Foundation, Apache-2.0)
and of ``ros2 topic echo``'s output (ros2/ros2cli ``ros2topic/verb/echo.py``):

- fields in ``.msg`` order; a ``bytes`` value (a ``byte`` field, or ``byte[]`` items) becomes the
  string of its characters, ``chr`` of each byte; strings, bytes and sequences longer than
  ``truncate_length`` (``ros2 topic echo``'s default: 128) are cut there and end in ``...``;
- lists, tuples, ``array.array`` and numpy arrays become lists (tuples stay tuples); numpy scalars
  become Python scalars; ``--no-arr`` / ``--no-str`` abbreviate as ``<sequence type: T, length: N>``,
  ``<array type: T[N]>``, ``<string length: <N>>``;
- YAML from PyYAML's default dumper with the mapping order kept, ``allow_unicode``, no line width
  limit, block style unless ``flow_style``; each message is followed by ``---``; a selected field
  (``--field a.b``) that is not a message is printed with ``print(value)``.
"""
from __future__ import annotations

import array
import sys
from collections import OrderedDict
from typing import Any

import numpy
import yaml

DEFAULT_TRUNCATE_LENGTH = 128  # ros2 topic echo's default


class _Dumper(yaml.Dumper):
    """PyYAML's default dumper, with an OrderedDict written as a plain mapping in its order."""


def _represent_ordereddict(dumper, data):
    return yaml.nodes.MappingNode("tag:yaml.org,2002:map",
                                  [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()])


_Dumper.add_representer(OrderedDict, _represent_ordereddict)


def _type_name(t) -> str:
    import rosidl_parser.definition as d
    if isinstance(t, d.BasicType):
        return t.typename
    if isinstance(t, d.AbstractString):
        return "string"
    if isinstance(t, d.AbstractWString):
        return "wstring"
    if isinstance(t, d.NamedType):
        return t.name
    if isinstance(t, d.NamespacedType):
        return "/".join(t.namespaced_name())
    return "unknown"


def _abbreviated(value, field_type) -> str:
    import rosidl_parser.definition as d
    name = _type_name(field_type.value_type)
    if isinstance(field_type, d.Array):
        return f"<array type: {name}[{field_type.size}]>"
    if isinstance(field_type, d.BoundedSequence):
        return f"<sequence type: {name}[{field_type.maximum_size}], length: {len(value)}>"
    if isinstance(field_type, d.UnboundedSequence):
        return f"<sequence type: {name}, length: {len(value)}>"
    return "unknown"


def to_ordereddict(msg: Any, truncate_length: int | None = None, no_arr: bool = False,
                   no_str: bool = False) -> OrderedDict:
    out = OrderedDict()
    for name, field_type in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES):
        out[name] = convert_value(getattr(msg, name, None), field_type, truncate_length, no_arr, no_str)
    return out


def convert_value(value, field_type=None, truncate_length: int | None = None, no_arr: bool = False,
                  no_str: bool = False):
    cut = truncate_length
    if isinstance(value, bytes):
        chars = value if cut is None or len(value) <= cut else value[:cut]
        text = "".join(chr(c) for c in chars)
        return text + "..." if len(chars) < len(value) else text
    if isinstance(value, str):
        if no_str:
            return f"<string length: <{len(value)}>>"
        return value[:cut] + "..." if cut is not None and len(value) > cut else value
    if isinstance(value, (list, tuple, array.array, numpy.ndarray)):
        kind = tuple if isinstance(value, tuple) else list
        if no_arr and field_type is not None:
            return _abbreviated(value, field_type)
        items = list(value) if cut is None or len(value) <= cut else list(value[:cut])
        conv = [convert_value(v, None, cut, no_arr, no_str) for v in items]
        if len(items) < len(value):
            conv.append("...")
        return kind(conv)
    if isinstance(value, dict):
        return type(value)((convert_value(k), convert_value(v, None, cut, no_arr, no_str)) for k, v in value.items())
    if isinstance(value, numpy.number):
        return value.item()
    if isinstance(value, (bool, float, int)) or value is None:
        return value
    return to_ordereddict(value, cut, no_arr, no_str)  # a nested message


def message_to_yaml(msg: Any, truncate_length: int | None = None, no_arr: bool = False, no_str: bool = False,
                    flow_style: bool = False) -> str:
    return yaml.dump(to_ordereddict(msg, truncate_length, no_arr, no_str), Dumper=_Dumper, allow_unicode=True,
                     width=sys.maxsize, default_flow_style=flow_style)


def select_field(msg: Any, path: str):
    """``--field pose.pose.position``: the value at that path; ValueError naming a missing field."""
    parts = [p for p in path.split(".") if p]
    if not parts:
        raise ValueError(f"invalid field value {path!r}")
    value = msg
    for p in parts:
        if not hasattr(value, "get_fields_and_field_types") or p not in value.get_fields_and_field_types():
            raise ValueError(f"invalid field {path!r}: {type(value).__name__} has no field {p!r}")
        value = getattr(value, p)
    return value


def echo_text(value: Any, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH, no_arr: bool = False,
              no_str: bool = False, flow_style: bool = False) -> str:
    """What ``ros2 topic echo`` prints for one message (or one selected field), ``---`` included."""
    if not hasattr(value, "__slots__"):
        return f"{value}\n---\n"
    return message_to_yaml(value, truncate_length, no_arr, no_str, flow_style) + "---\n"
