"""Unit tests of the headless world (sim_bridge.world) against known geometry."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from msgs_json import codec
from sim_bridge.world import World
from msgs_json.arena import ConfigError, load_config

QUIET = {"ir": {"noise_sd": 0.0}, "gripper": {"force_noise": 0.0}, "robot": {"wheel_speed_noise": 0.0}}


def quiet_world(n_robots=1, seed=0, **over):
    cfg = json.loads(json.dumps(QUIET))
    for k, v in over.items():
        cfg.setdefault(k, {}).update(v)
    return World(cfg, n_robots=n_robots, seed=seed)


def clear_pucks(world, keep=()):
    """Park every puck not in ``keep`` in a row along the top wall, out of the way."""
    W, H = world.config["arena"]["width"], world.config["arena"]["height"]
    for pid in range(world.n_pucks):
        if pid not in keep:
            world.place_puck(pid, W - 0.05 - 0.07 * (pid % 30), H - 0.05 - 0.07 * (pid // 30))


R = 0.15  # default base radius


# ---------------------------------------------------------------- IR

@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(d=st.floats(min_value=0.02, max_value=0.38))
def test_ir_range_to_wall_at_known_distance(d):
    w = quiet_world()
    clear_pucks(w)
    # facing -x with the front sensor (on the rim, at x = d) d metres from the wall x = 0
    w.place_robot(1, R + d, 1.8, math.pi)
    s = w.step().sensors[1]
    assert s["ir"][0] == pytest.approx(d, abs=1e-6), f"front IR should read the wall {d:.3f} m away, got {s['ir']}"
    assert s["ir"][4] == w.config["ir"]["max_range"], "the rear IR sees nothing and must report max range"
    # sensor 1 (45 deg CCW of the heading) sits at x = R + d - R cos45 and points along (-1,-1)/sqrt2
    diag = (R + d - R * math.cos(math.pi / 4)) * math.sqrt(2)
    expect = diag if diag < 0.4 else 0.4
    assert s["ir"][1] == pytest.approx(expect, abs=1e-6)


def test_ir_noise_is_unbiased_and_range_limited():
    w = World(n_robots=1, seed=3)
    clear_pucks(w)
    w.place_robot(1, R + 0.2, 1.8, math.pi)
    vals = [w.step().sensors[1]["ir"][0] for _ in range(200)]
    sd = w.config["ir"]["noise_sd"]
    assert np.mean(vals) == pytest.approx(0.2, abs=4 * sd / math.sqrt(200) + 1e-3)
    assert np.std(vals) == pytest.approx(sd, rel=0.3)
    assert all(0 <= v <= w.config["ir"]["max_range"] for v in vals)


def test_ir_sees_another_robot_and_tip_sensors_see_pucks():
    w = quiet_world(n_robots=2)
    clear_pucks(w, keep=(0,))
    w.place_robot(1, 2.0, 1.8, 0.0)
    w.place_robot(2, 2.0 + 2 * R + 0.25, 1.8, 0.0)   # rim to rim 0.25 m ahead (IR does not see fingers)
    w.place_puck(0, 2.0, 1.0)
    s = w.step().sensors
    assert s[1]["ir"][0] == pytest.approx(0.25, abs=1e-6)
    assert s[2]["ir"][4] == pytest.approx(0.25, abs=1e-6)
    # a puck 0.1 m ahead of robot 1's left gripper tip
    g = w.config["gripper"]
    tip_x = 2.0 + R + g["finger_length"]
    w.place_robot(2, 3.5, 1.0, 0.0)
    w.place_puck(0, tip_x + 0.1 + 0.03, 1.8 + g["open_gap"] / 2 + g["finger_radius"])
    s = w.step().sensors[1]
    assert s["ir_gripper"][0] == pytest.approx(0.1, abs=1e-6), s["ir_gripper"]
    assert s["ir"][0] == w.config["ir"]["max_range"], "the top IR looks over pucks by default"


# ---------------------------------------------------------------- bump

@pytest.mark.parametrize("k", range(2, 7))
def test_bump_segment_that_touches_a_wall(k):
    """The wall is at +x; the robot faces k*45 deg, so the contact is at -k*45 deg relative.
    (Headings 315..45 deg would put the fingers on the wall first; the front segment is tested below.)"""
    w = quiet_world()
    clear_pucks(w)
    W = w.config["arena"]["width"]
    theta = k * math.pi / 4
    # keep the gripper off the wall: only headings whose fingers point away can touch with the base
    w.place_robot(1, W - R + 0.002, 1.8, theta)
    s = w.step().sensors[1]
    expect = (-k) % 8
    assert s["bump"][expect], f"heading {k * 45} deg: expected segment {expect} pressed, got {s['bump']}"
    assert sum(s["bump"]) == 1, f"only segment {expect} should be pressed, got {s['bump']}"
    w.place_robot(1, 2.0, 1.8, theta)
    w.step()  # the contact ends during this tick, so this publish still reports it
    s = w.step().sensors[1]
    assert not any(s["bump"]), "the latch must clear after a publish once contact has ended"


def test_bump_between_two_robots_latches_both_sides():
    w = quiet_world(n_robots=2)
    clear_pucks(w)
    w.place_robot(1, 2.0, 1.8, math.pi / 2)              # faces +y
    w.place_robot(2, 2.0 - 2 * R + 0.002, 1.8, math.pi)   # on robot 1's -x side, facing away from it
    s = w.step().sensors
    # robot 1 is touched at world angle pi: relative to its heading (pi/2) that is +90 deg, segment 2
    assert s[1]["bump"][2] and sum(s[1]["bump"]) == 1, s[1]["bump"]
    # robot 2 is touched at world angle 0, behind it: segment 4
    assert s[2]["bump"][4] and sum(s[2]["bump"]) == 1, s[2]["bump"]


def test_front_bump_segment():
    w = quiet_world(n_robots=2)
    clear_pucks(w)
    w.place_robot(1, 2.0, 1.8, 0.0)
    w.place_robot(2, 2.0 + 2 * R - 0.002, 1.8 + 0.0, math.pi / 2)  # dead ahead, between... its base touches our front
    s = w.step().sensors
    assert s[1]["bump"][0], s[1]["bump"]


def test_bump_latches_contact_during_the_tick():
    w = quiet_world()
    clear_pucks(w)
    W = w.config["arena"]["width"]
    w.place_robot(1, W - R - 0.001, 1.8, math.pi)   # back to the wall, 1 mm away
    w.set_cmd_vel(1, -0.3, 0.0)                      # reverse into it
    first = w.step().sensors[1]["bump"]
    assert first[4], f"reversing into the wall must press the rear segment, got {first}"
    w.set_cmd_vel(1, 0.3, 0.0)                       # and drive away
    later = [w.step().sensors[1]["bump"][4] for _ in range(20)]
    assert not later[-1], "once clear of the wall the segment must release"
    assert W - R - w.ground_truth(1)["x"] > 0.01


# ---------------------------------------------------------------- gripper

def _robot_with_puck_in_fingers(x_ahead: float, n_robots=1, **over):
    w = quiet_world(n_robots=n_robots, **over)
    clear_pucks(w, keep=(0,))
    w.place_robot(1, 2.0, 1.8, 0.0)
    w.place_puck(0, 2.0 + R + x_ahead, 1.8)
    return w


def test_break_beams_see_a_puck_between_the_fingers():
    g = load_config()["gripper"]
    w = _robot_with_puck_in_fingers(g["inner_beam"])
    assert w.step().sensors[1]["break_beam"] == [True, False]
    w = _robot_with_puck_in_fingers(g["outer_beam"])
    assert w.step().sensors[1]["break_beam"] == [False, True]
    w = _robot_with_puck_in_fingers(g["finger_length"] + 0.2)
    assert w.step().sensors[1]["break_beam"] == [False, False]


def test_closing_on_a_puck_grasps_it_and_lifting_carries_it_through_a_fast_turn():
    w = _robot_with_puck_in_fingers(0.05)
    w.set_gripper(1, {"grip": "close"})
    for _ in range(15):
        s = w.step().sensors[1]
    assert w.carrying(1) == 0, "closing with a puck between the fingers must grasp it"
    assert s["gripper"]["position"] > 0.3, "the finger encoder stops at the puck's width"
    assert min(s["gripper"]["force"]) > 0.5, "the force strips feel the grasp"
    assert s["break_beam"][0]
    w.set_gripper(1, {"lift": "up"})
    for _ in range(15):
        s = w.step().sensors[1]
    assert s["gripper"]["height"] == 1.0
    wmax = w.config["robot"]["max_angular_speed"]
    w.set_cmd_vel(1, 0.0, wmax)
    worst = 0.0
    for _ in range(100):  # 10 s spinning at the maximum rate, ~2.4 turns
        w.step()
        gt = w.ground_truth(1)
        px, py = w.puck_positions()[0]
        lx = (px - gt["x"]) * math.cos(gt["theta"]) + (py - gt["y"]) * math.sin(gt["theta"])
        ly = -(px - gt["x"]) * math.sin(gt["theta"]) + (py - gt["y"]) * math.cos(gt["theta"])
        worst = max(worst, abs(ly), abs(lx - (R + 0.05)))
    assert w.ground_truth(1)["w"] == pytest.approx(wmax, rel=0.02)
    assert w.carrying(1) == 0, "the puck was lost in the turn"
    assert worst < 0.01, f"the carried puck moved {worst:.3f} m in the gripper during the turn"
    w.set_cmd_vel(1, w.config["robot"]["max_speed"], wmax)  # and an arc at full speed
    for _ in range(50):
        w.step()
    assert w.carrying(1) == 0
    w.set_gripper(1, {"grip": "open"})
    w.step()
    assert w.carrying(1) is None and w.stats[1]["releases"] == 1


def test_closing_on_nothing_closes_fully():
    w = _robot_with_puck_in_fingers(0.5)
    w.set_gripper(1, {"grip": "close"})
    for _ in range(12):
        s = w.step().sensors[1]
    assert w.carrying(1) is None and s["gripper"]["position"] == 0.0
    assert s["gripper"]["force"] == [0.0, 0.0]


def test_grasp_is_force_limited():
    """A puck pinned by a wall is pulled out of the gripper rather than dragged through it."""
    w = _robot_with_puck_in_fingers(0.05, gripper={"grasp_max_force": 0.2})
    w.set_gripper(1, {"grip": "close"})
    for _ in range(12):
        w.step()
    assert w.carrying(1) == 0
    w.set_cmd_vel(1, 0.0, w.config["robot"]["max_angular_speed"])  # grasped but not lifted: floor friction drags
    for _ in range(30):
        w.step()
    assert w.carrying(1) is None and w.stats[1]["grasp_lost"] == 1, \
        "with a weak grasp the floor friction of an unlifted puck must pull it free in a fast turn"


def test_puck_counts_at_home_once_released_inside_home():
    w = _robot_with_puck_in_fingers(0.05)
    assert w.pucks_at_home() == 0
    w.set_gripper(1, {"grip": "close", "lift": "up"})
    for _ in range(15):
        w.step()
    assert w.carrying(1) == 0
    hx0, hy0, hx1, hy1 = w.config["arena"]["home"]
    w.place_robot(1, (hx0 + hx1) / 2 - 0.1, (hy0 + hy1) / 2, 0.0)
    w.step()
    assert w.pucks_at_home() == 0, "a held puck is not at home yet"
    w.set_gripper(1, {"grip": "open", "lift": "down"})
    w.step()
    assert w.pucks_at_home() == 1
    snap = w.snapshot()
    assert snap["pucks"][0]["at_home"] is True and snap["pucks"][0]["held_by"] is None


def test_puck_pushed_into_home_does_not_count():
    w = quiet_world()
    clear_pucks(w, keep=(0,))
    hx0, hy0, hx1, hy1 = w.config["arena"]["home"]
    w.place_puck(0, (hx0 + hx1) / 2, (hy0 + hy1) / 2)
    w.step()
    assert w.pucks_at_home() == 0


# ---------------------------------------------------------------- drive

def test_velocity_and_acceleration_limits_and_bad_commands():
    w = quiet_world()
    clear_pucks(w)
    w.place_robot(1, 1.5, 1.8, 0.0)
    rb = w.config["robot"]
    assert w.set_cmd_vel(1, 10.0, -50.0) is True
    assert w.stats[1]["clamped_cmd"] == 1
    w.step()
    v = w.ground_truth(1)["v"]
    assert v == pytest.approx(rb["max_accel"] * w.control_dt, rel=0.05), "the speed must ramp at max_accel"
    for _ in range(20):
        w.step()
    gt = w.ground_truth(1)
    assert gt["v"] == pytest.approx(rb["max_speed"], rel=1e-3) and gt["w"] == pytest.approx(-rb["max_angular_speed"], rel=1e-3)
    for bad in [(float("nan"), 0.0), (0.0, float("inf")), ("1", 0.0), (None, None), (True, 0.0), (10**400, 0.0)]:
        assert w.set_cmd_vel(1, *bad) is False
    assert w.stats[1]["rejected_cmd"] == 6
    assert w.set_cmd_vel(99, 0.1, 0.0) is False and w.global_stats["unknown_robot"] == 1
    gt2 = w.ground_truth(1)
    assert gt2["v"] == pytest.approx(gt["v"]), "a rejected command must leave the previous one in force"
    assert w.stop_robot(1)
    for _ in range(20):
        w.step()
    assert abs(w.ground_truth(1)["v"]) < 1e-6


@settings(max_examples=60, deadline=None)
@given(cmd=st.one_of(st.none(), st.integers(), st.text(max_size=5), st.lists(st.integers(), max_size=3),
                     st.dictionaries(st.text(max_size=6), st.one_of(st.text(max_size=6), st.integers(), st.none()), max_size=3)))
def test_malformed_gripper_commands_are_rejected_and_counted(cmd):
    w = _WORLD_FOR_FUZZ
    valid = isinstance(cmd, dict) and cmd and set(cmd) <= {"grip", "lift"} and \
        cmd.get("grip", "open") in ("open", "close") and cmd.get("lift", "up") in ("up", "down")
    before = w.stats[1]["rejected_gripper"]
    assert w.set_gripper(1, cmd) is bool(valid)
    assert w.stats[1]["rejected_gripper"] == before + (0 if valid else 1)


_WORLD_FOR_FUZZ = World(n_robots=1, seed=0)


def test_stalled_motor_draws_more_current_and_battery_drains():
    w = quiet_world(motor={"noise_sd": 0.0}, battery={"noise_sd": 0.0})
    clear_pucks(w)
    W = w.config["arena"]["width"]
    w.place_robot(1, 2.0, 1.8, math.pi)
    v0 = w.step().sensors[1]["battery"]["voltage"]
    w.set_cmd_vel(1, 0.3, 0.0)
    for _ in range(15):
        free = w.step().sensors[1]
    w.place_robot(1, W - R - 0.005, 1.8, math.pi)   # back against the wall
    w.set_cmd_vel(1, -0.3, 0.0)
    for _ in range(15):
        stall = w.step().sensors[1]
    assert abs(stall["wheel_speed"][0]) < 0.02, "a stalled wheel does not turn"
    assert min(stall["motor_current"]) > 2 * max(free["motor_current"]), \
        f"stall current {stall['motor_current']} should exceed free-running {free['motor_current']}"
    assert stall["battery"]["current"] > free["battery"]["current"]
    assert stall["battery"]["voltage"] < v0


# ---------------------------------------------------------------- positioning, day/night

def test_position_fixes_arrive_at_about_1_hz_and_are_close():
    w = World(n_robots=4, seed=5)
    counts = {rid: 0 for rid in w.robot_ids}
    errs = []
    for _ in range(100):  # 10 s
        tick = w.step()
        for rid, fix in tick.positions.items():
            counts[rid] += 1
            gt = w.ground_truth(rid)
            errs.append(math.hypot(fix["x"] - gt["x"], fix["y"] - gt["y"]))
            assert all(c > 0 for c in fix["cov"])
    assert all(9 <= c <= 11 for c in counts.values()), counts
    assert np.mean(errs) < 0.1, f"mean fix error {np.mean(errs):.3f} m"
    assert np.mean(errs) > 0.0, "fixes must be noisy"


def test_day_night_cycle():
    w = World({"day_night": {"day_length": 1.0, "night_length": 0.5}}, n_robots=1)
    seen = []
    for _ in range(30):
        w.step()
        seen.append((round(w.time, 3), w.is_day, w.day_phase))
    day = {t for t, d, _ in seen if d}
    assert 0.5 in day and 1.6 in day and 1.2 not in day and 2.9 not in day
    assert all(0 <= p < 1 for _, _, p in seen)


# ---------------------------------------------------------------- determinism, schemas

def _run(seed, n_ticks=60, world=None):
    w = world if world is not None else World(n_robots=3, seed=seed)
    rng = np.random.default_rng(1234)  # the same commands for both runs
    traj, bundles = [], []
    for k in range(n_ticks):
        for rid in w.robot_ids:
            w.set_cmd_vel(rid, float(rng.uniform(-0.1, 0.3)), float(rng.uniform(-1.5, 1.5)))
            if k % 10 == 0:
                w.radio_send(rid, bytes([0x10 | rid, k, 0, 0, 0, 0]))
        tick = w.step()
        traj.append([tuple(w.ground_truth(r).values()) for r in w.robot_ids])
        bundles.append((tick.sensors, tick.positions, tick.radio_rx))
    return traj, bundles, w


def test_same_seed_same_trajectories_and_readings():
    a_traj, a_b, wa = _run(7)
    b_traj, b_b, _ = _run(7)
    assert a_traj == b_traj, "same seed and commands must give identical trajectories"
    assert a_b == b_b, "same seed and commands must give identical sensor readings"
    c_traj, c_b, _ = _run(8)
    assert [t[0] for t in a_b] != [t[0] for t in c_b], "a different seed must change the noise"
    # reset(seed) rebuilds the same world: replaying the commands replays everything
    for _ in range(5):
        wa.step()
    wa.reset(7)
    assert wa.time == 0.0
    r_traj, r_b, _ = _run(7, world=wa)
    assert r_traj == a_traj and r_b == a_b, "reset(seed) must replay the run exactly"


def test_robot_noise_streams_do_not_depend_on_the_number_of_robots():
    w1 = World(n_robots=1, seed=11)
    w2 = World({"arena": {"home": [0.0, 0.0, 1.2, 1.2]}}, n_robots=2, seed=11)
    w2.place_robot(2, 4.0, 3.0, 0.0)
    s1 = w1.step().sensors[1]
    s2 = w2.step().sensors[1]
    assert s1["wheel_speed"] == s2["wheel_speed"] and s1["gripper"]["force"] == s2["gripper"]["force"]


def test_sensor_bundles_and_snapshot_validate():
    w = World(n_robots=4, seed=0)
    for rid in w.robot_ids:
        w.set_cmd_vel(rid, 0.3, 0.5)
    for _ in range(30):
        tick = w.step()
    for rid, s in tick.sensors.items():
        codec.validate("sensors", s)
        json.dumps(s, allow_nan=False)
    snap = w.snapshot()
    codec.validate("world_snapshot", snap)
    assert len(snap["robots"]) == 4 and len(snap["pucks"]) >= 20


def test_default_arena_matches_the_paper_layout():
    w = World(seed=0)
    hx0, hy0, hx1, hy1 = w.config["arena"]["home"]
    assert w.n_pucks >= 20 and w.robot_ids == [1, 2, 3, 4]
    for rid in w.robot_ids:
        gt = w.ground_truth(rid)
        assert hx0 + R <= gt["x"] <= hx1 - R and hy0 + R <= gt["y"] <= hy1 - R, "robots start parked at home"
    pp = w.puck_positions()
    cx, cy = w.config["pucks"]["cluster_center"]
    assert np.all(np.hypot(pp[:, 0] - cx, pp[:, 1] - cy) <= w.config["pucks"]["cluster_radius"] + 1e-9)
    assert not np.any((pp[:, 0] <= hx1) & (pp[:, 1] <= hy1)), "pucks start away from home"


# ---------------------------------------------------------------- config validation

@pytest.mark.parametrize("cfg, key", [
    ({"radio": {"lost": 0.1}}, "radio.lost"),
    ({"radio": {"loss": 1.5}}, "radio.loss"),
    ({"arena": {"width": "wide"}}, "arena.width"),
    ({"arena": {"home": [0, 0, 9, 1]}}, "arena.home"),
    ({"arena": {"home": [0, 0, 0.4, 0.4]}}, "arena.home"),
    ({"physics": {"control_dt": 0.015}}, "physics.control_dt"),
    ({"pucks": {"cluster_center": [0.5, 0.5]}}, "pucks.cluster_center"),
    ({"pucks": {"count": 500, "cluster_radius": 0.1}}, "pucks.cluster_radius"),
    ({"gripper": {"open_gap": 0.05}}, "gripper.open_gap"),
    ({"robots": {"start": "poses", "poses": [[1, 1, 0]] * 3}}, "robots.poses"),
    ({"robots": {"start": "poses", "poses": [[1, 1, 0], [2, 2, 0], [3, 3, 0], [9, 1, 0]]}}, r"robots.poses.3"),
])
def test_config_errors_name_the_key(cfg, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        World(cfg, n_robots=4)


def test_config_file_errors_are_clear(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_config(p)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.json")
    p.write_text(json.dumps({"day_night": {"day_length": 42.0}}))
    assert load_config(p)["day_night"]["day_length"] == 42.0
    with pytest.raises(ConfigError, match="n_robots"):
        World(n_robots=0)


def test_a_long_idle_robot_still_obeys_commands():
    """pymunk puts idle bodies to sleep; a parked robot must wake when commanded."""
    w = quiet_world()
    clear_pucks(w)
    w.place_robot(1, 2.0, 1.8, 0.0)
    for _ in range(30):  # 3 s idle, beyond the sleep threshold
        w.step()
    w.set_cmd_vel(1, 0.2, 0.0)
    for _ in range(10):
        w.step()
    assert w.ground_truth(1)["x"] > 2.05, "the robot did not move after a long idle"


def test_many_robot_sensing_path_agrees_with_the_single_cast_path():
    """With >= 8 robots the numpy path casts the top IR ring separately against robots only; same readings,
    and the same as the compiled caster's."""
    from msgs_json.arena import scaled_config

    cfg = scaled_config(9)
    for k, v in QUIET.items():
        cfg[k].update(v)
    cfg["motor"]["noise_sd"] = cfg["battery"]["noise_sd"] = 0.0
    w = World(cfg, n_robots=9, seed=2)
    assert len(w._plain_rows) > 0, "the split path should be active for 9 robots"
    for rid in w.robot_ids:
        w.set_cmd_vel(rid, 0.3, 0.2 * rid)
    for _ in range(40):
        w.step()
    cx, cy = w.config["arena"]["width"] / 2, w.config["arena"]["height"] / 2
    w.place_robot(1, cx, cy, 0.0)
    w.place_robot(2, cx + 0.5, cy, 0.0)
    compiled = w._sense().sensors  # the numba kernel (sim_bridge.world_kernel), when available
    w._use_kernel = False  # the numpy reference path, split and then single
    split = w._sense().sensors
    w._plain_rows = np.zeros(0, dtype=int)
    w._low_rows = np.arange(len(w._ray_owner))
    single = w._sense().sensors
    for rid in w.robot_ids:
        assert split[rid]["ir"] == single[rid]["ir"] and split[rid]["ir_gripper"] == single[rid]["ir_gripper"]
        assert split[rid]["break_beam"] == single[rid]["break_beam"]
        assert compiled[rid]["ir"] == split[rid]["ir"] and compiled[rid]["ir_gripper"] == split[rid]["ir_gripper"]
        assert compiled[rid]["break_beam"] == split[rid]["break_beam"]
    assert split[1]["ir"][0] <= 0.5 - 2 * R + 1e-9, "robot 2 is 0.2 m ahead of robot 1's front sensor"


