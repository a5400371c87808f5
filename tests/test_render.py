"""The arena renderer and ``socbots render``: pictures of the requested size whose pixels show the robots
where the snapshots put them, animations with the planned frame count, and radio rings."""
from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from bag_helpers import moving_robots, snapshot, write_world_bag
from graph import SOCBOTS, VENV_BIN
from msgs_json.rosenv import child_env
from socbots_tools import render as R

ROBOT_R = 0.15


def rgb(hex_color: str) -> np.ndarray:
    return np.array([int(hex_color[i:i + 2], 16) for i in (1, 3, 5)], dtype=int)


def pixel(img: np.ndarray, x: float, y: float, snap: dict) -> np.ndarray:
    h, w = img.shape[:2]
    col, row = R.world_to_pixel(x, y, snap, w, h)
    return img[row, col, :3].astype(int)


def behind(robot: tuple, frac: float = 0.6) -> tuple[float, float]:
    """A point inside the robot's disc, clear of its heading wedge and id label."""
    _, x, y, th = robot
    return x - frac * ROBOT_R * math.cos(th), y - frac * ROBOT_R * math.sin(th)


def around(robot: tuple, frac: float, turn: float) -> tuple[float, float]:
    """The point at frac * radius from the robot's centre, ``turn`` radians from its heading."""
    _, x, y, th = robot
    return x + frac * ROBOT_R * math.cos(th + turn), y + frac * ROBOT_R * math.sin(th + turn)


def assert_robots_drawn(img, snap, robots, tol=12, strict=True):
    """Each robot's colour fills its disc (behind and, if strict, beside the heading wedge) and stops at its
    edge (just outside it, behind and beside, is not the robot's colour)."""
    for rob in robots:
        want = rgb(R.robot_color(rob[0]))
        inside = [behind(rob)] + ([around(rob, 0.75, a) for a in (math.pi / 2, -math.pi / 2)] if strict else [])
        for pt in inside:
            got = pixel(img, *pt, snap)
            assert np.abs(got - want).max() <= tol, f"robot {rob[0]} at {rob[1:3]}: pixel {got} at {pt}, " \
                                                    f"expected {want}"
        for a in (math.pi, math.pi / 2, -math.pi / 2):
            pt = around(rob, 1.4, a)
            got = pixel(img, *pt, snap)
            assert np.abs(got - want).max() > 60, f"robot {rob[0]}'s colour spills to {pt}: the disc is not at " \
                                                  f"{rob[1:3]} with radius {ROBOT_R}"


def run(*argv):
    return subprocess.run([SOCBOTS, *argv], capture_output=True, text=True, timeout=120, env=child_env())


@pytest.fixture
def run_bag(tmp_path):
    """Five snapshots at t = 0, 0.5, ... 2 s; the robots move 0.1 m per snapshot; robot 2 transmits at 2 s."""
    path = tmp_path / "run"
    snaps = [snapshot(0.5 * k, moving_robots(k)) for k in range(5)]
    write_world_bag(path, snaps, radio_tx=[(2.0, 2)])
    return path, snaps


# ---------------------------------------------------------------- one picture ----------------------------------------
@pytest.mark.parametrize("size", [(800, 660), (640, 480), (333, 517)])
def test_render_png_size_and_robot_pixels(tmp_path, size):
    robots = [(1, 1.0, 2.0, 0.3), (2, 3.2, 0.8, 2.0), (3, 0.6, 0.6, -1.0), (4, 4.0, 3.2, math.pi)]
    snap = snapshot(12.0, robots, pucks=[(0, 2.5, 2.5)])
    path = str(tmp_path / "one.png")
    R.render_png(snap, path, *size)
    img = np.asarray(Image.open(path).convert("RGB"))
    assert img.shape[:2] == (size[1], size[0])
    assert_robots_drawn(img, snap, robots, tol=12 if size[0] >= 600 else 40, strict=size[0] >= 600)
    if size[0] >= 600:
        assert np.abs(pixel(img, 2.5, 2.5, snap) - rgb(R.PUCK_COLOR)).max() <= 20, "puck not where placed"
        assert np.abs(pixel(img, 0.2, 1.0, snap) - rgb(R.HOME_COLOR)).max() <= 12, "home region missing"
        assert np.abs(pixel(img, 2.5, 1.5, snap) - rgb(R.FLOOR_DAY)).max() <= 5, "day floor"


