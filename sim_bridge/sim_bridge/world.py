"""The headless SocBots world: arena, R2 robots, pucks, radio, instructor IR, day/night.

No ROS here: the sim node is a thin wrapper that turns ROS messages into calls on
:class:`World` and publishes what :meth:`World.step` returns.

Model (SI units: m, s, kg, N, A, V, rad; x forward, angles counter-clockwise):

- **Arena** (Mataric 1997 Fig. 2): a walled rectangle, a home region large enough for
  every robot to park, one cluster of pucks elsewhere. Loaded from a config validated
  against ``msgs_json/schemas/arena_config.schema.json`` (every default is documented there).
- **R2 base**: a disc (radius 0.15 m, 3 kg by default; the paper gives no dimensions, these
  are documented choices) driven like a differential-drive base. Each robot has a kinematic
  *control body* joined to it by a pivot joint and a gear joint with ``max_bias = 0`` and a
  finite ``max_force`` (``robot.drive_max_force`` N, ``robot.drive_max_torque`` N m; the pymunk
  "tank" idiom): the joints track the commanded linear/angular velocity with limited
  traction and no sideways slip, so a robot that pushes a wall or another robot stalls, and
  its motor currents rise. Commands are clamped to the speed limits and ramped at the
  acceleration limits every physics step. Robots never sleep; idle pucks do (pymunk
  sleeping), which removes most of their physics cost.
- **Gripper**: two fingers ahead of the base that open/close (encoder ``position`` 1 open
  .. 0 closed) and lift/lower (``height`` 0 down .. 1 up), at finite speeds. Closing while a
  puck lies between the fingers grasps it with a force-limited :class:`pymunk.PivotJoint`
  (``max_force`` = ``gripper.grasp_max_force``), not friction; lifting carries it (it no
  longer collides with floor pucks and loses its floor friction); opening releases it. A
  held puck pulled further than ``slip_tolerance`` from its grasp point is lost. The finger
  collision shapes are fixed at the open gap (a simplification); a cross-bar at the tips
  blocks pucks from entering closed fingers.
- **Sensors** (published every ``control_dt``, 10 Hz by default): 8 top IR ranges, 2
  gripper-tip IR ranges, 2 break-beams (inner, outer), all rays of all robots cast in batched
  numpy passes at the sensor rate (:mod:`sim_bridge.raycast`), against the walls, the robot
  discs and the pucks near each robot. The top ring looks over the pucks
  (``ir.top_sees_pucks``); raised fingers miss floor pucks; a held puck is seen only by its
  holder's break-beams; fingers are not seen by IR. IR noise is Gaussian on hits, clipped to
  [0, max range]; a miss reads max range. The piezo bump strip has 8 segments (0 front, CCW)
  latched between publishes: contact begin/separate callbacks plus one scan of the robot's
  arbiters per tick, so a contact of any length inside a tick is reported. Force strips read
  ``gripper.squeeze_force`` while holding; drive motor currents come from the traction
  joints' impulses and the commanded wheel speeds; wheel encoders from the body's motion;
  battery voltage falls with charge used and load.
- **Positioning**: ranges to two fixed base stations with noise, triangulated at
  ``positioning.rate_hz`` (1 Hz), fixes staggered between robots; covariance from the
  geometry. The heading estimate is truth plus noise (documented in the schema).
- **Radio**: local broadcast of exactly 6-byte packets, at most ``radio.max_rate_hz`` per
  robot in simulated time, within ``radio.range``, lost independently per receiver with
  probability ``radio.loss``, delivered after ``latency`` + U(0, ``latency_jitter``).
- **Instructor IR**: signal codes reach only ``instructor.ir_receivers``; reinforcement
  reaches every robot; both rate-limited.
- **Day/night**: ``day_length`` then ``night_length``, repeating.

Determinism: one master seed; every random stream is a ``np.random.Generator`` from
``np.random.SeedSequence(seed, spawn_key=...)``: the layout (0,), the instructor (2,) and,
per robot, one stream per sensor (1, robot id, k), so robot 1's noise does not depend on how
many robots there are. Sensor noise is drawn in blocks of ticks (see :meth:`World._noise`).
Fixed physics step; :meth:`World.reset` rebuilds the pymunk Space. Same seed and same
commands give identical trajectories and readings.

Performance (``socbots bench sim``, ``socbots bench floor``): no Python per physics step. A tick's
physics steps run in one compiled call (:mod:`sim_bridge.world_kernel`: the drive ramp and the
control bodies' velocities written before each ``cpSpaceStep``); body state is read from
Chipmunk's structs, and all rays, proprioception and battery of all robots are computed in
compiled loops at the sensor rate, with the numpy/Python steps as the bit-identical reference
and fallback; contacts cost Python only when they change; grippers at rest are skipped.

Bad input never raises from the command methods: they return False and count it in
:attr:`World.stats`, logging once per second per cause.
"""
from __future__ import annotations

import heapq
import logging
import math
from dataclasses import dataclass, field
from numbers import Integral, Real
from pathlib import Path
from typing import Any

import numpy as np
import pymunk

from msgs_json.arena import ConfigError, home_cell, load_config
from msgs_json.geometry import fix_yaw, wrap_angle
from msgs_json.radio import RadioPacketError, check_packet
from msgs_json.throttle import PerCause
from sim_bridge.raycast import cast
from sim_bridge import world_kernel as _wk  # compiled sensing and stepping (numba)

__all__ = ["World", "TickResult", "STAT_KEYS"]

log = logging.getLogger("sim_bridge.world")

GRAVITY = 9.81  # m/s^2, for floor friction forces only (the world is seen from above)
N_IR = 8
N_BUMP = 8
_BUMP_BITS = tuple(tuple(bool((bm >> k) & 1) for k in range(N_BUMP)) for bm in range(1 << N_BUMP))
_NOISE_BLOCK = 64  # sensor ticks of noise drawn at once per stream (an implementation detail; see World._noise)

# collision categories (bit masks)
_CAT_WALL, _CAT_BASE, _CAT_FINGER, _CAT_PUCK, _CAT_CARRIED = 1, 2, 4, 8, 16
_ALL = 0xFFFFFFFF
_CT_BASE, _CT_FINGER, _CT_PUCK, _CT_WALL = 1, 2, 3, 4

STAT_KEYS = (
    "rejected_cmd", "clamped_cmd", "rejected_gripper",
    "radio_sent", "radio_dropped_size", "radio_dropped_rate", "radio_dropped_sender", "radio_lost", "radio_rx",
    "ir_rx", "ir_rate_limited", "reinforcement_rx",
    "grasps", "grasp_lost", "releases", "fix_skipped", "robot_collisions", "knocked_loose", "robot_jams",
)
GLOBAL_STAT_KEYS = (
    "unknown_robot", "instructor_rejected", "instructor_rate_limited", "instructor_unreachable",
    "reinforcement_rejected", "reinforcement_rate_limited",
)


# --------------------------------------------------------------------------- results

@dataclass
class TickResult:
    """What one control tick produced. Every dict has an entry for every robot except
    ``positions``, which holds only the fixes that became available this tick."""
    time: float
    seq: int
    sensors: dict[int, dict] = field(default_factory=dict)
    positions: dict[int, dict] = field(default_factory=dict)
    radio_rx: dict[int, list[tuple[int, bytes]]] = field(default_factory=dict)
    ir_rx: dict[int, list[int]] = field(default_factory=dict)
    reinforcement: dict[int, list[int]] = field(default_factory=dict)


class _Throttle:
    """Log at most once per ``period`` wall-clock seconds per cause."""

    def __init__(self, logger: logging.Logger, period: float = 1.0):
        self.logger, self.gate = logger, PerCause(period)

    def warn(self, cause: str, msg: str, *args) -> None:
        if self.gate.ready(cause):
            self.logger.warning(msg, *args)


# --------------------------------------------------------------------------- robots

class _Robot:
    __slots__ = (
        "rid", "idx", "body", "base", "fingers", "bar", "control", "pivot", "gear",
        "grip_cmd", "lift_cmd", "grip_pos", "lift_h", "fingers_up", "bar_on",
        "held", "grasp_joint", "grasp_anchor", "gripper_moving",
        "bump", "contacts", "used_ah", "last_tx", "radio_tat", "radio_tx", "next_fix", "rng", "stats",
        "motor_current", "battery_current", "knocked", "jam_until",
    )


class _Puck:
    __slots__ = ("pid", "body", "shape", "fric_pivot", "fric_gear", "held_by", "carried", "at_home")


_SENSOR_STREAMS = ("ir", "bump", "gripper", "motor", "wheel", "battery", "position", "radio")


# pymunk's Body.__setattr__ goes through a Python mixin; the property setters skip it (hot loop)
_SET_VEL = pymunk.Body.velocity.fset
_SET_W = pymunk.Body.angular_velocity.fset


def _too_soon(last: float | None, now: float, max_rate_hz: float) -> bool:
    """True when one more event at ``now`` would exceed ``max_rate_hz`` (simulated time, 1 us slack)."""
    return last is not None and now - last < 1.0 / max_rate_hz - 1e-6



