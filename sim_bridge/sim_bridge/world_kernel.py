"""Compiled (numba ``njit``) inner loops of the headless world: body state reads and the ray caster.

:class:`sim_bridge.world.World` calls these once per control tick instead of a Python loop per robot
and per puck and a chain of small numpy operations:

* ``read_robots`` / ``read_pucks`` read pose, velocity and the drive joints' accumulated impulses of
  every robot, and the position of every awake puck, straight from Chipmunk's structs (``cpBody``,
  ``cpPivotJoint``, ``cpGearJoint``; the field offsets below). :func:`layout_ok` checks those offsets
  against pymunk's own getters on a scratch space; if they do not match (another pymunk build), the
  world keeps its Python reads.
* ``cast_rays`` is :func:`sim_bridge.raycast.cast` fused with the world's per-ray visibility rules
  (own body never, held pucks only by their holder's break-beams, raised fingers and the top ring
  over floor pucks), with the same arithmetic in the same order, so its distances equal the numpy
  path's bit for bit (``tests/test_world_kernel.py`` checks both on random arenas). The cosines and
  sines stay in numpy, computed by the caller, so no libm difference can enter.

Everything is compiled on first use and cached on disk (``cache=True``).
"""
from __future__ import annotations

import math

import numpy as np

try:  # numba is a dependency; without it (or with an unknown struct layout) the world uses its numpy path
    import numba
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

__all__ = ["available", "layout_ok", "address", "space_step_address", "read_robots", "read_pucks", "cast_rays",
           "substeps", "proprioception", "activate", "activate_address", "latch_contacts", "P_NAMES", "D_VT", "D_WT",
           "D_VR", "D_WR", "D_CW", "D_CZ"]

# columns of the world's drive state array (n, 6): targets, ramped references, last angular velocity given to the
# kinematic control body, and whether the control body is at rest (1.0) -- see World.step
D_VT, D_WT, D_VR, D_WR, D_CW, D_CZ = range(6)

# the parameter vector of proprioception(), in this order (World fills it from its config)
P_NAMES = ("ir_max", "ir_noise_sd", "beam_below", "squeeze_force", "force_noise", "wheel_base", "wheel_speed_noise",
           "no_load_current", "max_speed", "current_per_newton", "motor_noise_sd", "electronics_current",
           "gripper_motor_current", "control_dt", "full_voltage", "empty_voltage", "capacity_ah",
           "internal_resistance", "battery_noise_sd")

# Chipmunk 7 struct offsets in float64 words (cpFloat = double, pointers 8 bytes), checked by layout_ok()
B_P, B_V, B_A, B_W = 8, 10, 14, 15   # cpBody: p (x, y), v (x, y), a, w
B_ROOT = 31                          # cpBody: sleeping.root (NULL when awake)
B_ARBITERS = 29                      # cpBody: arbiterList
A_A, A_B, A_BODY_A, A_BODY_B = 5, 6, 7, 8   # cpArbiter: shapes a, b; bodies a, b
A_NEXT_A, A_NEXT_B, A_N = 9, 11, 15  # cpArbiter: thread_a.next, thread_b.next, n (x, y)
S_TYPE = 18                          # cpShape: collision type
PIVOT_JACC = 25                      # cpPivotJoint: jAcc (x, y)
GEAR_JACC = 18                       # cpGearJoint: jAcc
_WORDS = 32


def space_step_address() -> int:
    """The address of Chipmunk's ``cpSpaceStep`` in pymunk's extension module."""
    return _function_address("cpSpaceStep")


def activate_address() -> int:
    """The address of Chipmunk's ``cpBodyActivate``."""
    return _function_address("cpBodyActivate")


def _function_address(name: str) -> int:
    from pymunk._chipmunk_cffi import ffi, lib

    return int(ffi.cast("uintptr_t", ffi.addressof(lib, name)))


def address(cdata) -> int:
    """The address of a pymunk cffi struct pointer (``body._body``, ``constraint._constraint``)."""
    from pymunk._chipmunk_cffi import ffi

    return int(ffi.cast("uintptr_t", cdata))