def test_night_floor_and_carried_puck(tmp_path):
    robots = [(1, 2.0, 2.0, 0.0)]
    snap = snapshot(400.0, robots, day=False, pucks=[(0, 2.0 + ROBOT_R + 0.05, 2.0)], carrying={1: 0})
    path = str(tmp_path / "night.png")
    R.render_png(snap, path)
    img = np.asarray(Image.open(path).convert("RGB"))
    assert np.abs(pixel(img, 3.5, 1.0, snap) - rgb(R.FLOOR_NIGHT)).max() <= 5, "night floor"
    assert np.abs(pixel(img, 2.0 + ROBOT_R + 0.05, 2.0, snap) - rgb(R.PUCK_COLOR)).max() <= 30, "carried puck"


def test_cli_png_shows_the_last_snapshot_and_its_radio_ring(spawns, tmp_path, run_bag):
    bag, snaps = run_bag
    out = tmp_path / "last.png"
    res = run("render", str(bag), "--output", str(out), "--width", "800", "--height", "660")
    assert res.returncode == 0, res.stderr
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (660, 800, 3)
    last, first = snaps[-1], snaps[0]
    robots_last = [(r["id"], r["x"], r["y"], r["theta"]) for r in last["robots"]]
    assert_robots_drawn(img, last, robots_last)
    for r in first["robots"]:  # 0.4 m away now: the first positions are empty floor
        got = pixel(img, *behind((r["id"], r["x"], r["y"], r["theta"])), last)
        assert np.abs(got - rgb(R.robot_color(r["id"]))).max() > 60, f"robot {r['id']} drawn at its old place"
    # robot 2 transmitted at t = 2.0: a ring of radius 1.5 r around it (age 0)
    r2 = next(r for r in last["robots"] if r["id"] == 2)
    ring = [pixel(img, r2["x"] + 1.5 * ROBOT_R * math.cos(a), r2["y"] + 1.5 * ROBOT_R * math.sin(a), last)
            for a in np.linspace(0, 2 * math.pi, 24, endpoint=False)]
    near = [p for p in ring if np.abs(p - rgb(R.RADIO_COLOR)).max() <= 70]
    assert len(near) >= 12, f"no radio ring around robot 2: {ring}"
    r1 = next(r for r in last["robots"] if r["id"] == 1)
    quiet = [pixel(img, r1["x"] + 1.5 * ROBOT_R * math.cos(a), r1["y"] + 1.5 * ROBOT_R * math.sin(a), last)
             for a in np.linspace(0, 2 * math.pi, 24, endpoint=False)]
    assert all(np.abs(p - rgb(R.FLOOR_DAY)).max() <= 5 for p in quiet), "robot 1 did not transmit"


def test_cli_png_at_a_time_picks_the_snapshot_before_it(spawns, tmp_path, run_bag):
    bag, snaps = run_bag
    out = tmp_path / "at.png"
    res = run("render", str(bag), "--output", str(out), "--at", "0.7", "--json")
    assert res.returncode == 0, res.stderr
    assert '"snapshot_stamp": 0.5' in res.stdout
    img = np.asarray(Image.open(out).convert("RGB"))
    snap = snaps[1]
    assert_robots_drawn(img, snap, [(r["id"], r["x"], r["y"], r["theta"]) for r in snap["robots"]])


# ---------------------------------------------------------------- animations -----------------------------------------
def test_cli_gif_frame_count_size_and_content(spawns, tmp_path, run_bag):
    bag, snaps = run_bag
    out = tmp_path / "run.gif"
    res = run("render", str(bag), "--output", str(out), "--speedup", "1", "--fps", "10", "--width", "400",
              "--height", "330")
    assert res.returncode == 0, res.stderr
    gif = Image.open(out)
    assert gif.size == (400, 330)
    assert gif.n_frames == 21, "2 s at speed-up 1 and 10 frames/s is 21 frames (both ends)"
    for index, snap in ((0, snaps[0]), (20, snaps[-1])):
        gif.seek(index)
        img = np.asarray(gif.convert("RGB"))
        assert_robots_drawn(img, snap, [(r["id"], r["x"], r["y"], r["theta"]) for r in snap["robots"]], tol=45)


def test_cli_gif_window_and_speedup(spawns, tmp_path, run_bag):
    bag, _ = run_bag
    out = tmp_path / "part.gif"
    res = run("render", str(bag), "--output", str(out), "--from", "0.5", "--to", "1.5", "--speedup", "5",
              "--fps", "10", "--width", "200", "--height", "165", "--json")
    assert res.returncode == 0, res.stderr
    assert Image.open(out).n_frames == 3  # 0.5, 1.0, 1.5