# --------------------------------------------------------------------------- world

class World:
    """The simulated arena. See the module docstring for the model.

    ``World(config=None | dict | path, n_robots=4, seed=0)``; robots are numbered 1..n.
    """

    def __init__(self, config: None | dict | str | Path = None, n_robots: int = 4, seed: int = 0):
        if not isinstance(n_robots, int) or isinstance(n_robots, bool) or n_robots < 1:
            raise ConfigError(f"n_robots must be a positive integer, got {n_robots!r}")
        self.config = load_config(config, n_robots)
        self.n_robots = n_robots
        self.seed = int(seed)
        self._throttle = _Throttle(log)
        self.reset(seed)

    # ------------------------------------------------------------------ build
    def reset(self, seed: int | None = None) -> None:
        """Rebuild the pymunk Space, robots, pucks and every random stream from ``seed``
        (the previous seed when None). Time returns to 0."""
        if seed is not None:
            self.seed = int(seed)
        cfg = self.config
        ph = cfg["physics"]
        self.physics_dt = float(ph["dt"])
        self.control_dt = float(ph["control_dt"])
        self._n_sub = int(round(self.control_dt / self.physics_dt))
        self._tick = 0
        self.robot_ids = list(range(1, self.n_robots + 1))
        self._layout_rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=(0,))))
        self._radio_queue: list = []
        self._radio_seq = 0
        self._pending_ir: dict[int, list[int]] = {r: [] for r in self.robot_ids}
        self._pending_reinf: dict[int, list[int]] = {r: [] for r in self.robot_ids}
        self._last_ir_time: float | None = None
        self._last_reinf_time: float | None = None
        self._instr_rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=(2,))))
        self.global_stats = {k: 0 for k in GLOBAL_STAT_KEYS}
        self._ever_home: set[int] = set()
        self._bump_pucks = bool(cfg["robot"]["bump_senses_pucks"])
        # a what-if jam (robot.jam_s): two bases driven into each other lock for this many control ticks
        self._jam_ticks = int(round(cfg["robot"]["jam_s"] / ph["control_dt"]))

        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.iterations = int(ph["solver_iterations"])
        if ph["sleep_time_threshold"] > 0:
            space.sleep_time_threshold = float(ph["sleep_time_threshold"])
            space.idle_speed_threshold = 0.005
        self.space = space
        self._build_walls()
        self._build_robots()
        self._build_pucks()
        space.on_collision(_CT_BASE, None, begin=self._on_base_begin, separate=self._on_base_separate)
        self._build_sensor_tables()
        self._build_kernel_tables()
        self._pose = np.array([(r.body.position.x, r.body.position.y, r.body.angle) for r in self._robots])
        n, B = self.n_robots, _NOISE_BLOCK
        self._nz = {"ir": np.zeros((n, B, N_IR + 2)), "ir_drop": np.ones((n, B, N_IR + 2)),
                    **{k: np.zeros((n, B, 2)) for k in ("gripper", "wheel", "motor", "battery")}}
        self._nz_pos = B

    def _build_walls(self) -> None:
        ar = self.config["arena"]
        W, H, t = ar["width"], ar["height"], ar["wall_thickness"]
        sb = self.space.static_body
        segs = []  # inner faces, for the ray caster
        h = t / 2
        for a, b in (((-h, -h), (W + h, -h)), ((W + h, -h), (W + h, H + h)),
                     ((W + h, H + h), (-h, H + h)), ((-h, H + h), (-h, -h))):
            s = pymunk.Segment(sb, a, b, h)
            self._static_shape(s)
        segs += [((0, 0), (W, 0)), ((W, 0), (W, H)), ((W, H), (0, H)), ((0, H), (0, 0))]
        for x0, y0, x1, y1 in ar["obstacles"]:
            p = pymunk.Poly(sb, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
            self._static_shape(p)
            segs += [((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))]
        self._seg_a = np.array([s[0] for s in segs], dtype=float)
        self._seg_b = np.array([s[1] for s in segs], dtype=float)

    def _static_shape(self, s: pymunk.Shape) -> None:
        s.friction, s.elasticity = 0.6, 0.1
        s.collision_type = _CT_WALL
        s.filter = pymunk.ShapeFilter(categories=_CAT_WALL, mask=_ALL)
        self.space.add(s)

    def _start_poses(self) -> list[tuple[float, float, float]]:
        cfg = self.config
        ar, rs = cfg["arena"], cfg["robots"]
        W, H = ar["width"], ar["height"]
        if rs["start"] == "poses":
            return [tuple(map(float, p)) for p in rs["poses"][: self.n_robots]]
        x0, y0, x1, y1 = ar["home"]
        c = home_cell(cfg)
        cols = int((x1 - x0) // c)
        rows = int((y1 - y0) // c)
        mx = x0 + ((x1 - x0) - cols * c) / 2 + c / 2
        my = y0 + ((y1 - y0) - rows * c) / 2 + c / 2
        out = []
        for i in range(self.n_robots):
            r, col = divmod(i, cols)
            x, y = mx + col * c, my + r * c
            th = rs["start_heading"]
            if th is None:
                th = math.atan2(H / 2 - y, W / 2 - x)
            out.append((x, y, float(th)))
        return out

    def _build_robots(self) -> None:
        cfg = self.config
        rb, gr = cfg["robot"], cfg["gripper"]
        R, fl, g, fr = rb["radius"], gr["finger_length"], gr["open_gap"], gr["finger_radius"]
        self._R = R
        self._robots: list[_Robot] = []
        self._base_index: dict[pymunk.Shape, int] = {}
        self._finger_index: dict[pymunk.Shape, int] = {}  # finger shapes -> robot index (collisions only)
        yf = g / 2 + fr
        xa = math.sqrt(max(R * R - yf * yf, 0.0)) - 0.01
        self._finger_tip = (R + fl, yf)
        for i, (x, y, th) in enumerate(self._start_poses()):
            rid = i + 1
            r = _Robot()
            r.rid, r.idx = rid, i
            body = pymunk.Body(rb["mass"], pymunk.moment_for_circle(rb["mass"], 0, R))
            body.position, body.angle = (x, y), th
            base = pymunk.Circle(body, R)
            base.friction, base.elasticity = rb["friction"], rb["elasticity"]
            base.collision_type = _CT_BASE
            base.filter = pymunk.ShapeFilter(group=rid, categories=_CAT_BASE, mask=_ALL)
            fingers = []
            for sgn in (1, -1):
                f = pymunk.Segment(body, (xa, sgn * yf), (R + fl, sgn * yf), fr)
                f.friction, f.elasticity = 0.5, 0.0
                f.collision_type = _CT_FINGER
                fingers.append(f)
            bar = pymunk.Segment(body, (R + fl, yf), (R + fl, -yf), fr)
            bar.collision_type = _CT_FINGER
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = (x, y)
            pivot = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
            pivot.max_bias, pivot.max_force = 0.0, rb["drive_max_force"]
            gear = pymunk.GearJoint(control, body, 0.0, 1.0)
            gear.max_bias, gear.max_force = 0.0, rb["drive_max_torque"]
            self.space.add(body, base, *fingers, bar, control, pivot, gear)
            r.body, r.base, r.fingers, r.bar, r.control, r.pivot, r.gear = body, base, fingers, bar, control, pivot, gear
            r.grip_cmd, r.lift_cmd = "open", "down"
            r.grip_pos, r.lift_h = 1.0, 0.0
            r.fingers_up, r.bar_on = None, None
            r.held, r.grasp_joint, r.grasp_anchor = None, None, None
            r.gripper_moving = False
            r.bump = 0
            r.contacts = 0
            r.knocked = False
            r.jam_until = 0
            r.used_ah = 0.0
            r.last_tx = None
            r.radio_tat = None
            r.radio_tx = False
            rate = cfg["positioning"]["rate_hz"]
            r.next_fix = (i / self.n_robots) / rate  # first fixes staggered over one period
            r.rng = {name: np.random.Generator(np.random.PCG64(
                np.random.SeedSequence(self.seed, spawn_key=(1, rid, k)))) for k, name in enumerate(_SENSOR_STREAMS)}
            r.stats = {k: 0 for k in STAT_KEYS}
            r.motor_current = [0.0, 0.0]
            r.battery_current = 0.0
            self._base_index[base] = i
            for f in fingers:
                self._finger_index[f] = i
            self._set_finger_filters(r)
            self._robots.append(r)
        self._by_id = {r.rid: r for r in self._robots}
        # drive state, one row per robot (columns _wk.D_*): commanded targets, the references ramped towards them
        # every physics step, and what the kinematic control body was last given
        self._drive = np.zeros((len(self._robots), 6))
        self._drive[:, _wk.D_CZ] = 1.0

    def _set_finger_filters(self, r: _Robot) -> None:
        up = r.lift_h > 0.5
        bar_on = (r.grip_pos < self._pos_contact()) and not up
        if up != r.fingers_up:
            mask = (_CAT_WALL | _CAT_BASE) if up else (_CAT_WALL | _CAT_BASE | _CAT_PUCK)
            flt = pymunk.ShapeFilter(group=r.rid, categories=_CAT_FINGER, mask=mask)
            for f in r.fingers:
                f.filter = flt
            r.fingers_up = up
        if bar_on != r.bar_on:
            r.bar.filter = pymunk.ShapeFilter(group=r.rid, categories=_CAT_FINGER, mask=_CAT_PUCK if bar_on else 0)
            r.bar_on = bar_on

    def _pos_contact(self) -> float:
        """Finger encoder value at which closing fingers touch a puck."""
        return 2 * self.config["pucks"]["radius"] / self.config["gripper"]["open_gap"]

    def _build_pucks(self) -> None:
        cfg = self.config
        pk, ar = cfg["pucks"], cfg["arena"]
        pr, n = pk["radius"], pk["count"]
        cx, cy = pk["cluster_center"]
        W, H = ar["width"], ar["height"]
        hx0, hy0, hx1, hy1 = ar["home"]
        rng = self._layout_rng
        pts: list[tuple[float, float]] = []
        tries = 0
        dmin = 2 * pr + pk["min_gap"]
        while len(pts) < n:
            tries += 1
            if tries > 200 * n + 2000:
                raise ConfigError(f"config: invalid arena config at 'pucks.cluster_radius': cannot place {n} pucks of radius "
                                  f"{pr} m with gap {pk['min_gap']} m in a cluster of radius {pk['cluster_radius']} m "
                                  f"(placed {len(pts)})")
            rr = pk["cluster_radius"] * math.sqrt(rng.random())
            a = 2 * math.pi * rng.random()
            x, y = cx + rr * math.cos(a), cy + rr * math.sin(a)
            if not (pr < x < W - pr and pr < y < H - pr):
                continue
            if hx0 - pr <= x <= hx1 + pr and hy0 - pr <= y <= hy1 + pr:
                continue
            if any(o[0] - pr <= x <= o[2] + pr and o[1] - pr <= y <= o[3] + pr for o in ar["obstacles"]):
                continue
            if any((x - px) ** 2 + (y - py) ** 2 < dmin * dmin for px, py in pts):
                continue
            if any((x - r.body.position.x) ** 2 + (y - r.body.position.y) ** 2 < (self._R + pr + 0.2) ** 2
                   for r in self._robots):
                continue
            pts.append((x, y))
        self._pucks: list[_Puck] = []
        sb = self.space.static_body
        fmax = pk["floor_friction"] * pk["mass"] * GRAVITY
        for i, (x, y) in enumerate(pts):
            p = _Puck()
            p.pid = i
            body = pymunk.Body(pk["mass"], pymunk.moment_for_circle(pk["mass"], 0, pr))
            body.position = (x, y)
            shape = pymunk.Circle(body, pr)
            shape.friction, shape.elasticity = pk["friction"], pk["elasticity"]
            shape.collision_type = _CT_PUCK
            shape.filter = self._puck_filter(0, False)
            fp = pymunk.PivotJoint(sb, body, (x, y), (0, 0))
            fp.max_bias, fp.max_force = 0.0, fmax
            fg = pymunk.GearJoint(sb, body, 0.0, 1.0)
            fg.max_bias, fg.max_force = 0.0, fmax * pr
            self.space.add(body, shape, fp, fg)
            p.body, p.shape, p.fric_pivot, p.fric_gear = body, shape, fp, fg
            p.held_by, p.carried, p.at_home = None, False, False
            self._pucks.append(p)
        self._fric_force = (fmax, fmax * pr)
        self._puck_xy = np.array([tuple(p.body.position) for p in self._pucks], dtype=float).reshape(-1, 2)

    @staticmethod
    def _puck_filter(group: int, carried: bool) -> pymunk.ShapeFilter:
        if carried:
            return pymunk.ShapeFilter(group=group, categories=_CAT_CARRIED, mask=_CAT_WALL | _CAT_BASE)
        return pymunk.ShapeFilter(group=group, categories=_CAT_PUCK,
                                  mask=_CAT_WALL | _CAT_BASE | _CAT_FINGER | _CAT_PUCK)

    def _build_sensor_tables(self) -> None:
        """Local ray origins/directions of one robot: 8 top IR, 2 tip IR, 2 break-beams."""
        cfg = self.config
        R, gr, ir = self._R, cfg["gripper"], cfg["ir"]
        g = gr["open_gap"]
        off, ang, rng = [], [], []
        for k in range(N_IR):
            a = k * 2 * math.pi / N_IR
            off.append((R * math.cos(a), R * math.sin(a)))
            ang.append(a)
            rng.append(ir["max_range"])
        tx, ty = self._finger_tip
        for sgn in (1, -1):  # left tip, right tip
            off.append((tx, sgn * ty))
            ang.append(0.0)
            rng.append(ir["max_range"])
        for d in (gr["inner_beam"], gr["outer_beam"]):  # from the left finger to the right
            off.append((R + d, g / 2))
            ang.append(-math.pi / 2)
            rng.append(g)
        self._ray_off = np.array(off)
        self._ray_ang = np.array(ang)
        per = len(off)
        self._rays_per_robot = per
        n = self.n_robots
        self._ray_range = np.tile(np.array(rng), n)
        self._ray_owner = np.repeat(np.arange(n), per)
        kind = np.tile(np.array([0] * N_IR + [1, 1] + [2, 2]), n)  # 0 top, 1 tip, 2 beam
        self._ray_kind = kind
        # With many robots, casting the top ring (which ignores pucks by default) against robots
        # only is cheaper; with few, one culled cast of every ray costs less than two casts.
        top_plain = not ir["top_sees_pucks"] and n >= 8
        self._plain_rows = np.flatnonzero(kind == 0) if top_plain else np.zeros(0, dtype=int)
        self._low_rows = np.flatnonzero(kind != 0) if top_plain else np.arange(n * per)
        self._plain_mask = self._ray_owner[self._plain_rows][:, None] != np.arange(n)[None, :]
        self._ir_max = ir["max_range"]
        self._gap = g
        reach = float(np.hypot(self._ray_off[:, 0], self._ray_off[:, 1]).max()) + max(rng) + max(R, cfg["pucks"]["radius"])
        self._reach2 = (reach + 0.01) ** 2

    def __deepcopy__(self, memo):
        """A deep copy that steps its own bodies: the kernel tables hold raw addresses of this Space's Chipmunk
        structs, so a plain copy of them would step (and sense) the original's. Used to branch a trial from one
        state (a counterfactual at a decision point). Copies of one state step identically; a copy and its original
        do not quite (about 3e-5 m after one step: pymunk copies bodies, shapes and joints but not the solver's
        warm-start impulses and contact caches), so branches compare copies with copies."""
        import copy
        new = self.__class__.__new__(self.__class__)
        memo[id(self)] = new
        for k, v in self.__dict__.items():
            setattr(new, k, copy.deepcopy(v, memo))
        new._build_kernel_tables()
        return new

    def _build_kernel_tables(self) -> None:
        """Struct addresses and constant arrays for :mod:`sim_bridge.world_kernel` (compiled stepping and sensing).

        The addresses are those of this Space's Chipmunk structs, valid while these bodies, shapes and joints
        live: :meth:`reset` rebuilds them; code that adds or removes robots or pucks must call this again."""
        self._use_kernel = _wk.available()
        if not self._use_kernel:
            return
        cfg, n, u64 = self.config, self.n_robots, np.uint64
        robots = self._robots
        self._k_space = _wk.address(self.space._space)
        self._k_step = _wk.space_step_address()
        self._k_activate = _wk.activate_address()
        self._k_bodies = np.array([_wk.address(r.body._body) for r in robots], dtype=u64)
        self._k_controls = np.array([_wk.address(r.control._body) for r in robots], dtype=u64)
        self._k_pivots = np.array([_wk.address(r.pivot._constraint) for r in robots], dtype=u64)
        self._k_gears = np.array([_wk.address(r.gear._constraint) for r in robots], dtype=u64)
        self._k_bases = np.array([_wk.address(r.base._shape) for r in robots], dtype=u64)
        self._k_pucks = np.array([_wk.address(p.body._body) for p in self._pucks], dtype=u64)
        self._k_bits = np.zeros(n, dtype=np.int64)
        self._k_kin = np.empty((n, 5))
        # rays
        per = self._rays_per_robot
        ir, gr, mo, rb, bt = cfg["ir"], cfg["gripper"], cfg["motor"], cfg["robot"], cfg["battery"]
        self._k_seg_e = self._seg_b - self._seg_a
        self._k_vis = (bool(ir["top_sees_pucks"]), bool(ir["tip_sees_pucks"]), float(cfg["pucks"]["radius"]))
        self._k_range = np.ascontiguousarray(self._ray_range[:per])
        self._k_kind = np.ascontiguousarray(self._ray_kind[:per])
        self._k_dist = np.empty(n * per)
        # proprioception and battery
        par = {"ir_max": ir["max_range"], "ir_noise_sd": ir["noise_sd"], "beam_below": self._gap - 1e-9,
               "squeeze_force": gr["squeeze_force"], "force_noise": gr["force_noise"], "wheel_base": rb["wheel_base"],
               "wheel_speed_noise": rb["wheel_speed_noise"], "no_load_current": mo["no_load_current"],
               "max_speed": rb["max_speed"], "current_per_newton": mo["current_per_newton"],
               "motor_noise_sd": mo["noise_sd"], "electronics_current": bt["electronics_current"],
               "gripper_motor_current": gr["motor_current"], "control_dt": self.control_dt,
               "full_voltage": bt["full_voltage"], "empty_voltage": bt["empty_voltage"],
               "capacity_ah": bt["capacity_ah"], "internal_resistance": bt["internal_resistance"],
               "battery_noise_sd": bt["noise_sd"]}
        self._k_par = np.array([float(par[k]) for k in _wk.P_NAMES])
        self._k_nodrop = np.zeros((n, N_IR + 2), dtype=bool)
        self._k_out = {"ir": np.empty((n, N_IR + 2)), "break_beam": np.empty((n, 2), dtype=bool),
                       "force": np.empty((n, 2)), "wheel_speed": np.empty((n, 2)), "motor_current": np.empty((n, 2)),
                       "battery": np.empty((n, 4))}

    # ------------------------------------------------------------------ properties
    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self._tick * self.control_dt

    @property
    def n_pucks(self) -> int:
        return len(self._pucks)

    @property
    def day_phase(self) -> float:
        """Position in the day/night cycle in [0, 1): day first, then night."""
        dn = self.config["day_night"]
        cycle = dn["day_length"] + dn["night_length"]
        ph = (self.time % cycle) / cycle
        return ph if ph < 1.0 else 0.0

    @property
    def is_day(self) -> bool:
        dn = self.config["day_night"]
        cycle = dn["day_length"] + dn["night_length"]
        return (self.time % cycle) < dn["day_length"] - 1e-9 or dn["night_length"] == 0

    @property
    def stats(self) -> dict[int, dict[str, int]]:
        """Per-robot counters of rejected/clamped input, radio drops, grasps (see STAT_KEYS)."""
        return {r.rid: dict(r.stats) for r in self._robots}

    # ------------------------------------------------------------------ commands
    def _robot(self, rid: Any, cause: str) -> _Robot | None:
        if type(rid) is int:
            r = self._by_id.get(rid)
        else:
            r = self._by_id.get(int(rid)) if isinstance(rid, Integral) and not isinstance(rid, bool) else None
        if r is None:
            self.global_stats["unknown_robot"] += 1
            self._throttle.warn("unknown_robot", "%s: unknown robot id %r (known 1..%d)", cause, rid, self.n_robots)
        return r

    def set_cmd_vel(self, rid: int, v: float, w: float) -> bool:
        """Command forward speed ``v`` (m/s) and turn rate ``w`` (rad/s) until the next command.

        Non-numbers, NaN and inf are rejected (False, ``rejected_cmd``); values beyond the
        limits are clamped (True, ``clamped_cmd``)."""
        r = self._robot(rid, "set_cmd_vel")
        if r is None:
            return False
        tv, tw = type(v), type(w)
        if (tv is float or tv is int) and (tw is float or tw is int):
            ok = True
        else:
            ok = isinstance(v, Real) and isinstance(w, Real) and not isinstance(v, bool) and not isinstance(w, bool)
        if ok:
            try:
                v, w = float(v), float(w)
                ok = math.isfinite(v) and math.isfinite(w)
            except (OverflowError, ValueError, TypeError):  # e.g. an int too large for a float
                ok = False
        if not ok:
            r.stats["rejected_cmd"] += 1
            self._throttle.warn("rejected_cmd", "robot %d: rejected cmd_vel (%r, %r): not finite numbers", r.rid, v, w)
            return False
        rb = self.config["robot"]
        vm, wm = rb["max_speed"], rb["max_angular_speed"]
        cv, cw = min(max(v, -vm), vm), min(max(w, -wm), wm)
        if cv != v or cw != w:
            r.stats["clamped_cmd"] += 1
            self._throttle.warn("clamped_cmd", "robot %d: cmd_vel (%g, %g) clamped to (%g, %g)", r.rid, v, w, cv, cw)
        d = self._drive[r.idx]
        if cv != d[_wk.D_VT] or cw != d[_wk.D_WT]:
            d[_wk.D_VT], d[_wk.D_WT] = cv, cw
            r.body.activate()
        return True

    def stop_robot(self, rid: int) -> bool:
        """Command zero velocity (for the sim node's watchdog). The base still decelerates at its limits."""
        return self.set_cmd_vel(rid, 0.0, 0.0)

    def set_gripper(self, rid: int, cmd: dict) -> bool:
        """``cmd``: {"grip": "open"|"close", "lift": "up"|"down"}, at least one key.
        Anything else is rejected (False, ``rejected_gripper``)."""
        r = self._robot(rid, "set_gripper")
        if r is None:
            return False
        ok = isinstance(cmd, dict) and len(cmd) > 0 and set(cmd) <= {"grip", "lift"}
        if ok:
            ok = cmd.get("grip", "open") in ("open", "close") and cmd.get("lift", "up") in ("up", "down")
        if not ok:
            r.stats["rejected_gripper"] += 1
            self._throttle.warn("rejected_gripper", "robot %d: rejected gripper command %.80r", r.rid, cmd)
            return False
        if "grip" in cmd:
            r.grip_cmd = cmd["grip"]
        if "lift" in cmd:
            r.lift_cmd = cmd["lift"]
        return True

    def radio_send(self, rid: int, data: bytes, late_tolerance_s: float = 0.0) -> bool:
        """Broadcast one packet from robot ``rid``. Exactly 6 bytes, its header's sender nibble ``rid``, at
        most ``radio.max_rate_hz`` per robot (simulated time); otherwise dropped (False) and counted.

        ``late_tolerance_s`` (the simulator node: one control tick) lets a packet come that much before its slot
        when the one before it was taken late (DDS does not order messages across topics; a robot waits for its
        packet's acknowledgement before it answers, but only so long, so a packet can still land a tick after the
        answer), while the long-run rate stays at most ``max_rate_hz`` (a GCRA: each packet
        books the next slot one period after its own or the booked one, whichever is later). Headless, 0: the
        packets must be a whole period apart."""
        r = self._robot(rid, "radio_send")
        if r is None:
            return False
        try:
            pkt = check_packet(data)
        except RadioPacketError as exc:
            r.stats["radio_dropped_size"] += 1
            self._throttle.warn("radio_dropped_size", "robot %d: radio packet dropped: %s", r.rid, exc)
            return False
        # one voice per robot: the header's sender must be the robot it came from (4 bits: a headless world of more
        # than 15 robots compares the low nibble; a graph holds to MAX_ROBOTS)
        if pkt[0] & 0x0F != r.rid & 0x0F:
            r.stats["radio_dropped_sender"] += 1
            self._throttle.warn("radio_dropped_sender", "robot %d: radio packet dropped: its header says sender %d",
                                r.rid, pkt[0] & 0x0F)
            return False
        rc = self.config["radio"]
        now = self.time
        if late_tolerance_s > 0:
            too_soon = r.radio_tat is not None and now < r.radio_tat - late_tolerance_s - 1e-6
        else:
            too_soon = _too_soon(r.last_tx, now, rc["max_rate_hz"])
        if too_soon:
            r.stats["radio_dropped_rate"] += 1
            self._throttle.warn("radio_dropped_rate",
                                "robot %d: radio packet dropped: over %g packet/s (last %.2f s ago)",
                                r.rid, rc["max_rate_hz"], now - r.last_tx)
            return False
        r.radio_tat = max(now, r.radio_tat if r.radio_tat is not None else now) + 1.0 / rc["max_rate_hz"]
        r.last_tx = now
        r.radio_tx = True
        r.stats["radio_sent"] += 1
        # positions as of the last tick: nothing moves between ticks
        pose = self._pose
        d2 = (pose[:, 0] - pose[r.idx, 0]) ** 2 + (pose[:, 1] - pose[r.idx, 1]) ** 2
        d2[r.idx] = np.inf
        recv = np.flatnonzero(d2 <= rc["range"] ** 2)
        if len(recv):
            u = r.rng["radio"].random((len(recv), 2))  # per receiver: loss draw, latency jitter draw
            for k, j in enumerate(recv.tolist()):
                if u[k, 0] < rc["loss"]:
                    r.stats["radio_lost"] += 1
                    continue
                self._radio_seq += 1
                heapq.heappush(self._radio_queue, (now + rc["latency"] + rc["latency_jitter"] * u[k, 1],
                                                   self._radio_seq, self._robots[j].rid, r.rid, pkt))
        return True

    def instructor_ir(self, code: int, targets: list[int] | None = None) -> bool:
        """The instructor's IR remote sends signal ``code`` (0..255). It reaches only the
        robots in ``instructor.ir_receivers`` (further limited to ``targets`` if given), at
        most ``instructor.max_rate_hz``. Returns False if refused or nobody can hear it."""
        if not isinstance(code, Integral) or isinstance(code, bool) or not 0 <= code <= 255:
            self.global_stats["instructor_rejected"] += 1
            self._throttle.warn("instructor_rejected", "instructor IR code %r rejected: must be an int 0..255", code)
            return False
        ic = self.config["instructor"]
        recv = [rid for rid in ic["ir_receivers"] if rid in self._by_id]
        if targets is not None:
            try:
                tset = set(targets)
            except TypeError:
                self.global_stats["instructor_rejected"] += 1
                self._throttle.warn("instructor_rejected", "instructor IR targets %r rejected: not a list", targets)
                return False
            recv = [rid for rid in recv if rid in tset]
        if not recv:
            self.global_stats["instructor_unreachable"] += 1
            self._throttle.warn("instructor_unreachable",
                                "instructor IR code %d reaches no IR receiver (receivers %s, targets %s)",
                                code, ic["ir_receivers"], targets)
            return False
        now = self.time
        if _too_soon(self._last_ir_time, now, ic["max_rate_hz"]):
            self.global_stats["instructor_rate_limited"] += 1
            for rid in recv:
                self._by_id[rid].stats["ir_rate_limited"] += 1
            self._throttle.warn("instructor_rate_limited", "instructor IR code %d refused: over %g per s", code,
                                ic["max_rate_hz"])
            return False
        self._last_ir_time = now
        for rid in recv:
            if self._instr_rng.random() >= ic["loss"]:
                self._pending_ir[rid].append(int(code))
        return True

    def instructor_reinforcement(self, value: int) -> bool:
        """The instructor's reinforcement (e.g. +1 / -1, an int -128..127) to every robot,
        at most ``instructor.reinforcement_max_rate_hz``."""
        if not isinstance(value, Integral) or isinstance(value, bool) or not -128 <= value <= 127:
            self.global_stats["reinforcement_rejected"] += 1
            self._throttle.warn("reinforcement_rejected", "reinforcement %r rejected: must be an int -128..127", value)
            return False
        ic = self.config["instructor"]
        now = self.time
        if _too_soon(self._last_reinf_time, now, ic["reinforcement_max_rate_hz"]):
            self.global_stats["reinforcement_rate_limited"] += 1
            self._throttle.warn("reinforcement_rate_limited", "reinforcement refused: over %g per s",
                                ic["reinforcement_max_rate_hz"])
            return False
        self._last_reinf_time = now
        for rid in self.robot_ids:
            if self._instr_rng.random() >= ic["loss"]:
                self._pending_reinf[rid].append(int(value))
        return True

    # ------------------------------------------------------------------ physics
    # Bump strip: a contact is latched when it begins and when it ends (so a touch shorter
    # than a tick is seen), and contacts that last through a tick are read from the body's
    # arbiters once per tick. This costs Python only on contact changes, not every step.
    def _latch(self, i: int, nx: float, ny: float) -> None:
        r = self._robots[i]
        rel = math.atan2(ny, nx) - r.body.angle
        r.bump |= 1 << (int(round(rel / (2 * math.pi / N_BUMP))) % N_BUMP)

    def _unfelt(self, a: pymunk.Shape, b: pymunk.Shape) -> bool:
        """A puck against a base does not press the bump strip unless ``robot.bump_senses_pucks``."""
        return (not self._bump_pucks) and (a.collision_type == _CT_PUCK or b.collision_type == _CT_PUCK)

    def _on_base_begin(self, arb: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        a, b = arb.shapes
        if self._unfelt(a, b):
            return
        n = arb.normal
        i = self._base_index.get(a)
        if i is not None:
            self._robots[i].contacts += 1
            self._latch(i, n.x, n.y)
        j = self._base_index.get(b)
        if j is not None:
            self._robots[j].contacts += 1
            self._latch(j, -n.x, -n.y)
        if i is None or j is None:  # a base against another robot's fingers is a robot-robot collision too
            i = i if i is not None else self._finger_index.get(a)
            j = j if j is not None else self._finger_index.get(b)
            if i is not None and j is not None and i == j:
                return
        if i is not None and j is not None:  # two robots touched: a collision, counted for both
            ri, rj = self._robots[i], self._robots[j]
            ri.stats["robot_collisions"] += 1
            rj.stats["robot_collisions"] += 1
            # the jolt of an impact shakes a squeezed puck out of the gripper (released after the step:
            # the space cannot change inside its own callback)
            dv = ri.body.velocity - rj.body.velocity
            if abs(dv.x * n.x + dv.y * n.y) >= self.config["gripper"]["knock_loose_speed"]:
                ri.knocked = rj.knocked = True
            if self._jam_ticks and self._pushing(ri, rj) and self._pushing(rj, ri):
                until = self._tick + 1 + self._jam_ticks
                for r in (ri, rj):
                    if r.jam_until <= self._tick:  # a new jam (several shapes may touch in one tick)
                        r.stats["robot_jams"] += 1
                    r.jam_until = max(r.jam_until, until)

    def _pushing(self, r: _Robot, other: _Robot) -> bool:
        """Whether ``r``'s drive pushes it toward ``other`` faster than ``robot.jam_speed`` (its forward drive
        reference along the line between their centres): a robot that is stopped, turns in place or backs off
        does not."""
        p, q = r.body.position, other.body.position
        dx, dy = q.x - p.x, q.y - p.y
        d = math.hypot(dx, dy)
        if d == 0.0:
            return False
        a = r.body.angle
        v = float(self._drive[r.idx][_wk.D_VR])
        return v * (math.cos(a) * dx + math.sin(a) * dy) / d > self.config["robot"]["jam_speed"]

    def _on_base_separate(self, arb: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        a, b = arb.shapes
        if self._unfelt(a, b):
            return
        n = arb.normal
        i = self._base_index.get(a)
        if i is not None:
            self._robots[i].contacts -= 1
            self._latch(i, n.x, n.y)
        j = self._base_index.get(b)
        if j is not None:
            self._robots[j].contacts -= 1
            self._latch(j, -n.x, -n.y)

    def _latch_arbiter(self, arb: pymunk.Arbiter, r: _Robot) -> None:
        a, b = arb.shapes  # the body's own shape first
        if self._unfelt(a, b):
            return
        if a is r.base:
            n = arb.normal
            self._latch(r.idx, n.x, n.y)
        elif b is r.base:
            n = arb.normal
            self._latch(r.idx, -n.x, -n.y)

    def step(self) -> TickResult:
        """Advance one control tick (``control_dt``) of fixed physics steps; return its outputs."""
        rb = self.config["robot"]
        dt = self.physics_dt
        dv, dw = rb["max_accel"] * dt, rb["max_angular_accel"] * dt
        robots = self._robots
        sp = self.space
        if self._jam_ticks:
            for r in robots:
                if r.jam_until > self._tick:  # locked: the drive holds still whatever it is commanded
                    d = self._drive[r.idx]
                    d[_wk.D_VT] = d[_wk.D_WT] = d[_wk.D_VR] = d[_wk.D_WR] = 0.0
        if self._use_kernel and not sp._bodies_to_check and not sp.threaded:
            # all physics steps of the tick in one compiled call (the same updates as the loop below)
            sp._locked = True
            try:
                _wk.substeps(self._k_step, self._k_space, self._n_sub, dt, dv, dw, self._k_bodies, self._k_controls,
                             self._drive)
                sp._removed_shapes.clear()
            finally:
                sp._locked = False
            if sp._add_later or sp._remove_later or sp._post_step_callbacks:  # pragma: no cover - none of ours defer
                sp.step(0.0)  # pymunk's own after-step processing (a zero step does not advance the space)
        else:
            self._substeps_py(dt, dv, dw)
        for r in robots:
            if r.knocked:
                r.knocked = False
                if r.held is not None:
                    self._throttle.warn("knocked_loose", "robot %d lost puck %d: knocked loose in a collision",
                                        r.rid, r.held)
                    r.stats["knocked_loose"] += 1
                    self._release(r, lost=True)
        self._tick += 1
        self._update_grippers()
        return self._sense()

    def _substeps_py(self, dt: float, dv: float, dw: float) -> None:
        """The physics steps of one tick, in Python (without the compiled kernel): ramp each robot's drive
        references towards its targets and give them to its kinematic control body, then step the space."""
        space_step = self.space.step
        cos, sin = math.cos, math.sin
        set_vel, set_w = _SET_VEL, _SET_W
        rows = [(r, self._drive[r.idx]) for r in self._robots]
        VT, WT, VR, WR, CW, CZ = _wk.D_VT, _wk.D_WT, _wk.D_VR, _wk.D_WR, _wk.D_CW, _wk.D_CZ
        for _ in range(self._n_sub):
            for r, d in rows:
                vt, wt, v, w = float(d[VT]), float(d[WT]), float(d[VR]), float(d[WR])
                if v != vt:
                    v = vt if abs(vt - v) <= dv else (v + dv if vt > v else v - dv)
                    d[VR] = v
                if w != wt:
                    w = wt if abs(wt - w) <= dw else (w + dw if wt > w else w - dw)
                    d[WR] = w
                if v == 0.0 and w == 0.0:
                    if d[CZ] == 0.0:
                        set_vel(r.control, (0.0, 0.0))
                        set_w(r.control, 0.0)
                        d[CW] = 0.0
                        d[CZ] = 1.0
                    continue
                a = r.body.angle
                set_vel(r.control, (v * cos(a), v * sin(a)))
                if w != d[CW]:  # a kinematic body keeps its angular velocity
                    set_w(r.control, w)
                    d[CW] = w
                d[CZ] = 0.0
            space_step(dt)

    # ------------------------------------------------------------------ gripper
    def _update_grippers(self) -> None:
        gr = self.config["gripper"]
        dt = self.control_dt
        dg, dl = dt / gr["open_close_time"], dt / gr["lift_time"]
        pc = self._pos_contact()
        for r in self._robots:
            if r.held is None and r.grip_pos == (1.0 if r.grip_cmd == "open" else 0.0) \
                    and r.lift_h == (0.0 if r.lift_cmd == "down" else 1.0):
                r.gripper_moving = False  # at rest where commanded: nothing below would change, filters included
                continue
            pos0, h0 = r.grip_pos, r.lift_h
            if r.held is not None:
                self._check_slip(r)
            if r.grip_cmd == "open":
                if r.held is not None:
                    self._release(r)
                r.grip_pos = min(1.0, r.grip_pos + dg)
            elif r.held is None:
                new = max(0.0, r.grip_pos - dg)
                if r.grip_pos >= pc - 1e-9 and new <= pc and r.lift_h <= 0.05:
                    p = self._grasp_candidate(r)
                    if p is not None:
                        self._grasp(r, p)
                        new = pc
                r.grip_pos = new
            else:
                r.grip_pos = pc
            closing = r.grip_cmd == "close" and r.held is None and r.grip_pos > 0.0
            if r.lift_cmd == "down":
                r.lift_h = max(0.0, r.lift_h - dl)
            elif not closing:  # a lift waits (holds still) until a closing grip has settled
                r.lift_h = min(1.0, r.lift_h + dl)
            r.gripper_moving = (r.grip_pos != pos0) or (r.lift_h != h0)
            if r.held is not None:
                p = self._pucks[r.held]
                carried = r.lift_h > 0.5
                if carried != p.carried:
                    p.carried = carried
                    p.shape.filter = self._puck_filter(r.rid, carried)
                    fp, fg = self._fric_force
                    p.fric_pivot.max_force = 0.0 if carried else fp
                    p.fric_gear.max_force = 0.0 if carried else fg
            self._set_finger_filters(r)

    def _grasp_candidate(self, r: _Robot) -> int | None:
        R, gr = self._R, self.config["gripper"]
        pr = self.config["pucks"]["radius"]
        body = r.body
        best, best_x = None, 1e9
        for p in self._pucks:
            if p.held_by is not None:
                continue
            lx, ly = body.world_to_local(p.body.position)
            if R - pr <= lx <= R + gr["finger_length"] and abs(ly) <= gr["open_gap"] / 2 - pr * 0.5:
                if lx < best_x:
                    best, best_x = p.pid, lx
        return best

    def _grasp(self, r: _Robot, pid: int) -> None:
        gr = self.config["gripper"]
        pr = self.config["pucks"]["radius"]
        p = self._pucks[pid]
        lx, _ = r.body.world_to_local(p.body.position)
        lx = min(max(lx, self._R + pr + 0.003), self._R + gr["finger_length"] - pr)
        j = pymunk.PivotJoint(r.body, p.body, (lx, 0.0), (0.0, 0.0))
        j.max_force, j.max_bias = gr["grasp_max_force"], gr["grasp_max_bias"]
        j.collide_bodies = False
        p.body.activate()
        self.space.add(j)
        p.shape.filter = self._puck_filter(r.rid, False)
        p.held_by, p.carried, p.at_home = r.rid, False, False
        r.held, r.grasp_joint, r.grasp_anchor = pid, j, (lx, 0.0)
        r.stats["grasps"] += 1

    def _release(self, r: _Robot, lost: bool = False) -> None:
        p = self._pucks[r.held]
        self.space.remove(r.grasp_joint)
        p.body.activate()
        r.body.activate()
        p.shape.filter = self._puck_filter(0, False)
        fp, fg = self._fric_force
        p.fric_pivot.max_force, p.fric_gear.max_force = fp, fg
        p.held_by, p.carried = None, False
        p.at_home = (not lost) and self._in_home(p.body.position)
        r.held, r.grasp_joint, r.grasp_anchor = None, None, None
        r.stats["grasp_lost" if lost else "releases"] += 1

    def _check_slip(self, r: _Robot) -> None:
        p = self._pucks[r.held]
        b = r.body
        bx, by = b.position
        a = b.angle
        lx, ly = r.grasp_anchor
        ca, sa = math.cos(a), math.sin(a)
        ax, ay = bx + ca * lx - sa * ly, by + sa * lx + ca * ly
        px, py = p.body.position
        tol = self.config["gripper"]["slip_tolerance"]
        if (px - ax) ** 2 + (py - ay) ** 2 > tol * tol:
            self._throttle.warn("grasp_lost", "robot %d lost puck %d (pulled %.3f m from the grasp point)",
                                r.rid, p.pid, math.hypot(px - ax, py - ay))
            self._release(r, lost=True)

    def _in_home(self, pos) -> bool:
        x0, y0, x1, y1 = self.config["arena"]["home"]
        return x0 <= pos[0] <= x1 and y0 <= pos[1] <= y1

    # ------------------------------------------------------------------ sensing
    def _sense(self) -> TickResult:
        """One control tick's readings, in named steps: bodies, rays, proprioception, battery, deliveries."""
        t, seq = self.time, self._tick
        pose, kin, held, moving = self._sense_bodies()
        self._pose = pose
        dist = self._sense_rays(pose).reshape(len(self._robots), self._rays_per_robot)
        z = self._noise()
        if self._use_kernel:  # both steps in one compiled pass, the same arithmetic
            prop, bat = self._sense_compiled(pose, kin, held, moving, dist, z)
        else:
            prop = self._sense_proprioception(pose, kin, held, dist, z)
            bat = self._sense_battery(prop["motor_current"], moving, z)
        res = TickResult(time=t, seq=seq, sensors=self._bundles(t, seq, prop, bat))
        res.positions = self._fixes(t, pose)
        self._deliver(res, t)
        return res

    def _sense_bodies(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Poses (n, 3), kinematics (n, 7: vx, vy, w, v_ref, w_ref, |F| N, |tau| N m), held and gripper-moving
        flags; refreshes the positions of awake pucks; latches persistent contacts; keeps every robot awake."""
        robots = self._robots
        n = len(robots)
        pdt = self.physics_dt
        pose = np.empty((n, 3))
        kin = np.empty((n, 7))
        if self._use_kernel:
            k5 = self._k_kin
            _wk.read_robots(self._k_bodies, self._k_pivots, self._k_gears, pose, k5)
            _wk.read_pucks(self._k_pucks, self._puck_xy)
            kin[:, 0:3] = k5[:, 0:3]
            kin[:, 5] = k5[:, 3] / pdt
            kin[:, 6] = k5[:, 4] / pdt
        else:
            for i, r in enumerate(robots):
                b = r.body
                px, py = b.position
                pose[i] = (px, py, b.angle)
                vx, vy = b.velocity
                kin[i, 0:3] = (vx, vy, b.angular_velocity)
                kin[i, 5:7] = (r.pivot.impulse / pdt, r.gear.impulse / pdt)
            cache = self._puck_xy
            for p in self._pucks:
                b = p.body
                if not b.is_sleeping:  # a sleeping puck has not moved
                    cache[p.pid] = tuple(b.position)
        held = np.array([r.held is not None for r in robots], dtype=bool)
        moving = np.array([r.gripper_moving for r in robots], dtype=float)
        # contacts that persist through the whole tick
        if self._use_kernel:
            which = [i for i, r in enumerate(robots) if r.contacts > 0]
            if which:
                bits = self._k_bits
                bits[:] = 0
                _wk.latch_contacts(self._k_bodies, self._k_bases, np.array(which, dtype=np.int64), pose,
                                   2 * math.pi / N_BUMP, N_BUMP, not self._bump_pucks, _CT_PUCK, bits)
                for i in which:
                    robots[i].bump |= int(bits[i])
        else:
            for r in robots:
                if r.contacts > 0:
                    r.body.each_arbiter(self._latch_arbiter, r)
        # robots never sleep: a stalled robot keeps drawing current
        if self._use_kernel:
            _wk.activate(self._k_activate, self._k_bodies)
        else:
            for r in robots:
                r.body.activate()
        kin[:, 3] = self._drive[:, _wk.D_VR]
        kin[:, 4] = self._drive[:, _wk.D_WR]
        return pose, kin, held, moving

    def _sense_rays(self, pose: np.ndarray) -> np.ndarray:
        """Distances (n * per,) along every robot's rays: 8 top IR, 2 tip IR, 2 break-beams (robot-major)."""
        robots = self._robots
        th = pose[:, 2:3]
        ang = (th + self._ray_ang[None, :]).reshape(-1)
        if not self._use_kernel:
            return self._sense_rays_numpy(pose, np.stack([np.cos(ang), np.sin(ang)], axis=-1))
        holder = np.full(len(self._pucks), -1, dtype=np.int64)
        for i, r in enumerate(robots):
            if r.held is not None:
                holder[r.held] = i
        lifted = np.array([r.lift_h > 0.5 for r in robots], dtype=bool)
        out = self._k_dist
        top_sees, tip_sees, pr = self._k_vis
        _wk.cast_rays(pose, np.cos(pose[:, 2]), np.sin(pose[:, 2]), np.cos(ang), np.sin(ang), self._ray_off,
                      self._k_range, self._k_kind, self._seg_a, self._k_seg_e, self._R, self._puck_xy, pr, holder,
                      lifted, top_sees, tip_sees, self._reach2, out)
        return out.copy()

    def _sense_rays_numpy(self, pose: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """:meth:`_sense_rays` with :func:`sim_bridge.raycast.cast` (the reference; used without numba)."""
        cfg = self.config
        robots, pucks = self._robots, self._pucks
        n, per = len(robots), self._rays_per_robot
        pp = self._puck_xy  # (m, 2), refreshed by _sense_bodies
        th = pose[:, 2:3]
        c, s = np.cos(th), np.sin(th)
        ox, oy = self._ray_off[None, :, 0], self._ray_off[None, :, 1]
        org = np.stack([pose[:, 0:1] + c * ox - s * oy, pose[:, 1:2] + s * ox + c * oy], axis=-1).reshape(-1, 2)
        centres = np.concatenate([pose[:, :2], pp], axis=0)
        nk = len(centres)
        radii = np.concatenate([np.full(n, self._R), np.full(len(pucks), cfg["pucks"]["radius"])])
        ir = cfg["ir"]
        kind = self._ray_kind
        owner = self._ray_owner
        dist = np.empty(n * per)
        # rays that never see pucks (the top ring by default): against the other robots only
        plain = self._plain_rows
        if len(plain):
            dist[plain] = cast(org[plain], dirs[plain], self._ray_range[plain], self._seg_a, self._seg_b,
                               centres[:n], radii[:n], self._plain_mask)
        # the rest (gripper tips, break-beams): against robots and pucks, culled per robot to the
        # circles its rays can reach, padded to a common width
        rows = self._low_rows
        dd = (centres[None, :, 0] - pose[:, 0:1]) ** 2 + (centres[None, :, 1] - pose[:, 1:2]) ** 2
        near = dd <= self._reach2
        near[np.arange(n), np.arange(n)] = False  # never the robot's own body
        kmax = max(1, int(near.sum(axis=1).max()))
        idx = np.argsort(~near, axis=1, kind="stable")[:, :kmax]          # (n, kmax) near ones first
        valid = np.take_along_axis(near, idx, axis=1)
        holder = np.full(nk, -1)
        lifted = np.zeros(n, dtype=bool)
        for i, r in enumerate(robots):
            lifted[i] = r.lift_h > 0.5
            if r.held is not None:
                holder[n + r.held] = i
        own = owner[rows]
        k_rows = kind[rows]
        blind = (k_rows == 0) & (not ir["top_sees_pucks"])
        blind |= (k_rows >= 1) & lifted[own]   # fingers raised above the floor pucks
        if not ir["tip_sees_pucks"]:
            blind |= k_rows == 1
        ridx = idx[own]                                                     # (rows, kmax)
        hb = holder[ridx]
        is_held = hb >= 0
        free_puck = (ridx >= n) & ~is_held
        ok = valid[own] & ~(free_puck & blind[:, None])
        ok &= ~is_held | ((hb == own[:, None]) & (k_rows == 2)[:, None])  # a held puck: its holder's beams only
        dist[rows] = cast(org[rows], dirs[rows], self._ray_range[rows], self._seg_a, self._seg_b,
                          centres[ridx], radii[ridx], ok)
        return dist

    def _sense_proprioception(self, pose: np.ndarray, kin: np.ndarray, held: np.ndarray, dist: np.ndarray,
                              z: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """IR ranges with noise, break-beams, finger force strips, wheel encoders, motor currents."""
        cfg = self.config
        ir, gr, mo, rbc = cfg["ir"], cfg["gripper"], cfg["motor"], cfg["robot"]
        imax = self._ir_max
        vmax, wb = rbc["max_speed"], rbc["wheel_base"]
        nir = N_IR + 2
        n = len(pose)
        drop = z["ir_drop"] < ir["dropout"] if ir["dropout"] > 0 else np.zeros((n, nir), dtype=bool)
        # IR ranges: noise on hits, max range on misses and dropouts
        irv = dist[:, :nir]
        hit = (irv < imax) & ~drop
        irv = np.where(hit, np.clip(irv + ir["noise_sd"] * z["ir"], 0.0, imax), imax)
        beams = dist[:, nir:] < self._gap - 1e-9
        force = np.maximum(0.0, np.where(held[:, None], gr["squeeze_force"], 0.0) + gr["force_noise"] * z["gripper"])
        # wheel encoders from the body's motion
        c1, s1 = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        vf = kin[:, 0] * c1 + kin[:, 1] * s1
        half = kin[:, 2] * wb / 2
        ws = np.stack([vf - half, vf + half], axis=1) + rbc["wheel_speed_noise"] * z["wheel"]
        # motor currents: no-load share of the commanded wheel speed + traction force share
        chalf = kin[:, 4] * wb / 2
        cmd = np.abs(np.stack([kin[:, 3] - chalf, kin[:, 3] + chalf], axis=1))
        fw = (kin[:, 5] / 2 + kin[:, 6] / wb)[:, None]
        cur = mo["no_load_current"] * cmd / vmax + mo["current_per_newton"] * fw + mo["noise_sd"] * z["motor"]
        return {"ir": irv, "break_beam": beams, "force": force, "wheel_speed": ws, "motor_current": cur}

    def _sense_compiled(self, pose, kin, held, moving, dist, z) -> tuple[dict, dict]:
        """:meth:`_sense_proprioception` and :meth:`_sense_battery` through :func:`world_kernel.proprioception`."""
        ir = self.config["ir"]
        drop = z["ir_drop"] < ir["dropout"] if ir["dropout"] > 0 else self._k_nodrop
        o = self._k_out
        used0 = np.array([r.used_ah for r in self._robots])
        _wk.proprioception(self._k_par, dist, drop, z["ir"], z["gripper"], z["wheel"], z["motor"], z["battery"],
                           np.cos(pose[:, 2]), np.sin(pose[:, 2]), kin, held, moving, used0,
                           o["ir"], o["break_beam"], o["force"], o["wheel_speed"], o["motor_current"], o["battery"])
        b = o["battery"]
        prop = {k: o[k] for k in ("ir", "break_beam", "force", "wheel_speed", "motor_current")}
        return prop, {"used": b[:, 0], "current": b[:, 1], "voltage": b[:, 2], "measured_current": b[:, 3]}

    def _sense_battery(self, cur: np.ndarray, moving: np.ndarray, z: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Charge used, bus current (true and measured) and voltage, from the motor and gripper loads."""
        bt, gr = self.config["battery"], self.config["gripper"]
        dt = self.control_dt
        z_batt = z["battery"]
        ib = bt["electronics_current"] + np.abs(cur).sum(axis=1) + gr["motor_current"] * moving
        used = np.array([r.used_ah for r in self._robots]) + ib * dt / 3600.0
        drop_v = (bt["full_voltage"] - bt["empty_voltage"]) * np.minimum(1.0, used / bt["capacity_ah"])
        volt = np.maximum(0.0, bt["full_voltage"] - drop_v - bt["internal_resistance"] * ib + bt["noise_sd"] * z_batt[:, 0])
        icur = ib + bt["noise_sd"] * z_batt[:, 1]
        return {"used": used, "current": ib, "voltage": volt, "measured_current": icur}

    def _bundles(self, t: float, seq: int, prop: dict[str, np.ndarray], bat: dict[str, np.ndarray]) -> dict[int, dict]:
        """The per-robot sensor bundles (JSON ``sensors`` payloads); clears the latched bumps."""
        irl, beams, forcel = prop["ir"].tolist(), prop["break_beam"].tolist(), prop["force"].tolist()
        wsl, curl = prop["wheel_speed"].tolist(), prop["motor_current"].tolist()
        voltl, icurl, ibl, usedl = (bat[k].tolist() for k in ("voltage", "measured_current", "current", "used"))
        sensors: dict[int, dict] = {}
        for i, r in enumerate(self._robots):
            r.used_ah = usedl[i]
            r.battery_current = ibl[i]
            r.motor_current = curl[i]
            bm = r.bump
            r.bump = 0
            sensors[r.rid] = {
                "robot": r.rid, "stamp": t, "seq": seq,
                "ir": irl[i][:N_IR], "ir_gripper": irl[i][N_IR:],
                "bump": list(_BUMP_BITS[bm]), "break_beam": beams[i],
                "gripper": {"position": min(1.0, max(0.0, r.grip_pos)), "height": min(1.0, max(0.0, r.lift_h)),
                            "force": forcel[i]},
                "motor_current": curl[i], "wheel_speed": wsl[i],
                "battery": {"voltage": voltl[i], "current": icurl[i]},
            }
        return sensors

    def _deliver(self, res: TickResult, t: float) -> None:
        """Radio packets due by ``t``, and the instructor's IR codes and reinforcement since the last tick."""
        rx = {rid: [] for rid in self.robot_ids}
        q = self._radio_queue
        while q and q[0][0] <= t + 1e-9:
            _, _, dst, src, pkt = heapq.heappop(q)
            rx[dst].append((src, pkt))
            self._by_id[dst].stats["radio_rx"] += 1
        res.radio_rx = rx
        res.ir_rx, self._pending_ir = self._pending_ir, {rid: [] for rid in self.robot_ids}
        res.reinforcement, self._pending_reinf = self._pending_reinf, {rid: [] for rid in self.robot_ids}
        for rid, codes in res.ir_rx.items():
            if codes:
                self._by_id[rid].stats["ir_rx"] += len(codes)
        for rid, values in res.reinforcement.items():
            if values:
                self._by_id[rid].stats["reinforcement_rx"] += len(values)

    # Sensor noise: every robot has one stream per sensor; each stream is drawn in blocks of
    # _NOISE_BLOCK ticks (one row per tick), so a reading's noise depends only on the seed, the
    # robot, the sensor and the tick, and a tick costs one slice instead of 5 draws per robot.
    def _noise(self) -> dict[str, np.ndarray]:
        B = _NOISE_BLOCK
        if self._nz_pos >= B:
            nir = N_IR + 2
            dropout = self.config["ir"]["dropout"] > 0
            for i, r in enumerate(self._robots):
                rng = r.rng
                self._nz["ir"][i] = rng["ir"].standard_normal((B, nir))
                if dropout:
                    self._nz["ir_drop"][i] = rng["ir"].random((B, nir))
                for name in ("gripper", "wheel", "motor", "battery"):
                    self._nz[name][i] = rng[name].standard_normal((B, 2))
            self._nz_pos = 0
        j = self._nz_pos
        self._nz_pos += 1
        return {k: v[:, j, :] for k, v in self._nz.items()}

    def _fixes(self, t: float, pose: np.ndarray) -> dict[int, dict]:
        pc = self.config["positioning"]
        period = 1.0 / pc["rate_hz"]
        (s1x, s1y), (s2x, s2y) = pc["stations"]
        ar = self.config["arena"]
        W, H = ar["width"], ar["height"]
        out = {}
        for i, r in enumerate(self._robots):
            if t + 1e-9 < r.next_fix:
                continue
            while r.next_fix <= t + 1e-9:
                r.next_fix += period
            x, y, th = pose[i]
            rng = r.rng["position"]
            nz = rng.normal(0.0, 1.0, 3)
            r1 = max(0.0, math.hypot(x - s1x, y - s1y) + pc["range_noise_sd"] * nz[0])
            r2 = max(0.0, math.hypot(x - s2x, y - s2y) + pc["range_noise_sd"] * nz[1])
            d = math.hypot(s2x - s1x, s2y - s1y)
            ex, ey = (s2x - s1x) / d, (s2y - s1y) / d
            a = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
            h = math.sqrt(max(0.0, r1 * r1 - a * a))
            cands = [(s1x + a * ex - h * ey, s1y + a * ey + h * ex), (s1x + a * ex + h * ey, s1y + a * ey - h * ex)]

            def score(pt):
                inside = 0 if (0 <= pt[0] <= W and 0 <= pt[1] <= H) else 1
                return (inside, (pt[0] - W / 2) ** 2 + (pt[1] - H / 2) ** 2)

            fx, fy = min(cands, key=score)
            n1, n2 = math.hypot(fx - s1x, fy - s1y), math.hypot(fx - s2x, fy - s2y)
            if n1 < 1e-6 or n2 < 1e-6:
                r.stats["fix_skipped"] += 1
                continue
            # ranges r_k = |p - s_k|: Jacobian rows are the unit vectors a, b; cov = sd^2 (J^T J)^-1
            ax, ay, bx, by = (fx - s1x) / n1, (fy - s1y) / n1, (fx - s2x) / n2, (fy - s2y) / n2
            det = ax * by - ay * bx
            if abs(det) < 0.05:  # robot near the stations' baseline: the fix is ill-conditioned
                r.stats["fix_skipped"] += 1
                continue
            sd2 = pc["range_noise_sd"] ** 2 / (det * det)  # (J^T J)^-1 = J^-1 J^-T, J^-1 = [[by,-ay],[-bx,ax]]/det
            cxx = sd2 * (by * by + ay * ay)
            cyy = sd2 * (bx * bx + ax * ax)
            out[r.rid] = {"x": float(fx), "y": float(fy), "theta": fix_yaw(float(th) + pc["heading_noise_sd"] * float(nz[2])),
                          "cov": [cxx, cyy, float(pc["heading_noise_sd"] ** 2)]}
        return out

    # ------------------------------------------------------------------ set-up helpers
    def place_robot(self, rid: int, x: float, y: float, theta: float) -> None:
        """Teleport robot ``rid`` to (x, y, theta) at rest (tests and scenario set-up only).
        A held puck moves with it."""
        r = self._by_id[rid]
        held = self._pucks[r.held] if r.held is not None else None
        if held is not None:
            lx, ly = r.body.world_to_local(held.body.position)
        r.body.position, r.body.angle = (x, y), theta
        r.body.velocity, r.body.angular_velocity = (0.0, 0.0), 0.0
        r.control.velocity, r.control.angular_velocity = (0.0, 0.0), 0.0
        self._drive[r.idx] = 0.0
        self._drive[r.idx, _wk.D_CZ] = 1.0
        if held is not None:
            held.body.position = r.body.local_to_world((lx, ly))
            held.body.velocity = (0.0, 0.0)
        self.space.reindex_shapes_for_body(r.body)
        r.bump = 0
        self._pose[r.idx] = (x, y, theta)

    def place_puck(self, pid: int, x: float, y: float) -> None:
        """Teleport free puck ``pid`` to (x, y) at rest (tests and scenario set-up only)."""
        p = self._pucks[pid]
        if p.held_by is not None:
            raise ValueError(f"puck {pid} is held by robot {p.held_by}")
        p.body.position, p.body.velocity, p.body.angular_velocity = (x, y), (0.0, 0.0), 0.0
        p.body.activate()
        self.space.reindex_shapes_for_body(p.body)
        p.at_home = False
        self._puck_xy[pid] = (float(x), float(y))

    # ------------------------------------------------------------------ ground truth
    def ground_truth(self, rid: int) -> dict:
        """True pose and speeds {"x","y","theta","v","w"} (m, rad, m/s, rad/s). Judges/monitors only."""
        r = self._by_id[rid]
        b = r.body
        a = b.angle
        vx, vy = b.velocity
        return {"x": float(b.position.x), "y": float(b.position.y), "theta": wrap_angle(a),
                "v": vx * math.cos(a) + vy * math.sin(a), "w": float(b.angular_velocity)}

    def carrying(self, rid: int) -> int | None:
        """Id of the puck robot ``rid`` holds, or None (ground truth)."""
        return self._by_id[rid].held

    def puck_positions(self) -> np.ndarray:
        """(n_pucks, 2) true puck positions, m."""
        return np.array([tuple(p.body.position) for p in self._pucks], dtype=float).reshape(-1, 2)

    def _puck_home(self, p: _Puck) -> bool:
        if p.at_home and not self._in_home(p.body.position):
            p.at_home = False
        return p.at_home

    def pucks_at_home(self) -> int:
        """Pucks released inside the home region (and still there, not held).

        Every puck seen at home by this call is remembered: :meth:`pucks_delivered` counts them."""
        ids = [i for i, p in enumerate(self._pucks) if self._puck_home(p)]
        self._ever_home.update(ids)
        return len(ids)

    def pucks_delivered(self) -> int:
        """Distinct pucks that have been at home at any call of :meth:`pucks_at_home` (first deliveries)."""
        return len(self._ever_home)

    def snapshot(self) -> dict:
        """The whole arena as a world_snapshot payload (ground truth, for viewers and judges)."""
        ar = self.config["arena"]
        robots = []
        for r in self._robots:
            g = self.ground_truth(r.rid)
            robots.append({"id": r.rid, "x": g["x"], "y": g["y"], "theta": g["theta"], "v": float(g["v"]), "w": g["w"],
                           "gripper": {"position": float(r.grip_pos), "height": float(r.lift_h)},
                           "carrying": r.held, "radio_tx": r.radio_tx})
            r.radio_tx = False
        pucks = [{"id": p.pid, "x": float(p.body.position.x), "y": float(p.body.position.y),
                  "held_by": p.held_by, "at_home": self._puck_home(p)} for p in self._pucks]
        return {"stamp": self.time, "day": self.is_day, "day_phase": self.day_phase,
                "arena": {"width": ar["width"], "height": ar["height"], "home": list(ar["home"]),
                          "obstacles": [list(o) for o in ar["obstacles"]]},
                "robots": robots, "pucks": pucks}
