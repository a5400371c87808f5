"""ROS parameters the ROS way, for every node of the graph.

- :class:`Param`: one parameter's default, description, allowed range or choices, and whether it may
  change at run time (``live``); everything else is read-only once the node runs.
- :func:`declare_params`: declare a dict of them with a ``ParameterDescriptor`` each (description,
  ``FloatingPointRange`` / ``IntegerRange``, ``read_only``), accept an integer for a float parameter
  (``-p rtf:=2``, a params file's ``rtf: 2``, ``ros2 param set /sim rtf 5``), and check ranges and
  choices with one-line errors. Returns a dict that follows live changes.
- :func:`declare_dataclass`: every field of a core's params dataclass as a (read-only) parameter with
  the core's default; its description is the field's trailing comment (or ``metadata["doc"]``), its
  range ``metadata["range"]`` when the field gives one.
- :class:`ParameterError`: a bad value at start-up; entry points print it as one line and exit 2.

Defaults set in code are *defaults*: the command line and params files always win (a node's
``parameter_overrides`` are only for tests and callers that mean to override).
"""
from __future__ import annotations

import dataclasses
import inspect
import math
import re
from collections.abc import Mapping
from typing import Any, Callable


class ParameterError(ValueError):
    """A parameter value that the node cannot use: the message names the parameter and what it accepts."""


@dataclasses.dataclass(frozen=True)
class Param:
    default: Any
    description: str
    min: float | int | None = None
    max: float | int | None = None
    live: bool = False  # may change while the node runs (an on-set callback applies it)
    choices: tuple = ()

    def allowed(self) -> str:
        """What the parameter accepts, for errors and the README (``''`` if anything of its type)."""
        if self.choices:
            return "one of " + ", ".join(map(str, self.choices))
        if self.min is None and self.max is None:
            return ""
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        return f"[{lo}, {hi}]"


def as_param(spec) -> Param:
    """A :class:`Param`, also from the older ``(default, description)`` pair (read-only, no range)."""
    return spec if isinstance(spec, Param) else Param(*spec)


def _ros_value(v):
    if isinstance(v, tuple):
        return [float(x) for x in v]
    return v


def _type_name(v) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return "float"
    if isinstance(v, str):
        return "string"
    if isinstance(v, (list, tuple)):
        return "list of floats"
    return type(v).__name__


def coerce(name: str, value, spec: Param):
    """``value`` as the type of ``spec.default`` (an integer is a float where a float is wanted), checked
    against the range or choices; raises :class:`ParameterError` naming the parameter."""
    d = _ros_value(spec.default)
    want = _type_name(d)
    v = value
    if isinstance(d, float) and isinstance(v, int) and not isinstance(v, bool):
        v = float(v)
    elif isinstance(d, list) and isinstance(v, (list, tuple, bytes)) and not isinstance(v, str):
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            v = [float(x) for x in v]
    if hasattr(v, "tolist"):  # array.array from a parameter message
        v = [float(x) for x in v.tolist()]
    ok = (isinstance(v, bool) == isinstance(d, bool)) and (
        isinstance(v, type(d)) or (isinstance(d, list) and isinstance(v, list)))
    if not ok:
        raise ParameterError(f"parameter {name}: expected a {want}, got {value!r}"
                             + (f" (allowed: {spec.allowed()})" if spec.allowed() else ""))
    if isinstance(v, float) and not math.isfinite(v) and (spec.min is not None or spec.max is not None):
        raise ParameterError(f"parameter {name}: {v!r} is outside the allowed range {spec.allowed()}")
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        if (spec.min is not None and v < spec.min) or (spec.max is not None and v > spec.max):
            raise ParameterError(f"parameter {name}: {v!r} is outside the allowed range {spec.allowed()}")
    if spec.choices and v not in spec.choices:
        raise ParameterError(f"parameter {name}: {v!r} is not {spec.allowed()}")
    return v


def descriptor(name: str, spec: Param):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    d = ParameterDescriptor(name=name, description=spec.description, read_only=not spec.live)
    default = _ros_value(spec.default)
    if spec.choices:
        d.additional_constraints = spec.allowed()
    if spec.min is not None or spec.max is not None:
        if isinstance(default, float):
            d.floating_point_range = [FloatingPointRange(
                from_value=float(-math.inf if spec.min is None else spec.min),
                to_value=float(math.inf if spec.max is None else spec.max), step=0.0)]
        elif isinstance(default, int) and not isinstance(default, bool):
            d.integer_range = [IntegerRange(from_value=int(-2**63 if spec.min is None else spec.min),
                                            to_value=int(2**63 - 1 if spec.max is None else spec.max), step=1)]
    return d