def test_cli_mp4_works_without_a_system_ffmpeg(spawns, tmp_path, run_bag):
    bag, _ = run_bag
    out = tmp_path / "run.mp4"
    env = child_env({"PATH": str(VENV_BIN)})  # no system ffmpeg on this PATH: the imageio-ffmpeg wheel's is used
    res = subprocess.run([SOCBOTS, "render", str(bag), "--output", str(out), "--speedup", "1", "--width", "320",
                          "--height", "240"], capture_output=True, text=True, timeout=120, env=env)
    assert res.returncode == 0, res.stderr
    assert out.stat().st_size > 1000
    assert "site-packages" in R.ffmpeg_path() and "imageio_ffmpeg" in R.ffmpeg_path(), R.ffmpeg_path()
    probe = subprocess.run([R.ffmpeg_path(), "-hide_banner", "-i", str(out), "-map", "0:v:0", "-f", "null", "-"],
                           capture_output=True, text=True, timeout=60)
    assert "Video: h264" in probe.stderr and "320x240" in probe.stderr, probe.stderr[-2000:]
    frames = [ln for ln in probe.stderr.replace("\r", "\n").splitlines() if ln.startswith("frame=")]
    assert frames and int(frames[-1].split("=")[1].split()[0]) == 21, frames[-1:]


def test_cli_rejects_other_formats(spawns, tmp_path, run_bag):
    bag, _ = run_bag
    res = run("render", str(bag), "--output", str(tmp_path / "x.bmp"))
    assert res.returncode != 0 and ".png, .gif or .mp4" in res.stderr


# ---------------------------------------------------------------- planning -----------------------------------------
@settings(max_examples=80, deadline=None)
@given(st.floats(0, 1000, allow_nan=False), st.floats(0, 300, allow_nan=False), st.floats(0.05, 100),
       st.floats(1, 30))
def test_frame_times_cover_the_window_at_the_speedup(t0, span, speedup, fps):
    times = R.frame_times(t0, t0 + span, speedup, fps)
    step = speedup / fps
    assert times[0] == t0 and len(times) == math.floor(span / step + 1e-9) + 1
    assert times[-1] <= t0 + span + 1e-6 and t0 + span - times[-1] < step + 1e-6
    assert all(b - a == pytest.approx(step) for a, b in zip(times, times[1:]))
    labels = [f"{t:.{R.time_decimals(speedup, fps)}f}" for t in times[:50]]
    assert len(set(labels)) == len(labels), "consecutive frames must print different times"


def test_frame_times_rejects_bad_input():
    with pytest.raises(ValueError):
        R.frame_times(5, 4, 1)
    with pytest.raises(ValueError):
        R.frame_times(0, 4, 0)


def test_snapshot_at_and_rings_at():
    snaps = [snapshot(float(t), moving_robots(t)) for t in range(4)]
    assert R.snapshot_at(snaps, 2.5)["stamp"] == 2.0
    assert R.snapshot_at(snaps, 2.0)["stamp"] == 2.0
    assert R.snapshot_at(snaps, -1)["stamp"] == 0.0

    class E:
        def __init__(self, t, robot, kind="tx"):
            self.t, self.robot, self.kind = t, robot, kind
    rings = R.rings_at(snaps[2], [E(1.0, 1), E(1.9, 2, "rx"), E(2.5, 3), E(0.0, 3)], 2.0, life_s=1.5)
    assert [(round(a, 3), k) for _, _, a, k in rings] == [(0.667, "tx"), (0.067, "rx")]
    r1 = next(r for r in snaps[2]["robots"] if r["id"] == 1)
    assert rings[0][:2] == (r1["x"], r1["y"])


def test_frame_renderer_reuses_one_figure_and_keeps_the_size():
    with R.FrameRenderer(300, 200) as fr:
        a = fr.rgb(snapshot(0.0, moving_robots(0)))
        b = fr.rgb(snapshot(1.0, moving_robots(3)))
    assert a.shape == b.shape == (200, 300, 3) and not np.array_equal(a, b)


def test_world_track_takes_only_snapshots_valid_against_the_world_schema(tmp_path):
    """A snapshot with every key but a field of the wrong type (robots as a string) passed the old key check and
    would break the drawing later; the schema refuses it, as the nodes do."""
    from socbots_tools import bag as B
    good = [snapshot(float(k), moving_robots(k)) for k in range(3)]
    bad = dict(good[1], stamp=1.5, robots="robot 1 at (1, 2)")
    write_world_bag(tmp_path / "b", [good[0], bad, good[1], good[2]], with_clock=False)
    track = B.world_track(B.open_bag(tmp_path / "b"))
    assert track.times == [0.0, 1.0, 2.0], f"snapshots taken: {track.times}"
