"""The embodied compositional troupe's motions and judge (no ROS).

Action (d, s) of ``socbots troupe --compose D,S`` is a direction of travel d performed in speed band s:
``DIRECTIONS[d]`` is a unit command (forward speed / ``V``, turn rate / ``W``): straight, left arc, right
arc, back; speed band s of S scales it by (s + 1) / S.  The combined action index is ``d * S + s``
(the order of ``language_compose.combinations``), which is what the learner hands the behaviour node.

The instructor judges a member's action from its motion alone (ground truth over a window of the act
phase): the measured (v / V, w / W) is matched to the nearest of the D x S commands; too little
motion is judged "no action".
"""
from __future__ import annotations

import math

from robot_nodes.troupe import measured_motion

V, W = 0.2, 0.8  # m/s, rad/s of a unit command
DIRECTIONS: list[tuple[str, float, float]] = [
    ("straight", 1.0, 0.0),
    ("left", 0.5, 1.0),
    ("right", 0.5, -1.0),
    ("back", -1.0, 0.0),
]
MAX_SPEEDS = 4


def check(d: int, s: int) -> None:
    if not 1 <= d <= len(DIRECTIONS) or not 1 <= s <= MAX_SPEEDS or d * s < 2:
        raise ValueError(f"--compose D,S needs 1 <= D <= {len(DIRECTIONS)}, 1 <= S <= {MAX_SPEEDS}, D*S >= 2; "
                         f"got {d},{s}")


def speed_factor(s: int, n_speeds: int) -> float:
    return (s + 1) / n_speeds


def motions(d: int, s: int) -> list[tuple[str, float, float]]:
    """The D x S motions as (name, forward speed m/s, turn rate rad/s), index ``di * S + si``."""
    check(d, s)
    out = []
    for di in range(d):
        name, v, w = DIRECTIONS[di]
        for si in range(s):
            f = speed_factor(si, s)
            out.append((f"{name}@{si}", f * v * V, f * w * W))
    return out


def judge_compose(samples: list[tuple[float, float, float, float]], d: int, s: int,
                  min_motion: float = 0.12) -> int | None:
    """Which of the D x S motions do (t, x, y, theta) samples show (index d * S + s)? None if barely moving."""
    m = measured_motion(samples)
    if m is None:
        return None
    v, w = m[0] / V, m[1] / W
    if math.hypot(v, w) < min_motion:
        return None
    best, best_d = None, float("inf")
    for i, (_, mv, mw) in enumerate(motions(d, s)):
        dd = math.hypot(v - mv / V, w - mw / W)
        if dd < best_d:
            best, best_d = i, dd
    return best