def _install_callbacks(node) -> dict:
    """The node's registry of SocBots parameters, with the pre-set, on-set and post-set callbacks (once)."""
    reg = getattr(node, "_socbots_params", None)
    if reg is not None:
        return reg
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.parameter import Parameter
    reg = node._socbots_params = {"specs": {}, "values": {}, "on_change": {}}

    def pre_set(params):  # ros2 param set /sim rtf 5: an integer for a float parameter
        out = []
        for p in params:
            spec = reg["specs"].get(p.name)
            if spec is not None and isinstance(spec.default, float) and p.type_ == Parameter.Type.INTEGER:
                p = Parameter(p.name, value=float(p.value))
            out.append(p)
        return out

    def on_set(params):
        for p in params:
            spec = reg["specs"].get(p.name)
            if spec is None or p.name not in reg["values"]:  # not ours, or being declared
                continue
            try:
                coerce(p.name, p.value, spec)
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def post_set(params):
        for p in params:
            if p.name in reg["values"]:
                old = reg["values"][p.name]
                reg["values"][p.name] = coerce(p.name, p.value, reg["specs"][p.name])
                cb = reg["on_change"].get(p.name)
                if cb is not None and old != reg["values"][p.name]:
                    cb(p.name, reg["values"][p.name])

    node.add_pre_set_parameters_callback(pre_set)
    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)
    return reg


def declare_params(node, specs: dict[str, Param], prefix: str = "",
                   on_change: Callable[[str, Any], None] | None = None) -> dict:
    """Declare every ``specs`` entry on ``node``; return {name: value} (kept up to date for live ones).

    The value comes from the command line / params file / ``parameter_overrides`` if given there,
    else the default. ``on_change(name, value)`` runs after a live parameter changed.
    """
    from rclpy.parameter import Parameter
    reg = _install_callbacks(node)
    values: dict[str, Any] = {}
    specs = {k: as_param(v) for k, v in specs.items()}
    for short, spec in specs.items():
        name = prefix + short
        over = node._parameter_overrides.get(name)  # rclpy keeps the command line's and params files' here
        if over is not None:
            node._parameter_overrides[name] = Parameter(name, value=coerce(name, over.value, spec))
        else:
            coerce(name, _ros_value(spec.default), spec)  # a default outside its own range is a bug
        reg["specs"][name] = spec
        value = node.declare_parameter(name, _ros_value(spec.default), descriptor(name, spec)).value
        value = coerce(name, value, spec)
        reg["values"][name] = value
        if on_change is not None and spec.live:
            reg["on_change"][name] = on_change
        values[short] = value
    return _LiveView(reg["values"], prefix, list(specs))


class _LiveView(Mapping):
    """{short name: current value} of one declare_params call, reading the node's live values."""

    def __init__(self, source: dict, prefix: str, names: list[str]):
        self._source = source
        self._full = {n: prefix + n for n in names}  # short -> full name, in declaration order

    def __getitem__(self, k):
        return self._source[self._full[k]]

    def __iter__(self):
        return iter(self._full)

    def __len__(self):
        return len(self._full)


def field_docs(cls) -> dict:
    """The trailing comment of each dataclass field line, as its meaning."""
    docs = {}
    try:
        src = inspect.getsource(cls)
    except (OSError, TypeError):
        return docs
    for line in src.splitlines():
        m = re.match(r"\s+(\w+):[^=]+=.*?#\s*(.*)$", line)
        if m:
            docs[m.group(1)] = m.group(2).strip()
    return docs


def dataclass_specs(cls, defaults=None) -> dict[str, Param]:
    """One read-only :class:`Param` per field of ``cls``: default from ``defaults`` (an instance) or the
    class, description from ``metadata["doc"]`` or the field's comment, range from ``metadata["range"]``."""
    base = defaults if defaults is not None else cls()
    docs = field_docs(cls)
    out = {}
    for f in dataclasses.fields(cls):
        lo, hi = f.metadata.get("range", (None, None))
        choices = tuple(f.metadata.get("choices", ()))
        out[f.name] = Param(getattr(base, f.name), f.metadata.get("doc", docs.get(f.name, f.name)),
                            min=lo, max=hi, choices=choices)
    return out


def declare_dataclass(node, cls, defaults=None, prefix: str = ""):
    """Declare one ROS parameter per field of ``cls`` (defaults: an instance); return an instance
    built from the parameters' values (types as in the dataclass; lists become tuples)."""
    base = defaults if defaults is not None else cls()
    values = declare_params(node, dataclass_specs(cls, base), prefix)
    kw = {}
    for f in dataclasses.fields(cls):
        value = values[f.name]
        if isinstance(getattr(base, f.name), tuple):
            value = tuple(value)
        kw[f.name] = value
    try:
        return cls(**kw)
    except (ValueError, TypeError) as exc:  # the core's own consistency checks (e.g. weights summing to 1)
        raise ParameterError(f"parameters of {cls.__name__}: {exc}") from None


def table(cls, defaults=None) -> list[tuple[str, object]]:
    """(name, default) of every field, for documentation."""
    base = defaults if defaults is not None else cls()
    return [(f.name, _ros_value(getattr(base, f.name))) for f in dataclasses.fields(cls)]
