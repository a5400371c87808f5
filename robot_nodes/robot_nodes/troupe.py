"""The embodied troupe's core (no ROS): the members' motions, the instructor's schedule and its judge.

Actions are physical motions commanded through cmd_vel. Action i of a language of size k is
``MOTIONS[i]``: 0 spin, 1 go straight (the paper's two actions), then left and right arcs, back
up and spin clockwise, so the embodied troupe supports k <= 6. A member performs its action for
``act_s`` simulated seconds, then undoes it (the opposite command for as long), so that it ends
about where it began and the arena never runs out.

The instructor judges each member's action from its motion over a window of the act phase:
mean forward speed and mean turn rate, matched to the nearest motion (scaled by the motion
set's largest speed and turn rate); too little motion is judged "no action".
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from learner_nodes.language import ConvergenceTracker, InputSource, Task
from msgs_json.geometry import wrap_angle

# name, forward speed m/s, turn rate rad/s
MOTIONS: list[tuple[str, float, float]] = [
    ("spin", 0.0, 1.2),
    ("straight", 0.2, 0.0),
    ("left", 0.12, 0.8),
    ("right", 0.12, -0.8),
    ("back", -0.15, 0.0),
    ("spin_right", 0.0, -1.2),
]
V_SCALE = max(abs(v) for _, v, _ in MOTIONS)
W_SCALE = max(abs(w) for _, _, w in MOTIONS)


def motion_name(action: int) -> str:
    return MOTIONS[action][0]


@dataclass
class MotionPlan:
    """A member's motion over time: act, undo, idle. ``command(t)`` gives (v, w)."""
    act_s: float = 2.0
    action: int | None = None
    start: float = 0.0
    motions: list = field(default_factory=lambda: MOTIONS)  # (name, v, w) per action (troupe_compose: D x S)

    def begin(self, action: int, t: float) -> None:
        if not 0 <= action < len(self.motions):
            raise ValueError(f"action {action} outside 0..{len(self.motions) - 1}")
        self.action, self.start = action, t

    def command(self, t: float) -> tuple[float, float]:
        if self.action is None:
            return 0.0, 0.0
        _, v, w = self.motions[self.action]
        dt = t - self.start
        if dt < self.act_s:
            return v, w
        if dt < 2 * self.act_s:
            return -v, -w
        self.action = None
        return 0.0, 0.0


def measured_motion(samples: list[tuple[float, float, float, float]]) -> tuple[float, float] | None:
    """Mean forward speed (m/s) and turn rate (rad/s) shown by (t, x, y, theta) samples (None: too few)."""
    if len(samples) < 2:
        return None
    span = samples[-1][0] - samples[0][0]
    if span <= 0:
        return None
    turn = 0.0
    fwd = 0.0
    for (ta, xa, ya, tha), (tb, xb, yb, thb) in zip(samples, samples[1:]):
        d = wrap_angle(thb - tha)
        turn += d
        fwd += (xb - xa) * math.cos(tha) + (yb - ya) * math.sin(tha)
    return fwd / span, turn / span


def judge(samples: list[tuple[float, float, float, float]], k: int, min_motion: float = 0.3) -> int | None:
    """Which of the first k motions do (t, x, y, theta) samples show? None if barely moving."""
    m = measured_motion(samples)
    if m is None:
        return None
    v, w = m
    if math.hypot(v / V_SCALE, w / W_SCALE) < min_motion:
        return None
    best, best_d = None, float("inf")
    for i, (_, mv, mw) in enumerate(MOTIONS[:k]):
        dd = math.hypot((v - mv) / V_SCALE, (w - mw) / W_SCALE)
        if dd < best_d:
            best, best_d = i, dd
    return best


@dataclass
class InstructorSchedule:
    """The instructor's iteration timing, in simulated seconds from the IR signal.

    ``judge_from``..``judge_to``: the window over which motions are judged (inside every
    member's act phase, allowing for the radio's latency); ``period``: IR to next IR (the act
    and undo phases must be over, and the IR channel is rate-limited).
    """
    judge_from: float = 0.7
    judge_to: float = 1.9
    reinforce_at: float = 2.0
    period: float = 4.6


@dataclass
class InstructorCore:
    """Inputs, judging and reinforcement for one embodied run; fed ground-truth samples."""
    k: int
    members: list[int]
    source: InputSource
    tracker: ConvergenceTracker
    task: Task
    schedule: InstructorSchedule = field(default_factory=InstructorSchedule)
    iteration: int = 0
    current: int | None = None
    t_ir: float | None = None
    samples: dict = field(default_factory=dict)
    dialect: dict = field(default_factory=dict)
    history: list = field(default_factory=list)
    judge_fn: Any = None  # samples -> action or None (default: ``judge`` over the first k motions)

    def next_input(self, u: float) -> int:
        t = self.tracker.test_input()
        return t if t is not None else self.source.next(u)

    def start(self, inp: int, t: float) -> None:
        self.current, self.t_ir = inp, t
        self.samples = {m: [] for m in self.members}

    def observe(self, member: int, t: float, x: float, y: float, theta: float) -> None:
        if self.t_ir is None:
            return
        if self.t_ir + self.schedule.judge_from <= t <= self.t_ir + self.schedule.judge_to:
            self.samples[member].append((t, x, y, theta))

    def finish(self, signal: int | None = None) -> dict:
        """Judge every member; returns the iteration's record (reward 1 only if all were right)."""
        want = self.task.actions[self.current]
        acts = [judge(self.samples[m], self.k) if self.judge_fn is None else self.judge_fn(self.samples[m])
                for m in self.members]
        reward = int(all(a == w for a, w in zip(acts, want)))
        verifying = self.tracker.verifying
        if verifying and signal is not None:
            self.dialect[self.current] = signal
        self.tracker.record(self.current, bool(reward))
        self.iteration += 1
        rec = {"iteration": self.iteration, "t_ir": self.t_ir, "input": self.current, "want": list(want), "judged": acts,
               "reward": reward, "phase": "verify" if verifying else "learn", "signal": signal}
        self.history.append(rec)
        self.t_ir = None
        return rec
