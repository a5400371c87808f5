"""The headless world's compiled inner loops (sim_bridge.world_kernel) against its numpy/Python reference path.

The kernel must change nothing: same seed, same readings, bit for bit. Each test names the part it compares."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sim_bridge import world_kernel as wk
from sim_bridge.world import World

from msgs_json.arena import load_config, scaled_config

pytestmark = pytest.mark.skipif(wk.numba is None, reason="numba is not installed")


def test_struct_layout_self_check_passes_on_this_pymunk():
    """Without it the world silently falls back to its (slower) Python reads; this says so."""
    assert wk.available(), "world_kernel's struct offsets do not match this pymunk build (see world_kernel.layout_ok)"
    assert World(n_robots=2, seed=0)._use_kernel


def _drive(w: World, k: int, rng: np.random.Generator, ticks) -> list:
    """Bench-like controller plus random gripper commands, radio and instructor input; returns every tick's output."""
    rb = w.config["robot"]
    vmax, wmax = rb["max_speed"], rb["max_angular_speed"]
    out = []
    for t in range(ticks):
        tick = w.step()
        out.append((tick.time, tick.sensors, tick.positions, tick.radio_rx, tick.ir_rx, tick.reinforcement))
        for rid, s in tick.sensors.items():
            ir = s["ir"]
            if min(ir[0], ir[1], ir[7]) < 0.25 or any(s["bump"]):
                w.set_cmd_vel(rid, 0.0, wmax if ir[1] >= ir[7] else -wmax)
            else:
                w.set_cmd_vel(rid, vmax, 0.2 * wmax * math.sin(0.05 * (k + t) + rid))
            if rng.random() < 0.05:
                w.set_gripper(rid, {"grip": str(rng.choice(["open", "close"])), "lift": str(rng.choice(["up", "down"]))})
            if (k + t) % 10 == rid % 10:
                w.radio_send(rid, bytes([0x10 | (rid & 0x0F), 1, 2, 3, 4, 5]))
        if t % 25 == 0:
            w.instructor_reinforcement(1)
            w.instructor_ir(7)
    return out


@pytest.mark.parametrize("n_robots", [3, 9])
def test_compiled_world_equals_the_python_path_tick_for_tick(n_robots):
    """Physics steps, body reads, rays, proprioception, battery and activation: all outputs and the final
    state equal between a world on the kernel and one on the reference path, same seed, same commands."""
    cfg = load_config() if n_robots <= 4 else scaled_config(n_robots)
    a, b = World(cfg, n_robots=n_robots, seed=5), World(cfg, n_robots=n_robots, seed=5)
    b._use_kernel = False
    # a puck right between robot 1's fingers, so that grasps, lifts and held-puck beams happen early
    for w in (a, b):
        g = w.ground_truth(1)
        w.place_puck(0, g["x"] + 0.2 * math.cos(g["theta"]), g["y"] + 0.2 * math.sin(g["theta"]))
        w.set_gripper(1, {"grip": "close", "lift": "up"})
    ra, rb = _drive(a, 0, np.random.default_rng(1), 300), _drive(b, 0, np.random.default_rng(1), 300)
    assert a.stats[1]["grasps"] >= 1, "the scenario should include a grasp"
    for ta, tb in zip(ra, rb):
        assert ta == tb, f"tick at t={ta[0]:.1f} s differs between the compiled and the Python path"
    assert a.snapshot() == b.snapshot() and a.stats == b.stats


