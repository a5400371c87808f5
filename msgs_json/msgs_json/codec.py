"""JSON payloads carried in std_msgs/String, validated against ``schemas/``.

One schema file per payload kind: ``schemas/<kind>.schema.json``.
:func:`encode` and :func:`decode` validate with ``jsonschema`` and raise
:class:`PayloadError`, whose message names the topic, the field and the problem.
No ROS in this module.

Where the compiled ``jsonschema-rs`` validator is installed, :func:`decode` lets it check every payload first,
and a payload it accepts is accepted (200 times faster: 1-2 us instead of about 210 us for a sensor bundle, the
most frequent payload); a payload it refuses goes to ``jsonschema``, which decides and names the field. The
error messages are therefore ``jsonschema``'s, and the fast path accepts only what ``jsonschema`` accepts as
well: a test checks that the two agree on thousands of mutated payloads of every kind. Only :func:`decode` takes
the fast path, because there the payload is parsed JSON: on other Python objects the two differ (jsonschema-rs
takes a tuple for an array), so :func:`validate` and :func:`encode` use ``jsonschema`` alone. Without
``jsonschema-rs`` (a ROS install that lacks it), or with ``SOCBOTS_VALIDATOR=jsonschema`` in the environment,
``jsonschema`` alone validates.

:func:`decode` is the one decode path for every JSON payload a node receives. It never raises
anything but PayloadError, whatever the input (wrong type, invalid UTF-8, NaN, nesting deep enough
to exhaust the interpreter's stack, megabytes of text), and refuses before parsing:

- a payload longer than ``max_bytes`` (default :data:`MAX_BYTES`, 1 MiB; environment variable
  ``SOCBOTS_MAX_PAYLOAD_BYTES``): the largest payload the graph sends, a 32-robot world snapshot,
  is about 20 kB;
- nesting deeper than ``max_depth`` (default :data:`MAX_DEPTH`, 32; ``SOCBOTS_MAX_PAYLOAD_DEPTH``):
  the deepest schema (world_snapshot) nests 4 levels.
"""
from __future__ import annotations

import json
import math
import os
import re
from functools import lru_cache
from importlib import resources
from typing import Any

import jsonschema
from jsonschema.exceptions import best_match

try:
    import jsonschema_rs
except ImportError:  # optional: jsonschema alone validates
    jsonschema_rs = None

__all__ = ["PayloadError", "encode", "decode", "validate", "kinds", "schema", "MAX_BYTES", "MAX_DEPTH"]

MAX_BYTES = int(os.environ.get("SOCBOTS_MAX_PAYLOAD_BYTES") or 1 << 20)
MAX_DEPTH = int(os.environ.get("SOCBOTS_MAX_PAYLOAD_DEPTH") or 32)


class PayloadError(ValueError):
    """A payload that is not valid JSON or does not match its schema."""

    def __init__(self, kind: str, field: str, problem: str, topic: str | None = None):
        self.kind, self.field, self.problem, self.topic = kind, field, problem, topic
        where = f"topic {topic}: " if topic else ""
        super().__init__(f"{where}{kind} payload, field '{field}': {problem}")


def kinds() -> list[str]:
    """The payload kinds that have a schema."""
    root = resources.files("msgs_json") / "schemas"
    return sorted(p.name[: -len(".schema.json")] for p in root.iterdir() if p.name.endswith(".schema.json"))


@lru_cache(maxsize=None)
def schema(kind: str) -> dict:
    path = resources.files("msgs_json") / "schemas" / f"{kind}.schema.json"
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PayloadError(kind, "(schema)", f"no schema named '{kind}'; known: {', '.join(kinds())}") from None
    return json.loads(text)


@lru_cache(maxsize=None)
def _validator(kind: str) -> jsonschema.protocols.Validator:
    s = schema(kind)
    cls = jsonschema.validators.validator_for(s)
    cls.check_schema(s)
    return cls(s, format_checker=cls.FORMAT_CHECKER)


@lru_cache(maxsize=None)
def _fast_validator(kind: str):
    """The compiled validator of ``kind``'s schema, or None (not installed, or SOCBOTS_VALIDATOR=jsonschema)."""
    if jsonschema_rs is None or os.environ.get("SOCBOTS_VALIDATOR", "").strip().lower() == "jsonschema":
        return None
    _validator(kind)  # jsonschema checks the schema itself first
    return jsonschema_rs.validator_for(schema(kind), validate_formats=True)


def _fast_accepts(kind: str, obj: Any) -> bool:
    fast = _fast_validator(kind)
    if fast is None:
        return False
    try:
        return fast.is_valid(obj)
    except Exception:  # noqa: BLE001 - what it cannot take (an int beyond 64 bits, a foreign type), jsonschema judges
        return False


