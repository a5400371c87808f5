"""Draw the arena from world snapshots (msgs_json world_snapshot): the one renderer behind the demo's
picture, the reports' arena snapshots and ``socbots render``.

Colours are fixed so that pictures compare across runs (and tests can check pixels):
robot i is ``ROBOT_COLORS[(i - 1) % len(ROBOT_COLORS)]``, pucks are ``PUCK_COLOR``,
the home region ``HOME_COLOR``. Matplotlib's Agg backend: no screen needed.

One picture: :func:`render_png`. Animations (``socbots render``): :func:`frame_times` plans the
frames, :func:`snapshot_at` and :func:`rings_at` pick what each frame shows, :class:`FrameRenderer`
draws frames as RGB arrays of exactly the requested size, :func:`write_gif` / :func:`write_mp4` save them.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

ROBOT_COLORS = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#e377c2", "#8c564b"]
PUCK_COLOR = "#222222"
HOME_COLOR = "#ffe9a8"
FLOOR_DAY = "#ffffff"
FLOOR_NIGHT = "#c9cfe0"
WALL_COLOR = "#444444"
RADIO_COLOR = "#7f7f7f"
RADIO_RX_COLOR = "#17a2b8"
DEFAULT_RING_LIFE_S = 1.5  # simulated seconds a radio ring stays on screen
DEFAULT_FPS = 10.0


def robot_color(robot_id: int) -> str:
    return ROBOT_COLORS[(int(robot_id) - 1) % len(ROBOT_COLORS)]


def _mpl():
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    return plt


def draw_snapshot(ax, snap: dict, robot_radius: float = 0.15, puck_radius: float = 0.03,
                  radio_rings: Sequence[tuple] = (), title: str | None = None,
                  stamp: float | None = None, time_decimals: int = 1) -> None:
    """Draw one snapshot on a matplotlib Axes.

    radio_rings: (x, y, age 0..1) or (x, y, age, kind) of recent radio traffic, drawn as fading rings:
    kind "tx" (default) an expanding grey ring around the sender, "rx" a dotted ring around a receiver.
    stamp: the time to print in the title (s; default the snapshot's own stamp), with time_decimals.
    """
    from matplotlib.patches import Circle, Polygon, Rectangle

    arena = snap["arena"]
    w, h = arena["width"], arena["height"]
    ax.set_facecolor(FLOOR_DAY if snap.get("day", True) else FLOOR_NIGHT)
    x0, y0, x1, y1 = arena["home"]
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color=HOME_COLOR, zorder=0, lw=0))
    for ob in arena.get("obstacles", []) or []:
        ox0, oy0, ox1, oy1 = ob
        ax.add_patch(Rectangle((ox0, oy0), ox1 - ox0, oy1 - oy0, color=WALL_COLOR, zorder=1))
    walls = ax.add_patch(Rectangle((0, 0), w, h, fill=False, ec=WALL_COLOR, lw=3, zorder=1))
    for ring in radio_rings:
        x, y, age = ring[:3]
        kind = ring[3] if len(ring) > 3 else "tx"
        if kind == "rx":
            c = Circle((x, y), robot_radius * 1.3, fill=False, ec=RADIO_RX_COLOR, lw=1.5, ls=":",
                       alpha=max(0.1, 1.0 - age), zorder=2)
        else:
            r = robot_radius * (1.5 + 3.0 * age)
            c = Circle((x, y), r, fill=False, ec=RADIO_COLOR, lw=1.5, alpha=max(0.1, 1.0 - age), zorder=2)
        ax.add_patch(c)
        c.set_clip_path(walls)  # rings stay inside the arena
    for p in snap["pucks"]:
        ax.add_patch(Circle((p["x"], p["y"]), puck_radius, color=PUCK_COLOR, zorder=3, lw=0))
    for r in snap["robots"]:
        c = robot_color(r["id"])
        x, y, th = r["x"], r["y"], r["theta"]
        ax.add_patch(Circle((x, y), robot_radius, color=c, zorder=4, lw=0))
        # heading: a white wedge pointing forward
        tip = (x + robot_radius * 0.9 * math.cos(th), y + robot_radius * 0.9 * math.sin(th))
        left = (x + robot_radius * 0.35 * math.cos(th + 2.4), y + robot_radius * 0.35 * math.sin(th + 2.4))
        right = (x + robot_radius * 0.35 * math.cos(th - 2.4), y + robot_radius * 0.35 * math.sin(th - 2.4))
        ax.add_patch(Polygon([tip, left, right], closed=True, color="white", zorder=5, lw=0))
        # gripper: two fingers ahead of the base, spread by the finger encoder, thicker when lifted
        g = r.get("gripper", {})
        spread = 0.02 + 0.05 * float(g.get("position", 1.0))
        lw = 2 + 2 * float(g.get("height", 0.0))
        for side in (1, -1):
            bx = x + robot_radius * math.cos(th) - side * spread * math.sin(th)
            by = y + robot_radius * math.sin(th) + side * spread * math.cos(th)
            ax.plot([bx, bx + 0.08 * math.cos(th)], [by, by + 0.08 * math.sin(th)], color=c, lw=lw, zorder=4,
                    solid_capstyle="round")
        if r.get("carrying") is not None:
            ax.add_patch(Circle((x + (robot_radius + 0.05) * math.cos(th), y + (robot_radius + 0.05) * math.sin(th)),
                                puck_radius, color=PUCK_COLOR, ec="gold", lw=1.5, zorder=6))
        ax.text(x, y, str(r["id"]), color="black", ha="center", va="center", fontsize=8, zorder=7)
        if r.get("behaviour"):  # a headless trial's snapshot carries each robot's behaviour
            ax.text(x, y - robot_radius * 1.5, r["behaviour"], color="black", ha="center", va="top", fontsize=7,
                    zorder=7)
    ax.set_xlim(-0.05, w + 0.05)
    ax.set_ylim(-0.05, h + 0.05)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():  # the arena wall is the frame
        spine.set_visible(False)
    phase = "day" if snap.get("day", True) else "night"
    if "day_phase" in snap:
        phase += f" (phase {float(snap['day_phase']):.2f})"
    at_home = sum(1 for p in snap["pucks"] if p.get("at_home"))
    t = float(snap["stamp"] if stamp is None else stamp)
    label = f"t = {t:.{int(time_decimals)}f} s   {phase}   pucks home {at_home}/{len(snap['pucks'])}"
    ax.set_title(title or label, fontsize=10)


def figure_for(snap: dict, width_px: int = 800, height_px: int = 660, dpi: int = 100):
    plt = _mpl()
    fig = plt.figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    ax = fig.add_axes([0.02, 0.02, 0.96, 0.9])
    return fig, ax


def render_png(snap: dict, path: str, width_px: int = 800, height_px: int = 660, **kw) -> str:
    """Write one snapshot as a PNG of exactly width_px x height_px (kw: those of draw_snapshot)."""
    from PIL import Image
    with FrameRenderer(width_px, height_px) as fr:
        Image.fromarray(fr.rgb(snap, **kw)).save(path, format="PNG")
    return path


class FrameRenderer:
    """Draws snapshots into RGB arrays (height_px, width_px, 3) of uint8 on one reused figure."""

    def __init__(self, width_px: int = 800, height_px: int = 660):
        if int(width_px) < 16 or int(height_px) < 16:
            raise ValueError(f"picture size must be at least 16 x 16 pixels, not {width_px} x {height_px}")
        self.width_px, self.height_px = int(width_px), int(height_px)
        self.plt = _mpl()
        self.fig = self.plt.figure(figsize=(self.width_px / 100, self.height_px / 100), dpi=100)
        self.ax = self.fig.add_axes([0.02, 0.02, 0.96, 0.9])

    def rgb(self, snap: dict, **kw):
        import numpy as np
        self.ax.clear()
        draw_snapshot(self.ax, snap, **kw)
        self.fig.canvas.draw()
        img = np.asarray(self.fig.canvas.buffer_rgba())[:, :, :3]
        h, w = img.shape[:2]
        if (h, w) != (self.height_px, self.width_px):  # float rounding of the figure size: pad or crop
            out = np.full((self.height_px, self.width_px, 3), 255, dtype=np.uint8)
            out[:min(h, self.height_px), :min(w, self.width_px)] = img[:self.height_px, :self.width_px]
            img = out
        return np.ascontiguousarray(img)

    def close(self):
        self.plt.close(self.fig)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ---- animation planning (pure functions of the snapshots) -------------------------------------------------------
def frame_times(t_from: float, t_to: float, speedup: float, fps: float = DEFAULT_FPS) -> list[float]:
    """Simulated times (s) of the frames of an animation from t_from to t_to (both included when the
    span is a whole number of frame steps) at ``speedup`` simulated seconds per wall second."""
    if not (speedup > 0 and math.isfinite(speedup)):
        raise ValueError(f"speed-up must be a positive number, not {speedup!r}")
    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"frame rate must be a positive number, not {fps!r}")
    if t_to < t_from:
        raise ValueError(f"empty time window: {t_from:g} s to {t_to:g} s")
    step = speedup / fps
    return [t_from + k * step for k in range(frame_count(t_from, t_to, speedup, fps))]


def frame_count(t_from: float, t_to: float, speedup: float, fps: float = DEFAULT_FPS) -> int:
    """How many frames :func:`frame_times` gives, without listing them (0 for an empty window)."""
    if t_to < t_from:
        return 0
    return int(math.floor((t_to - t_from) / (speedup / fps) + 1e-9)) + 1


def time_decimals(speedup: float, fps: float = DEFAULT_FPS) -> int:
    """Decimals needed so that consecutive frame times print differently."""
    step = speedup / fps
    return max(1, int(math.ceil(-math.log10(step) - 1e-9))) if step < 1 else 1


def snapshot_at(snapshots: Sequence[dict], t: float) -> dict:
    """The latest snapshot whose stamp is at or before t (the first one if t is earlier)."""
    import bisect
    times = [float(s["stamp"]) for s in snapshots]
    i = bisect.bisect_right(times, t + 1e-9) - 1
    return snapshots[max(0, i)]


def rings_at(snap: dict, events: Sequence, t: float, life_s: float = DEFAULT_RING_LIFE_S) -> list[tuple]:
    """Radio rings to draw at time t: (x, y, age 0..1, kind) for each event (attributes t, robot, kind)
    of the last ``life_s`` seconds, centred on that robot as the snapshot places it."""
    where = {int(r["id"]): (float(r["x"]), float(r["y"])) for r in snap["robots"]}
    rings = []
    for e in events:
        age = (t - e.t) / life_s
        if 0.0 <= age < 1.0 and e.robot in where:
            rings.append((*where[e.robot], age, e.kind))
    return rings


def write_gif(frames, path: str, fps: float = DEFAULT_FPS) -> int:
    """Write RGB frames (an iterable of arrays) as a looping GIF; returns the number of frames.

    Frames are streamed to Pillow (which keeps only each frame's changed region)."""
    from PIL import Image
    count = 0

    def images():
        nonlocal count
        for f in frames:
            count += 1
            yield Image.fromarray(f)
    it = images()
    first = next(it, None)
    if first is None:
        raise ValueError("no frames to write")
    first.save(path, format="GIF", save_all=True, append_images=it, duration=int(round(1000 / fps)), loop=0)
    return count


def ffmpeg_path() -> str | None:
    """The ffmpeg program: the one bundled with the imageio-ffmpeg wheel (no root, no system package
    needed; IMAGEIO_FFMPEG_EXE overrides it), else one on PATH, else None."""
    try:
        import imageio_ffmpeg
        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        import shutil
        return shutil.which("ffmpeg")


def write_mp4(frames, path: str, width_px: int, height_px: int, fps: float = DEFAULT_FPS) -> int:
    """Pipe RGB frames to ffmpeg (H.264, yuv420p); returns the number of frames.

    Raises RuntimeError if ffmpeg is not installed or fails."""
    import subprocess
    exe = ffmpeg_path()
    if exe is None:
        raise RuntimeError("writing MP4 needs ffmpeg: the imageio-ffmpeg package bundles it (pip install "
                           "imageio-ffmpeg), or write a .gif instead")
    cmd = [exe, "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width_px}x{height_px}",
           "-r", f"{fps:g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p",
           "-vcodec", "libx264", path]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    count = 0
    try:
        for f in frames:
            proc.stdin.write(f.tobytes())
            count += 1
    except BrokenPipeError:
        pass
    finally:
        proc.stdin.close()
        err = proc.stderr.read().decode(errors="replace")
        rc = proc.wait()
    if rc != 0:
        raise RuntimeError(f"ffmpeg failed (exit {rc}): {err.strip()[-500:]}")
    return count


def world_to_pixel(x: float, y: float, snap: dict, width_px: int = 800, height_px: int = 660) -> tuple[int, int]:
    """Pixel (column, row) of arena point (x, y) in a picture made by render_png with the same size."""
    w, h = snap["arena"]["width"], snap["arena"]["height"]
    ax_x0, ax_y0, ax_w, ax_h = 0.02 * width_px, 0.02 * height_px, 0.96 * width_px, 0.9 * height_px
    span_x, span_y = w + 0.1, h + 0.1
    scale = min(ax_w / span_x, ax_h / span_y)  # equal aspect: the axes box shrinks to fit
    cx, cy = ax_x0 + ax_w / 2, ax_y0 + ax_h / 2
    px = cx + (x - (w / 2)) * scale
    py = cy + (y - (h / 2)) * scale
    return int(round(px)), int(round(height_px - py))
