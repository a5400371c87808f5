"""Radio packet layouts of the foraging society (Mataric 1997), type codes 2..4.

The R2 radio carries 6-byte packets at 1 Hz per robot. Every foraging packet
folds the sender's *position and state* into bytes 1..3, so every packet a
robot hears (beacon, puck location or social outcome) refreshes the receiver's
estimate of the sender's distance and stopped/moving state; the periodic
beacon is only sent when the robot has no event packet to send.

Common prefix (all foraging layouts):

==== ======= ==========================================================
byte field   meaning
==== ======= ==========================================================
0    header  ``type << 4 | sender id`` (see :mod:`msgs_json.radio`)
1    x       sender's estimated x, m, u8 at 0.05 m (0 .. 12.75 m)
2    y       sender's estimated y, m, u8 at 0.05 m (0 .. 12.75 m)
3    state   bits 0-2 social behaviour being performed (0 none, 1 yield,
             2 proceed, 3 broadcast, 4 store); bit 3 moving; bit 4
             carrying a puck; bit 5 at home; bit 6 asleep (night)
==== ======= ==========================================================

No ROS in this module. Import it to register the layouts.
"""
from __future__ import annotations

from msgs_json.radio import Field, Layout, LAYOUTS, pack, register, unpack

POS_SCALE = 20.0  # wire units per metre (0.05 m resolution)
POS_MAX = 255 / POS_SCALE  # 12.75 m

# one source of truth for the condition and behaviour orders: the learner
from learner_nodes.social import BEHAVIOURS as SOCIAL_BEHAVIOURS, CONDITIONS  # noqa: E402

BEACON = "forage_beacon"
PUCK = "forage_puck"
SOCIAL = "forage_social"
CREDIT = "forage_credit"

_X = Field("x", "B", "sender's estimated x, m, 0.05 m steps (0..12.75 m)", POS_SCALE)
_Y = Field("y", "B", "sender's estimated y, m, 0.05 m steps (0..12.75 m)", POS_SCALE)
_STATE = Field("state", "B", "bits 0-2 social behaviour (0 none,1 yield,2 proceed,3 broadcast,4 store); "
               "bit 3 moving; bit 4 carrying; bit 5 at home; bit 6 asleep")

register(Layout(
    BEACON, 2,
    (_X, _Y, _STATE,
     Field("seq", "B", "beacon counter of the sender, mod 256"),
     Field("reinforcement", "b", "net direct reinforcement the sender received since its previous beacon "
           "(progress signals minus regress signals, clamped to -128..127)")),
    "Periodic position+state beacon; sent only in a 1 s slot with no event packet to send. Its reinforcement "
    "byte is what peers in a social interaction with the sender share as vicarious reinforcement.",
))
register(Layout(
    PUCK, 3,
    (_X, _Y, _STATE,
     Field("puck_x", "B", "x of the food the sender found, m, 0.05 m steps", POS_SCALE),
     Field("puck_y", "B", "y of the food the sender found, m, 0.05 m steps", POS_SCALE)),
    "Social behaviour 'broadcast': the location of food the sender found (condition 'receiving_message' at peers).",
))
register(Layout(
    SOCIAL, 4,
    (_X, _Y, _STATE,
     Field("episode", "B", "high nibble: condition index 0..5 (CONDITIONS order); low nibble: "
           "social behaviour index 0..3 (SOCIAL_BEHAVIOURS order), of the episode just ended"),
     Field("reinforcement", "b", "sum of the direct reinforcement the sender received for that episode, "
           "clamped to -128..127 (weighted integer units)")),
    "End of a social episode: what the sender did under which condition (observational reinforcement at peers) "
    "and the reinforcement it got for it (vicarious reinforcement at peers).",
))
register(Layout(
    CREDIT, 5,
    (_X, _Y, _STATE,
     Field("to", "B", "id of the robot whose broadcast puck location the sender used"),
     Field("outcome", "b", "+1: a puck was found at that location; -1: none was found there")),
    "Information credit: a robot that went to a stored puck location tells the robot that broadcast it how it "
    "went (the broadcaster's vicarious reinforcement).",
))


def encode_state(behaviour: str | None, moving: bool, carrying: bool, at_home: bool, asleep: bool) -> int:
    """The state byte (see the module table)."""
    code = 0 if behaviour is None else SOCIAL_BEHAVIOURS.index(behaviour) + 1
    return code | (8 if moving else 0) | (16 if carrying else 0) | (32 if at_home else 0) | (64 if asleep else 0)


def decode_state(byte: int) -> dict:
    """Inverse of :func:`encode_state`; an unknown behaviour code reads as None."""
    byte = int(byte)
    code = byte & 7
    beh = SOCIAL_BEHAVIOURS[code - 1] if 1 <= code <= len(SOCIAL_BEHAVIOURS) else None
    return {"behaviour": beh, "moving": bool(byte & 8), "carrying": bool(byte & 16),
            "at_home": bool(byte & 32), "asleep": bool(byte & 64)}


def clamp_pos(v: float) -> float:
    """Clamp a coordinate (m) into what the u8 fields carry."""
    if v != v:  # NaN
        return 0.0
    return min(max(float(v), 0.0), POS_MAX)


def encode_episode(condition: str, behaviour: str) -> int:
    return (CONDITIONS.index(condition) << 4) | SOCIAL_BEHAVIOURS.index(behaviour)


def decode_episode(byte: int) -> tuple[str, str]:
    """Raise ValueError for indices outside CONDITIONS / SOCIAL_BEHAVIOURS."""
    ci, bi = int(byte) >> 4, int(byte) & 15
    if ci >= len(CONDITIONS) or bi >= len(SOCIAL_BEHAVIOURS):
        raise ValueError(f"episode byte {byte:#04x} names no condition/behaviour")
    return CONDITIONS[ci], SOCIAL_BEHAVIOURS[bi]


def layouts() -> list[str]:
    return [BEACON, PUCK, SOCIAL, CREDIT]


__all__ = ["BEACON", "PUCK", "SOCIAL", "CREDIT", "CONDITIONS", "SOCIAL_BEHAVIOURS", "POS_SCALE", "POS_MAX",
           "encode_state", "decode_state", "encode_episode", "decode_episode", "clamp_pos", "pack", "unpack",
           "LAYOUTS", "layouts"]