_LAYOUT: bool | None = None


def available() -> bool:
    """numba imports and the struct offsets match this pymunk build."""
    return numba is not None and layout_ok()


def layout_ok() -> bool:
    """Do the struct offsets read what pymunk's getters return? (Checked once, on a scratch space.)"""
    global _LAYOUT
    if _LAYOUT is None:
        _LAYOUT = numba is not None and _check_layout()
    return _LAYOUT


def _scratch():
    """A small space: a robot-like body on a kinematic drive (pivot + gear joints) and a puck that falls asleep."""
    import pymunk

    s = pymunk.Space()
    s.sleep_time_threshold = 0.05
    b = pymunk.Body(3.0, 7.0)
    b.position, b.angle = (1.25, -2.5), 0.75
    c = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    pj = pymunk.PivotJoint(c, b, (0, 0), (0, 0))
    pj.max_bias, pj.max_force = 0.0, 30.0
    gj = pymunk.GearJoint(c, b, 0.0, 1.0)
    gj.max_bias, gj.max_force = 0.0, 5.0
    q = pymunk.Body(1.0, 1.0)
    q.position = (5.0, 5.0)
    s.add(b, pymunk.Circle(b, 0.15), c, pj, gj, q, pymunk.Circle(q, 0.1))
    return s, b, c, pj, gj, q


def _latch_scene():
    """A disc touching three others (one of collision type 3, the 'puck') at different bearings, stepped once."""
    import pymunk

    s = pymunk.Space()
    hub = pymunk.Body(1.0, 1.0)
    hub.angle = 0.3
    base = pymunk.Circle(hub, 1.0)
    s.add(hub, base)
    others = []
    for k, (x, y) in enumerate(((1.9, 0.1), (-0.4, 1.85), (-1.2, -1.4))):
        b = pymunk.Body(1.0, 1.0)
        b.position = (x, y)
        c = pymunk.Circle(b, 1.0)
        c.collision_type = 3 if k == 2 else 1
        s.add(b, c)
        others.append((b, c))
    s.step(0.001)
    return s, hub, base, others


def _latch_python(hub, base, sector: float, skip_type: int) -> int:
    """The bump bits World._latch_arbiter would set for ``hub``, through pymunk's own each_arbiter."""
    bits = [0]

    def one(arb):
        a, b = arb.shapes
        if b.collision_type == skip_type or a is not base:
            return
        n = arb.normal
        bits[0] |= 1 << (int(round((math.atan2(n.y, n.x) - hub.angle) / sector)) % 8)

    hub.each_arbiter(one)
    return bits[0]