def _field(path) -> str:
    parts = [str(p) for p in path]
    return ".".join(parts) if parts else "(root)"


def validate(kind: str, obj: Any, topic: str | None = None) -> Any:
    """Raise PayloadError unless ``obj`` matches the schema of ``kind``."""
    try:
        err = best_match(_validator(kind).iter_errors(obj))
    except RecursionError:
        raise PayloadError(kind, "(root)", "nested too deeply to validate", topic) from None
    if err is not None:
        field = _field(err.absolute_path)
        if err.validator == "required" and isinstance(err.instance, dict):
            missing = [r for r in err.validator_value if r not in err.instance]
            if missing:
                field = ".".join(filter(None, [_field(err.absolute_path) if err.absolute_path else "", missing[0]]))
        elif err.validator == "additionalProperties" and isinstance(err.instance, dict):
            extra = [k for k in err.instance if k not in err.schema.get("properties", {})]
            if extra:
                field = ".".join(filter(None, [_field(err.absolute_path) if err.absolute_path else "", extra[0]]))
        raise PayloadError(kind, field, err.message, topic)
    return obj


def _reject_constant(name: str):
    raise ValueError(f"{name} is not valid JSON")


def _finite_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):  # 1e999 parses to inf
        raise ValueError(f"{text} does not fit a double")
    return v


_STRUCTURE = re.compile(rb'["\\\[\]{}]')  # the only bytes that matter for nesting


def _depth_exceeds(raw: bytes, limit: int) -> bool:
    """Whether brackets outside strings nest deeper than ``limit`` (a linear scan, no recursion)."""
    depth = 0
    in_str = False
    skip = -1  # the byte after a backslash inside a string
    for m in _STRUCTURE.finditer(raw):
        i = m.start()
        if i == skip:
            continue
        c = raw[i]
        if in_str:
            if c == 0x5C:
                skip = i + 1
            elif c == 0x22:
                in_str = False
        elif c == 0x22:
            in_str = True
        elif c in (0x5B, 0x7B):
            depth += 1
            if depth > limit:
                return True
        elif c in (0x5D, 0x7D):
            depth -= 1
    return False


def decode(kind: str, text: str | bytes, topic: str | None = None, max_bytes: int | None = None,
           max_depth: int | None = None) -> Any:
    """Parse and validate one payload. NaN, Infinity and numbers beyond a double are rejected; so is anything over the size
    or depth cap (see the module docstring). Raises PayloadError and nothing else."""
    max_bytes = MAX_BYTES if max_bytes is None else int(max_bytes)
    max_depth = MAX_DEPTH if max_depth is None else int(max_depth)
    try:
        raw = text.encode("utf-8", "surrogatepass") if isinstance(text, str) else bytes(text)
    except (TypeError, ValueError) as exc:
        raise PayloadError(kind, "(root)", f"not text: {exc}", topic) from None
    if len(raw) > max_bytes:
        raise PayloadError(kind, "(root)", f"{len(raw)} bytes, over the {max_bytes}-byte cap", topic)
    if raw.count(b"[") + raw.count(b"{") > max_depth and _depth_exceeds(raw, max_depth):  # fewer openers: cannot
        raise PayloadError(kind, "(root)", f"nested deeper than {max_depth} levels", topic)
    try:
        obj = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant, parse_float=_finite_float)
    except (ValueError, TypeError, RecursionError) as exc:  # UnicodeDecodeError is a ValueError
        raise PayloadError(kind, "(root)", f"not valid JSON: {exc}", topic) from None
    if _fast_accepts(kind, obj):  # parsed JSON: what jsonschema-rs accepts, jsonschema accepts (tests/test_validators)
        return obj
    return validate(kind, obj, topic)


def _finite(obj: Any) -> bool:
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_finite(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(_finite(v) for v in obj)
    return True


def encode(kind: str, obj: Any, topic: str | None = None, validate_payload: bool = True) -> str:
    """Validate and serialise one payload (compact JSON, no NaN)."""
    if validate_payload:
        validate(kind, obj, topic)
    try:
        return json.dumps(obj, separators=(",", ":"), allow_nan=False)
    except ValueError as exc:
        raise PayloadError(kind, "(root)", f"not serialisable: {exc}", topic) from None


def stable_hash(obj: Any, length: int = 16) -> str:
    """A short hash of plain data that does not depend on key order (sha256 over sorted-key JSON; what is not JSON
    is written with str): names cache files and checkpoints by what defines them."""
    import hashlib
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:length]
