"""The 6-byte radio packet layouts.

Every packet is exactly :data:`PACKET_BYTES` bytes. Byte 0 is the header:
the high nibble is the layout's type code, the low nibble the sender's robot
id (1..15). Bytes 1..5 are the layout's fields, big-endian, packed with
:mod:`struct`. Each layout is documented byte by byte in its ``doc`` and in
the README; :func:`layouts_table` renders that table.

Every layout of the project is defined and registered in this module, so decoding never depends on what
else was imported. No ROS in this module.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Any

PACKET_BYTES = 6
MAX_SENDER = 15

__all__ = ["PACKET_BYTES", "RadioPacketError", "Layout", "Field", "LAYOUTS", "pack", "unpack", "register", "layouts_table"]


class RadioPacketError(ValueError):
    """A packet that is not exactly 6 bytes, or whose fields do not fit."""


@dataclass(frozen=True)
class Field:
    name: str
    fmt: str  # one struct code: B b H h
    doc: str
    scale: float = 1.0  # value on the wire = round(value * scale)

    @property
    def size(self) -> int:
        return struct.calcsize(">" + self.fmt)


@dataclass(frozen=True)
class Layout:
    name: str
    type_code: int  # 1..15
    fields: tuple[Field, ...]
    doc: str
    _struct: struct.Struct = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_struct", struct.Struct(">" + "".join(f.fmt for f in self.fields)))
        used = self._struct.size
        if used > PACKET_BYTES - 1:
            raise ValueError(f"layout {self.name} needs {used} payload bytes; at most {PACKET_BYTES - 1} fit")
        if not 1 <= self.type_code <= 15:
            raise ValueError("type code must be 1..15")

    @property
    def padding(self) -> int:
        return PACKET_BYTES - 1 - self._struct.size


LAYOUTS: dict[str, Layout] = {}
_BY_CODE: dict[int, Layout] = {}


def register(layout: Layout) -> Layout:
    if layout.type_code in _BY_CODE and _BY_CODE[layout.type_code].name != layout.name:
        raise ValueError(f"type code {layout.type_code} already used by {_BY_CODE[layout.type_code].name}")
    LAYOUTS[layout.name] = layout
    _BY_CODE[layout.type_code] = layout
    return layout


def _check_bytes(data: Any) -> bytes:
    if isinstance(data, (list, tuple)):
        try:
            data = bytes(data)
        except (ValueError, TypeError) as exc:
            raise RadioPacketError(f"radio packet values must be bytes 0..255: {exc}") from None
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise RadioPacketError(f"radio packet must be bytes, got {type(data).__name__}")
    data = bytes(data)
    if len(data) != PACKET_BYTES:
        raise RadioPacketError(f"radio packet must be exactly {PACKET_BYTES} bytes, got {len(data)}")
    return data


def pack(layout: str | Layout, sender: int, **values: float) -> bytes:
    """Pack one packet. Raises RadioPacketError for a missing, extra or out-of-range field."""
    lay = LAYOUTS[layout] if isinstance(layout, str) else layout
    if not isinstance(sender, int) or not 1 <= sender <= MAX_SENDER:
        raise RadioPacketError(f"sender id must be 1..{MAX_SENDER}, got {sender!r}")
    names = [f.name for f in lay.fields]
    extra = set(values) - set(names)
    missing = [n for n in names if n not in values]
    if extra or missing:
        raise RadioPacketError(f"{lay.name}: missing fields {missing}, unknown fields {sorted(extra)}")
    raw = []
    for f in lay.fields:
        v = values[f.name]
        try:
            raw.append(int(round(float(v) * f.scale)))
        except (TypeError, ValueError, OverflowError):
            raise RadioPacketError(f"{lay.name}.{f.name}: not a finite number: {v!r}") from None
    try:
        body = lay._struct.pack(*raw)
    except struct.error as exc:
        raise RadioPacketError(f"{lay.name}: a field is out of range: {exc}") from None
    out = bytes([(lay.type_code << 4) | sender]) + body + bytes(lay.padding)
    assert len(out) == PACKET_BYTES
    return out


def unpack(data: Any) -> tuple[str, int, dict[str, float]]:
    """Unpack one packet into (layout name, sender id, fields)."""
    data = _check_bytes(data)
    code, sender = data[0] >> 4, data[0] & 0x0F
    lay = _BY_CODE.get(code)
    if lay is None:
        raise RadioPacketError(f"unknown radio layout type code {code}")
    if sender == 0:
        raise RadioPacketError("sender id 0 is not a robot")
    vals = lay._struct.unpack(data[1 : 1 + lay._struct.size])
    out = {}
    for f, v in zip(lay.fields, vals):
        out[f.name] = v / f.scale if f.scale != 1.0 else v
    return lay.name, sender, out


def check_packet(data: Any) -> bytes:
    """Return the packet as bytes, or raise RadioPacketError unless exactly 6 bytes."""
    return _check_bytes(data)


def layouts_table() -> str:
    """A Markdown table of every layout, byte by byte."""
    rows = ["| layout | byte | field | type | meaning |", "|---|---|---|---|---|"]
    for lay in sorted(LAYOUTS.values(), key=lambda lay: lay.type_code):
        rows.append(f"| {lay.name} (type {lay.type_code}) | 0 | header | u8 | type {lay.type_code} << 4 \\| sender id |")
        pos = 1
        for f in lay.fields:
            span = f"{pos}" if f.size == 1 else f"{pos}-{pos + f.size - 1}"
            scale = f" (x{f.scale:g} on the wire)" if f.scale != 1.0 else ""
            typ = {"B": "u8", "b": "i8", "H": "u16", "h": "i16"}[f.fmt]
            doc = f.doc.replace("|", "\\|")
            rows.append(f"| | {span} | {f.name} | {typ} | {doc}{scale} |")
            pos += f.size
        if lay.padding:
            span = f"{pos}" if lay.padding == 1 else f"{pos}-{PACKET_BYTES - 1}"
            rows.append(f"| | {span} | padding | - | zero |")
    return "\n".join(rows)


# --------------------------------------------------------------------------- every layout, registered here

# The troupe's signal (Yanco & Stein): the leader tells its followers which signal it chose.
register(Layout(
    "signal", 1,
    (Field("signal", "B", "signal index 0..k-1 chosen by the leader"),
     Field("iteration", "B", "the leader's iteration counter, mod 256")),
    "Leader to followers: the signal for this iteration.",
))

# The test-pattern driver's heartbeat (robot_nodes.pattern_node): the graph benchmark and the integration tests.
register(Layout(
    "beacon", 15,
    (Field("seq", "H", "beacon counter, mod 65536"),
     Field("stamp_ds", "H", "sender's simulated time, tenths of a second, mod 65536")),
    "Test-pattern heartbeat (pattern driver only).",
))

# The foraging society (Mataric 1997), type codes 2..5. Every foraging packet folds the sender's position and
# state into bytes 1..3 (see msgs_json.forage_radio for the state byte and the episode byte).
FORAGE_POS_SCALE = 20.0  # wire units per metre (0.05 m resolution)
FORAGE_BEACON = "forage_beacon"
FORAGE_PUCK = "forage_puck"
FORAGE_SOCIAL = "forage_social"
FORAGE_CREDIT = "forage_credit"

_X = Field("x", "B", "sender's estimated x, m, 0.05 m steps (0..12.75 m)", FORAGE_POS_SCALE)
_Y = Field("y", "B", "sender's estimated y, m, 0.05 m steps (0..12.75 m)", FORAGE_POS_SCALE)
_STATE = Field("state", "B", "bits 0-2 social behaviour (0 none,1 yield,2 proceed,3 broadcast,4 store); "
               "bit 3 moving; bit 4 carrying; bit 5 at home; bit 6 asleep")

register(Layout(
    FORAGE_BEACON, 2,
    (_X, _Y, _STATE,
     Field("seq", "B", "beacon counter of the sender, mod 256"),
     Field("reinforcement", "b", "net direct reinforcement the sender received since its previous beacon "
           "(progress signals minus regress signals, clamped to -128..127)")),
    "Periodic position+state beacon; sent only in a 1 s slot with no event packet to send. Its reinforcement "
    "byte is what peers in a social interaction with the sender share as vicarious reinforcement.",
))
register(Layout(
    FORAGE_PUCK, 3,
    (_X, _Y, _STATE,
     Field("puck_x", "B", "x of the food the sender found, m, 0.05 m steps", FORAGE_POS_SCALE),
     Field("puck_y", "B", "y of the food the sender found, m, 0.05 m steps", FORAGE_POS_SCALE)),
    "Social behaviour 'broadcast': the location of food the sender found (condition 'receiving_message' at peers).",
))
register(Layout(
    FORAGE_SOCIAL, 4,
    (_X, _Y, _STATE,
     Field("episode", "B", "high nibble: condition index 0..5 (CONDITIONS order of msgs_json.forage_radio); low nibble: "
           "social behaviour index 0..3 (SOCIAL_BEHAVIOURS order of msgs_json.forage_radio), of the episode just ended"),
     Field("reinforcement", "b", "sum of the direct reinforcement the sender received for that episode, "
           "clamped to -128..127 (weighted integer units)")),
    "End of a social episode: what the sender did under which condition (observational reinforcement at peers) "
    "and the reinforcement it got for it (vicarious reinforcement at peers).",
))
register(Layout(
    FORAGE_CREDIT, 5,
    (_X, _Y, _STATE,
     Field("to", "B", "id of the robot whose broadcast puck location the sender used"),
     Field("outcome", "b", "+1: a puck was found at that location; -1: none was found there")),
    "Information credit: a robot that went to a stored puck location tells the robot that broadcast it how it "
    "went (the broadcaster's vicarious reinforcement).",
))

# The compositional troupe (issue 15, language_compose): one word per component of the action.
register(Layout(
    "words", 6,
    (Field("direction", "B", "direction word 0..D-1 chosen by the leader"),
     Field("speed", "B", "speed word 0..S-1 chosen by the leader"),
     Field("iteration", "B", "the leader's iteration counter, mod 256")),
    "Leader to followers: the utterance for this iteration, one word per vocabulary.",
))