def _check_layout() -> bool:
    import math as m

    u64 = np.uint64
    s, b, c, pj, gj, q = _scratch()
    s2, b2, c2, *_ = _scratch()
    d = np.array([[0.4, -0.9, 0.0, 0.0, 0.0, 1.0]])
    try:
        # the same drive through pymunk's setters and through the kernel, 3 ticks of 10 steps
        v = w = 0.0
        for _ in range(30):
            v, w = min(0.4, v + 0.05), max(-0.9, w - 0.2)
            c.velocity, c.angular_velocity = (v * m.cos(b.angle), v * m.sin(b.angle)), w
            s.step(0.01)
        for _ in range(3):
            substeps(space_step_address(), address(s2._space), 10, 0.01, 0.05, 0.2,
                     np.array([address(b2._body)], dtype=u64), np.array([address(c2._body)], dtype=u64), d)
        pose, kin = np.zeros((1, 3)), np.zeros((1, 5))
        read_robots(np.array([address(b._body)], dtype=u64), np.array([address(pj._constraint)], dtype=u64),
                    np.array([address(gj._constraint)], dtype=u64), pose, kin)
        cache = np.full((2, 2), -1.0)
        read_pucks(np.array([address(b._body), address(q._body)], dtype=u64), cache)
        asleep = q.is_sleeping
        activate(activate_address(), np.array([address(q._body)], dtype=u64))
        woke = asleep and not q.is_sleeping
        # compile (or load from the cache) the ray caster now, not inside a world's first tick
        cast_rays(np.zeros((1, 3)), np.ones(1), np.zeros(1), np.ones(1), np.zeros(1), np.zeros((1, 2)), np.ones(1),
                  np.zeros(1, dtype=np.int64), np.zeros((1, 2)), np.ones((1, 2)), 0.15, np.zeros((1, 2)), 0.03,
                  np.full(1, -1, dtype=np.int64), np.zeros(1, dtype=bool), False, True, 1.0, np.empty(1))
        # and proprioception, with the array layouts World passes: noise rows are views into (n, block, k) arrays,
        # strided for n > 1 and contiguous for n == 1 (numpy ignores the stride of a length-1 axis)
        for n in (1, 2):
            z10, z2 = np.zeros((n, 4, 10))[:, 0, :], np.zeros((n, 4, 2))[:, 0, :]
            proprioception(np.ones(len(P_NAMES)), np.zeros((n, 12)), np.zeros((n, 10), dtype=bool), z10, z2, z2, z2,
                           z2, np.ones(n), np.zeros(n), np.zeros((n, 7)), np.zeros(n, dtype=bool), np.zeros(n),
                           np.zeros(n), np.empty((n, 10)), np.empty((n, 2), dtype=bool), np.empty((n, 2)),
                           np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 4)))
        ls, hub, base, _ = _latch_scene()
        want_bits = _latch_python(hub, base, 2 * m.pi / 8, 3)
        got = np.zeros(1, dtype=np.int64)
        latch_contacts(np.array([address(hub._body)], dtype=u64), np.array([address(base._shape)], dtype=u64),
                       np.zeros(1, dtype=np.int64), np.array([[0.0, 0.0, hub.angle]]), 2 * m.pi / 8, 8, True, 3, got)
        latch_ok = int(got[0]) == want_bits and bin(want_bits).count("1") == 2
    except Exception:  # pragma: no cover - a numba that cannot compile this
        return False
    want = [b.position.x, b.position.y, b.angle]
    want_kin = [b.velocity.x, b.velocity.y, b.angular_velocity, pj.impulse, gj.impulse]
    same_drive = (tuple(b.position), b.angle, tuple(b.velocity), tuple(c.velocity), c.angular_velocity) == \
        (tuple(b2.position), b2.angle, tuple(b2.velocity), tuple(c2.velocity), c2.angular_velocity)
    return (latch_ok and same_drive and woke and not b.is_sleeping and pose[0].tolist() == want
            and kin[0].tolist() == want_kin and cache[0].tolist() == [b.position.x, b.position.y]
            and cache[1].tolist() == [-1.0, -1.0] and pj.impulse > 0 and gj.impulse > 0)