_ANY = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                 st.text(max_size=4), st.binary(max_size=8))


@settings(max_examples=25, deadline=None)
@given(cmds=st.lists(st.tuples(st.sampled_from(["vel", "grip", "radio", "ir", "reinf"]), _ANY, _ANY), max_size=30))
def test_garbage_commands_never_crash_and_bundles_stay_valid(cmds):
    w = World(n_robots=2, seed=1)
    for k, (what, a, b) in enumerate(cmds):
        rid = 1 + k % 2
        if what == "vel":
            w.set_cmd_vel(rid, a, b)
        elif what == "grip":
            w.set_gripper(rid, {"grip": a} if k % 3 else {"lift": b})
        elif what == "radio":
            w.radio_send(rid, a)
        elif what == "ir":
            w.instructor_ir(a, targets=b if isinstance(b, list) else None)
        else:
            w.instructor_reinforcement(a)
        if k % 5 == 0:
            tick = w.step()
            for s in tick.sensors.values():
                codec.validate("sensors", s)
    codec.validate("world_snapshot", w.snapshot())


@pytest.mark.parametrize("offset", [0.0, 0.02])
def test_driving_onto_a_puck_breaks_the_beam_and_closing_picks_it_up(offset):
    w = quiet_world()
    clear_pucks(w, keep=(0,))
    w.place_robot(1, 2.0, 1.8, 0.0)
    w.place_puck(0, 2.6, 1.8 + offset)
    w.set_cmd_vel(1, 0.2, 0.0)
    for _ in range(60):
        s = w.step().sensors[1]
        if s["break_beam"][0]:
            break
    assert s["break_beam"][0], "driving onto the puck must break the inner beam"
    w.stop_robot(1)
    w.set_gripper(1, {"grip": "close", "lift": "up"})
    for _ in range(25):
        s = w.step().sensors[1]
    assert w.carrying(1) == 0 and s["gripper"]["height"] == 1.0


def test_lift_holds_while_a_grip_closes():
    w = quiet_world()
    clear_pucks(w)
    w.set_gripper(1, {"lift": "up"})
    for _ in range(12):
        w.step()
    w.set_gripper(1, {"grip": "close"})
    heights = [w.step().sensors[1]["gripper"]["height"] for _ in range(12)]
    assert heights == [1.0] * 12, f"closing an empty raised gripper must not lower it: {heights}"
