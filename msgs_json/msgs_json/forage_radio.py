"""The foraging society's radio vocabulary (Mataric 1997): the condition and behaviour orders, the state byte.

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

The layouts themselves are registered in :mod:`msgs_json.radio`. No ROS in this module.
"""
from __future__ import annotations

from msgs_json.radio import FORAGE_BEACON as BEACON
from msgs_json.radio import FORAGE_CREDIT as CREDIT
from msgs_json.radio import FORAGE_POS_SCALE as POS_SCALE
from msgs_json.radio import FORAGE_PUCK as PUCK
from msgs_json.radio import FORAGE_SOCIAL as SOCIAL
from msgs_json.radio import LAYOUTS, pack, unpack

POS_MAX = 255 / POS_SCALE  # 12.75 m

#: the six social conditions and four social behaviours, in the order the episode byte carries them
CONDITIONS: tuple[str, ...] = ("finding_food", "receiving_message", "near_stopped", "near_moving",
                               "too_near_stopped", "too_near_moving")
SOCIAL_BEHAVIOURS: tuple[str, ...] = ("yield", "proceed", "broadcast", "store")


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


__all__ = ["BEACON", "PUCK", "SOCIAL", "CREDIT", "CONDITIONS", "SOCIAL_BEHAVIOURS", "POS_SCALE", "POS_MAX",
           "encode_state", "decode_state", "encode_episode", "decode_episode", "clamp_pos", "pack", "unpack",
           "LAYOUTS"]