if numba is not None:
    def _pointer_cast(item):
        """An intrinsic turning a uint64 address into an ``item *`` (numba has no built-in for this)."""
        @intrinsic
        def cast(typingctx, addr):
            sig = types.CPointer(item)(addr)

            def codegen(context, builder, signature, args):
                return builder.inttoptr(args[0], context.get_value_type(types.CPointer(item)))

            return sig, codegen

        return cast

    _f64ptr = _pointer_cast(types.float64)
    _u64ptr = _pointer_cast(types.uint64)

    @intrinsic
    def _call_space_step(typingctx, fn, space, dt):
        """Call ``cpSpaceStep(space, dt)`` through its address (a run-time argument, so the kernel caches)."""
        sig = types.void(fn, space, dt)

        def codegen(context, builder, signature, args):
            ir = cgutils.ir  # llvmlite.ir, as numba's own code generators use it

            vp = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [vp, ir.DoubleType()])
            builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [builder.inttoptr(args[1], vp), args[2]])
            return context.get_dummy_value()

        return sig, codegen

    @intrinsic
    def _call_activate(typingctx, fn, body):
        """Call ``cpBodyActivate(body)`` through its address."""
        sig = types.void(fn, body)

        def codegen(context, builder, signature, args):
            ir = cgutils.ir  # llvmlite.ir, as numba's own code generators use it

            vp = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [vp])
            builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [builder.inttoptr(args[1], vp)])
            return context.get_dummy_value()

        return sig, codegen

    @numba.njit(cache=True)
    def activate(fn, bodies):
        """``cpBodyActivate`` on every body, in order (pymunk's Body.activate, without a Python call each)."""
        for i in range(bodies.shape[0]):
            _call_activate(fn, bodies[i])

    @numba.njit(cache=True)
    def latch_contacts(bodies, bases, which, pose, sector, n_bump, skip_pucks, ct_puck, bits):
        """Bump bits of the contacts that persist through a tick, for robots ``which``: World._latch_arbiter over
        pymunk's Body.each_arbiter, from the structs. Walks the body's arbiter list as cpBodyEachArbiter does
        (the body's own shape first, the normal pointing away from it); a contact of the robot's base, unless the
        other shape is a puck and ``skip_pucks``, sets the bit of the segment it bears on."""
        for w in range(which.shape[0]):
            i = which[w]
            body = bodies[i]
            arb = numba.carray(_u64ptr(body), (_WORDS,))[B_ARBITERS]
            while arb != 0:
                au = numba.carray(_u64ptr(arb), (A_N + 2,))
                swapped = au[A_BODY_B] == body
                nxt = au[A_NEXT_A] if au[A_BODY_A] == body else au[A_NEXT_B]
                own, other = (au[A_B], au[A_A]) if swapped else (au[A_A], au[A_B])
                if own == bases[i] and not (skip_pucks and numba.carray(_u64ptr(other), (S_TYPE + 1,))[S_TYPE] == ct_puck):
                    af = numba.carray(_f64ptr(arb), (A_N + 2,))
                    nx, ny = af[A_N], af[A_N + 1]
                    if swapped:
                        nx, ny = nx * -1.0, ny * -1.0
                    k = int(round((math.atan2(ny, nx) - pose[i, 2]) / sector)) % n_bump
                    bits[i] |= 1 << k
                arb = nxt

    @numba.njit(cache=True)
    def substeps(step_fn, space, n_sub, dt, dv, dw, bodies, controls, d):
        """``n_sub`` physics steps; before each, every robot's drive references are ramped towards the targets
        (at most ``dv``, ``dw`` per step) and written to its kinematic control body along the body's heading,
        exactly as World's Python loop does through pymunk's setters (which, for a kinematic body, only store)."""
        n = bodies.shape[0]
        for _ in range(n_sub):
            for i in range(n):
                vt, wt, v, w = d[i, D_VT], d[i, D_WT], d[i, D_VR], d[i, D_WR]
                if v != vt:
                    v = vt if abs(vt - v) <= dv else (v + dv if vt > v else v - dv)
                    d[i, D_VR] = v
                if w != wt:
                    w = wt if abs(wt - w) <= dw else (w + dw if wt > w else w - dw)
                    d[i, D_WR] = w
                c = numba.carray(_f64ptr(controls[i]), (_WORDS,))
                if v == 0.0 and w == 0.0:
                    if d[i, D_CZ] == 0.0:
                        c[B_V] = 0.0
                        c[B_V + 1] = 0.0
                        c[B_W] = 0.0
                        d[i, D_CW] = 0.0
                        d[i, D_CZ] = 1.0
                    continue
                a = numba.carray(_f64ptr(bodies[i]), (_WORDS,))[B_A]
                c[B_V] = v * math.cos(a)
                c[B_V + 1] = v * math.sin(a)
                if w != d[i, D_CW]:  # a kinematic body keeps its angular velocity
                    c[B_W] = w
                    d[i, D_CW] = w
                d[i, D_CZ] = 0.0
            _call_space_step(step_fn, space, dt)

    @numba.njit(cache=True)
    def read_robots(bodies, pivots, gears, pose, kin):
        """pose[i] = (x, y, angle); kin[i] = (vx, vy, w, |pivot jAcc|, |gear jAcc|) (impulses, N s / N m s)."""
        for i in range(bodies.shape[0]):
            b = numba.carray(_f64ptr(bodies[i]), (_WORDS,))
            pose[i, 0] = b[B_P]
            pose[i, 1] = b[B_P + 1]
            pose[i, 2] = b[B_A]
            kin[i, 0] = b[B_V]
            kin[i, 1] = b[B_V + 1]
            kin[i, 2] = b[B_W]
            pj = numba.carray(_f64ptr(pivots[i]), (PIVOT_JACC + 2,))
            jx, jy = pj[PIVOT_JACC], pj[PIVOT_JACC + 1]
            kin[i, 3] = math.sqrt(jx * jx + jy * jy)  # cpvlength, as pymunk's PivotJoint.impulse
            gj = numba.carray(_f64ptr(gears[i]), (GEAR_JACC + 1,))
            kin[i, 4] = abs(gj[GEAR_JACC])

    @numba.njit(cache=True)
    def read_pucks(bodies, cache):
        """cache[k] = position of body k unless it is asleep (a sleeping body has not moved)."""
        for k in range(bodies.shape[0]):
            root = numba.carray(_u64ptr(bodies[k]), (_WORDS,))[B_ROOT]
            if root == 0:
                b = numba.carray(_f64ptr(bodies[k]), (_WORDS,))
                cache[k, 0] = b[B_P]
                cache[k, 1] = b[B_P + 1]

    @numba.njit(cache=True)
    def cast_rays(pose, cth, sth, dir_x, dir_y, ray_off, ray_range, ray_kind, seg_a, seg_e, robot_r,
                  pucks, puck_r, holder, lifted, top_sees, tip_sees, reach2, out):
        """Distances of every robot's rays (n * per, robot-major) into ``out``; see the module docstring.

        pose (n, 3); cth, sth (n,) cos/sin of the headings; dir_x, dir_y (n * per,) unit directions; ray_off (per, 2),
        ray_range (per,), ray_kind (per,) 0 top / 1 tip / 2 beam; seg_a, seg_e (S, 2) wall start points and
        end - start; pucks (m, 2); holder (m,) index of the robot holding each puck or -1; lifted (n,) fingers up.
        """
        n = pose.shape[0]
        per = ray_off.shape[0]
        m = pucks.shape[0]
        S = seg_a.shape[0]
        near = np.empty(n + m, dtype=np.int64)
        r2r = robot_r * robot_r
        r2p = puck_r * puck_r
        for i in range(n):
            px, py = pose[i, 0], pose[i, 1]
            # circles this robot's rays can reach (the others give t beyond max range anyway)
            kn = 0
            for j in range(n):
                if j != i:
                    ddx, ddy = pose[j, 0] - px, pose[j, 1] - py
                    if ddx * ddx + ddy * ddy <= reach2:
                        near[kn] = j
                        kn += 1
            for q in range(m):
                ddx, ddy = pucks[q, 0] - px, pucks[q, 1] - py
                if ddx * ddx + ddy * ddy <= reach2:
                    near[kn] = n + q
                    kn += 1
            c, s = cth[i], sth[i]
            for k in range(per):
                row = i * per + k
                ox_, oy_ = ray_off[k, 0], ray_off[k, 1]
                ox = px + c * ox_ - s * oy_
                oy = py + s * ox_ + c * oy_
                dx, dy = dir_x[row], dir_y[row]
                best = ray_range[k]
                for g in range(S):
                    ax, ay = seg_a[g, 0], seg_a[g, 1]
                    ex, ey = seg_e[g, 0], seg_e[g, 1]
                    denom = dx * ey - dy * ex
                    if abs(denom) <= 1e-12:
                        continue
                    inv = 1.0 / denom
                    qx, qy = ax - ox, ay - oy
                    t = (qx * ey - qy * ex) * inv
                    u = (qx * dy - qy * dx) * inv
                    if t >= 0.0 and u >= 0.0 and u <= 1.0 and t < best:
                        best = t
                kind = ray_kind[k]
                blind = (kind == 0 and not top_sees) or (kind >= 1 and lifted[i]) or (kind == 1 and not tip_sees)
                for a in range(kn):
                    j = near[a]
                    if j < n:
                        cxj, cyj, r2 = pose[j, 0], pose[j, 1], r2r
                    else:
                        h = holder[j - n]
                        if h >= 0:
                            if not (h == i and kind == 2):  # a held puck: its holder's beams only
                                continue
                        elif blind:
                            continue
                        cxj, cyj, r2 = pucks[j - n, 0], pucks[j - n, 1], r2p
                    cx, cy = cxj - ox, cyj - oy
                    proj = cx * dx + cy * dy
                    d2 = cx * cx + cy * cy - proj * proj
                    disc = r2 - d2
                    if disc < 0.0:
                        continue
                    if (cx * cx + cy * cy) <= r2:  # the ray starts inside the circle
                        t = 0.0
                    else:
                        t = proj - math.sqrt(disc)
                        if t < 0.0:
                            continue
                    if t < best:
                        best = t
                out[row] = best
    @numba.njit(cache=True)
    def proprioception(par, dist, drop, z_ir, z_grip, z_wheel, z_motor, z_batt, cth, sth, kin, held, moving, used0,
                       ir, beams, force, ws, cur, bat):
        """World._sense_proprioception and World._sense_battery (the numpy reference) in one pass, element by
        element with the same operations in the same order. ``par`` as P_NAMES; outputs: ir (n, 10), beams
        (n, 2), force (n, 2), ws (n, 2), cur (n, 2), bat (n, 4: used Ah, bus current, voltage, measured current).
        """
        (imax, ir_sd, beam_below, squeeze, force_sd, wb, ws_sd, no_load, vmax, per_newton, motor_sd, electronics,
         grip_motor, dt, v_full, v_empty, cap, r_int, bat_sd) = (par[0], par[1], par[2], par[3], par[4], par[5],
                                                               par[6], par[7], par[8], par[9], par[10], par[11],
                                                               par[12], par[13], par[14], par[15], par[16],
                                                               par[17], par[18])
        n, nir = ir.shape
        for i in range(n):
            for k in range(nir):
                raw = dist[i, k]
                if raw < imax and not drop[i, k]:  # a hit: noise, clipped as np.clip does
                    x = raw + ir_sd * z_ir[i, k]
                    x = x if x > 0.0 else 0.0
                    ir[i, k] = x if x < imax else imax
                else:
                    ir[i, k] = imax
            for k in range(2):
                beams[i, k] = dist[i, nir + k] < beam_below
                x = (squeeze if held[i] else 0.0) + force_sd * z_grip[i, k]
                force[i, k] = x if x > 0.0 else 0.0
            vf = kin[i, 0] * cth[i] + kin[i, 1] * sth[i]
            half = kin[i, 2] * wb / 2
            ws[i, 0] = (vf - half) + ws_sd * z_wheel[i, 0]
            ws[i, 1] = (vf + half) + ws_sd * z_wheel[i, 1]
            chalf = kin[i, 4] * wb / 2
            fw = kin[i, 5] / 2 + kin[i, 6] / wb
            c0 = no_load * abs(kin[i, 3] - chalf) / vmax + per_newton * fw + motor_sd * z_motor[i, 0]
            c1 = no_load * abs(kin[i, 3] + chalf) / vmax + per_newton * fw + motor_sd * z_motor[i, 1]
            cur[i, 0] = c0
            cur[i, 1] = c1
            ib = electronics + (abs(c0) + abs(c1)) + grip_motor * moving[i]
            used = used0[i] + ib * dt / 3600.0
            q = used / cap
            drop_v = (v_full - v_empty) * (1.0 if 1.0 <= q else q)
            v = v_full - drop_v - r_int * ib + bat_sd * z_batt[i, 0]
            bat[i, 0] = used
            bat[i, 1] = ib
            bat[i, 2] = v if v > 0.0 else 0.0
            bat[i, 3] = ib + bat_sd * z_batt[i, 1]
else:  # pragma: no cover
    read_robots = read_pucks = cast_rays = substeps = proprioception = activate = latch_contacts = None