def _random_state(w: World, rng: np.random.Generator) -> None:
    """Robots and pucks scattered close together (many hits), some pucks held, some fingers raised."""
    W, H = w.config["arena"]["width"], w.config["arena"]["height"]
    half = 0.25 * math.sqrt(w.n_robots)  # a crowd, not spread over the whole (scaled) arena
    for rid in w.robot_ids:
        w.place_robot(rid, rng.uniform(max(0.3, W / 2 - half), min(W - 0.3, W / 2 + half)),
                      rng.uniform(max(0.3, H / 2 - half), min(H - 0.3, H / 2 + half)), rng.uniform(-math.pi, math.pi))
    for pid in range(w.n_pucks):
        if rng.random() < 0.5 and w._pucks[pid].held_by is None:
            rid = int(rng.integers(1, w.n_robots + 1))
            g = w.ground_truth(rid)
            d, a = rng.uniform(0.05, 0.6), g["theta"] + rng.uniform(-1.2, 1.2)
            w.place_puck(pid, min(max(g["x"] + d * math.cos(a), 0.05), W - 0.05),
                         min(max(g["y"] + d * math.sin(a), 0.05), H - 0.05))
    for r in w._robots:
        r.lift_h = float(rng.choice([0.0, 0.3, 0.7, 1.0]))
        if rng.random() < 0.3:  # pretend-hold a puck (visibility rules only; no joint is needed for rays)
            free = [p.pid for p in w._pucks if p.held_by is None]
            if free and r.held is None:
                r.held = int(rng.choice(free))
                w._pucks[r.held].held_by = r.rid


@pytest.mark.parametrize("seed", range(6))
def test_compiled_rays_equal_the_numpy_caster_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    n = [2, 5, 9, 12, 4, 16][seed]
    cfg = load_config() if n <= 4 else scaled_config(n)
    cfg["ir"]["top_sees_pucks"] = bool(seed % 2)
    cfg["ir"]["tip_sees_pucks"] = seed != 3
    w = World(cfg, n_robots=n, seed=seed)
    _random_state(w, rng)
    for _ in range(3):
        pose, *_ = w._sense_bodies()
        th = pose[:, 2:3]
        ang = (th + w._ray_ang[None, :]).reshape(-1)
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        fast = w._sense_rays(pose)
        ref = w._sense_rays_numpy(pose, dirs)
        assert fast.tobytes() == ref.tobytes(), f"rays differ: {np.flatnonzero(fast != ref)[:10]}"
        assert (ref < np.tile(w._k_range, n)).any(), "the scene should produce hits, not only max ranges"
        for r in w._robots:  # move everyone a little
            g = w.ground_truth(r.rid)
            w.place_robot(r.rid, g["x"] + rng.uniform(-0.05, 0.05), g["y"], g["theta"] + rng.uniform(-0.5, 0.5))


@pytest.mark.parametrize("seed", range(4))
def test_compiled_proprioception_equals_the_numpy_steps_bit_for_bit(seed):
    """Random kinematics, distances and noise, with zero noise and zero or saturated values mixed in."""
    rng = np.random.default_rng(seed)
    n = 7
    over = {} if seed < 2 else {"ir": {"noise_sd": 0.0, "dropout": 0.2}, "gripper": {"force_noise": 0.0},
                                "motor": {"noise_sd": 0.0}}
    w = World(over, n_robots=n, seed=seed)
    pose = np.column_stack([rng.uniform(0, 4, n), rng.uniform(0, 3, n), rng.uniform(-4, 4, n)])
    kin = rng.normal(0, 0.5, (n, 7))
    kin[:, 5:] = np.abs(kin[:, 5:]) * 30
    kin[0] = 0.0
    held = rng.random(n) < 0.5
    moving = (rng.random(n) < 0.5).astype(float)
    dist = rng.uniform(0, 0.45, (n, 12))
    dist[1, :] = w._ir_max
    dist[2, :4] = 0.0
    for r, u in zip(w._robots, rng.uniform(0, 3, n)):
        r.used_ah = float(u)  # beyond the capacity too: the voltage floor
    z = w._noise()
    fast_p, fast_b = w._sense_compiled(pose, kin, held, moving, dist, z)
    ref_p = w._sense_proprioception(pose, kin, held, dist, z)
    ref_b = w._sense_battery(ref_p["motor_current"], moving, z)
    for k in ref_p:
        assert np.asarray(fast_p[k]).tobytes() == np.asarray(ref_p[k]).tobytes(), f"proprioception '{k}' differs"
    for k in ref_b:
        assert np.asarray(fast_b[k]).tobytes() == np.asarray(ref_b[k]).tobytes(), f"battery '{k}' differs"
