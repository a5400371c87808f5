"""``socbots record``, ``socbots replay`` and ``socbots render``: record a run, play it back, picture it.

Recordings are rosbag2 folders (``metadata.yaml`` + one ``.mcap``) holding the messages as ROS 2 CDR
under their real type names, so ``ros2 bag info/play`` and Foxglove open them too. Log times are
simulated time from ``/clock`` when the graph has one (``custom_data: socbots.time_source`` in
metadata.yaml says which).

Exit status: 0 on success (a recording stopped by Ctrl-C included); 1 with a one-line message on
stderr for bad input (missing or unreadable bag, unknown topic, empty time window, existing output); 2 with
argparse's one-line error for an option value out of its range (every rate, time and duration must be a finite
number: ``--rate`` > 0, ``render --fps`` in [0.01, 1000], ``--speedup`` in [0.001, 1e6], ...).
"""
from __future__ import annotations

import argparse
import json
import sys

from socbots_tools.argtypes import POSITIVE, integer, number

DEFAULT_RATE = 1.0
DEFAULT_SPEEDUP = 10.0
DEFAULT_WIDTH, DEFAULT_HEIGHT = 800, 660
DEFAULT_REPLAY_DELAY_S = 1.0
DEFAULT_WAIT_TIMEOUT_S = 20.0
DEFAULT_MAX_FRAMES = 5000
#: ``render --fps``: a GIF holds a frame at most 655.35 s (16 bits of centiseconds), so at least 0.01 frames/s
FPS = number(0.01, 1000.0)
#: ``render --speedup``: simulated seconds per second of video
SPEEDUP = number(0.001, 1e6)
#: a log or simulated time (s): any finite number
TIME = number()
#: a wait (s): finite, not negative
WAIT = number(0.0)


def register(sub: argparse._SubParsersAction) -> None:
    from socbots_tools.bag import DEFAULT_CLOCK_WAIT_S
    from socbots_tools.render import DEFAULT_FPS, DEFAULT_RING_LIFE_S

    r = sub.add_parser("record", help="record the live graph to a rosbag2 folder (MCAP, ROS 2 CDR)",
                       description="Record topics to a rosbag2 folder in MCAP storage until Ctrl-C (SIGINT/SIGTERM) "
                       "or --duration. With --all, topics are picked up as they appear (the graph is polled), each "
                       "with a QoS its publishers can serve; the offered QoS profiles go into metadata.yaml. Log "
                       "times are simulated time from /clock (wall time, with a warning, if no /clock appears).")
    which = r.add_mutually_exclusive_group(required=True)
    which.add_argument("--topics", nargs="+", metavar="TOPIC", help="topics to record")
    which.add_argument("--all", action="store_true", help="record every topic that has a publisher")
    r.add_argument("--output", "-o", required=True, metavar="DIR", help="bag folder to create (must not exist)")
    r.add_argument("--duration", type=POSITIVE, default=None, metavar="S",
                   help="stop after S seconds of the recording's clock (simulated seconds with /clock, else wall)")
    r.add_argument("--exclude", default=None, metavar="REGEX", help="with --all: leave out topics matching REGEX")
    r.add_argument("--clock", choices=["auto", "sim", "wall"], default="auto",
                   help="log-time source: auto (sim time once /clock is seen, wall time if there is no /clock "
                   "publisher after --clock-wait), sim (wait for /clock), wall (default auto)")
    r.add_argument("--clock-wait", type=WAIT, default=DEFAULT_CLOCK_WAIT_S, metavar="S",
                   help=f"auto: wall seconds to wait for a /clock publisher (default {DEFAULT_CLOCK_WAIT_S:g})")
    r.add_argument("--poll", type=POSITIVE, default=0.1, metavar="S",
                   help="wall seconds between graph polls for new topics (default 0.1)")
    r.add_argument("--json", action="store_true", help="print a JSON summary (counts per topic) on stdout at the end")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.set_defaults(func=cmd_record)

    p = sub.add_parser("replay", help="republish a recording onto the graph with its timing",
                       description="Republish the messages of BAG (raw CDR, recorded types and QoS) with their "
                       "recorded timing divided by --rate, so that `socbots echo` and other nodes see them live. "
                       "/clock is replayed from the bag, or made from the log times when the bag's /clock is not "
                       "replayed (see --clock), so use_sim_time nodes follow.")
    p.add_argument("bag", help="bag folder (or .mcap file)")
    p.add_argument("--rate", type=POSITIVE, default=DEFAULT_RATE,
                   help=f"speed factor, a finite number > 0 (default {DEFAULT_RATE:g})")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics (default all)")
    p.add_argument("--from", dest="t_from", type=TIME, default=None, metavar="S",
                   help="start at log time S seconds (simulated seconds in a sim-time bag)")
    p.add_argument("--to", dest="t_to", type=TIME, default=None, metavar="S", help="stop after log time S seconds")
    p.add_argument("--clock", choices=["auto", "on", "off"], default="auto",
                   help="publish /clock from log times: auto = when the bag has sim time but /clock is not "
                   "replayed (default auto)")
    p.add_argument("--delay", type=WAIT, default=DEFAULT_REPLAY_DELAY_S, metavar="S",
                   help=f"wall seconds between creating the publishers and the first message, for discovery "
                   f"(default {DEFAULT_REPLAY_DELAY_S:g})")
    p.add_argument("--wait-for-subscriber", action="append", default=[], metavar="TOPIC",
                   help="before playing, wait until TOPIC has a subscriber that the replay's publisher has matched "
                        "(repeatable)")
    p.add_argument("--wait-timeout", type=WAIT, default=DEFAULT_WAIT_TIMEOUT_S, metavar="S",
                   help=f"seconds to wait for those subscribers (default {DEFAULT_WAIT_TIMEOUT_S:g})")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout at the end")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_replay)

    d = sub.add_parser("render", help="draw a recording's arena as a PNG, GIF or MP4",
                       description="Draw the arena from the /sim/world snapshots of BAG: walls, home region, pucks, "
                       "robots with heading, gripper and carried puck, radio traffic as short-lived rings "
                       "(radio/tx or radio/rx topics, else the snapshots' radio_tx flags), simulated time and "
                       "day/night phase. FILE.png: one frame (the last snapshot in the window, or --at). "
                       "FILE.gif / FILE.mp4: an animation at --speedup (MP4 through the ffmpeg that imageio-ffmpeg bundles).")
    d.add_argument("bag", help="bag folder (or .mcap file)")
    d.add_argument("--output", "-o", required=True, metavar="FILE", help="FILE.png, FILE.gif or FILE.mp4")
    d.add_argument("--from", dest="t_from", type=TIME, default=None, metavar="S",
                   help="window start, simulated seconds (default: the first snapshot)")
    d.add_argument("--to", dest="t_to", type=TIME, default=None, metavar="S",
                   help="window end, simulated seconds (default: the last snapshot)")
    d.add_argument("--at", type=TIME, default=None, metavar="S", help="PNG: draw the state at simulated time S")
    d.add_argument("--speedup", type=SPEEDUP, default=DEFAULT_SPEEDUP, metavar="X",
                   help=f"animation: simulated seconds per second of video, 0.001..1e6 (default {DEFAULT_SPEEDUP:g})")
    d.add_argument("--fps", type=FPS, default=DEFAULT_FPS, help=f"animation frames per second, 0.01..1000 (default "
                   f"{DEFAULT_FPS:g})")
    d.add_argument("--width", type=integer(16, 8192), default=DEFAULT_WIDTH, help=f"pixels, 16..8192 (default {DEFAULT_WIDTH})")
    d.add_argument("--height", type=integer(16, 8192), default=DEFAULT_HEIGHT,
                   help=f"pixels, 16..8192 (default {DEFAULT_HEIGHT})")
    d.add_argument("--ring-life", type=POSITIVE, default=DEFAULT_RING_LIFE_S, metavar="S",
                   help=f"simulated seconds a radio ring stays visible (default {DEFAULT_RING_LIFE_S:g})")
    d.add_argument("--max-frames", type=integer(1), default=DEFAULT_MAX_FRAMES,
                   help=f"refuse animations longer than this many frames (default {DEFAULT_MAX_FRAMES})")
    d.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    d.add_argument("--quiet", action="store_true", help="no progress bar")
    d.set_defaults(func=cmd_render)


def _fail(cmd: str, msg: str) -> int:
    print(f"socbots {cmd}: {msg}", file=sys.stderr, flush=True)
    return 1


def _bar(total, quiet: bool, desc: str, unit: str):
    if quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False)


# ---------------------------------------------------------------- record ---------------------------------------------
def cmd_record(args) -> int:
    from socbots_tools import bag as B
    stop = B.StopFlag().install()  # before the heavy imports: an early Ctrl-C still ends cleanly
    topics = [t if t.startswith("/") else "/" + t for t in (args.topics or [])]
    if args.exclude and not args.all:
        return _fail("record", "--exclude leaves topics out of --all; with --topics, name only the ones you want")
    if args.exclude:
        import re
        try:
            re.compile(args.exclude)
        except re.error as exc:
            return _fail("record", f"--exclude is not a regular expression: {exc}")
    from socbots_tools import bag_nodes
    if not args.quiet:
        what = "all topics" if args.all else ", ".join(topics)
        print(f"socbots record: recording {what} to {args.output} (Ctrl-C to stop)", file=sys.stderr, flush=True)
    bar = _bar(args.duration, args.quiet, "recording", "s") if args.duration else None
    last = [0.0]

    def progress(elapsed, _n):
        if bar is not None and elapsed - last[0] >= 0.5:
            bar.update(min(elapsed, args.duration) - last[0])
            last[0] = min(elapsed, args.duration)
    try:
        summary = bag_nodes.record(args.output, topics, args.all, exclude=args.exclude, duration_s=args.duration,
                                   clock_mode=args.clock, clock_wait_s=args.clock_wait, poll_s=args.poll,
                                   ros_args=list(getattr(args, "ros_args", []) or []), on_progress=progress,
                                   stop=stop)
    except B.BagError as exc:
        return _fail("record", str(exc))
    finally:
        if bar is not None:
            bar.close()
    if summary["time_source"] == "wall" and args.clock != "wall":
        print(f"socbots record: warning: log times are wall-clock time ({summary['time_source_reason']}); "
              f"metadata.yaml custom_data {B.KEY_TIME_SOURCE}: wall", file=sys.stderr)
    if not args.quiet:
        print(f"socbots record: {summary['messages']} messages on {len(summary['topics'])} topics "
              f"({summary['time_source']} time) in {summary['output']}", file=sys.stderr)
        if summary["messages"] == 0:
            print("socbots record: warning: the bag is empty (nothing was published?)", file=sys.stderr)
    if args.json:
        print(json.dumps(summary), flush=True)
    if summary["missing_topics"]:
        return _fail("record", f"topic{'s' if len(summary['missing_topics']) > 1 else ''} "
                     f"{', '.join(summary['missing_topics'])} never appeared with a publisher; nothing recorded "
                     f"for {'them' if len(summary['missing_topics']) > 1 else 'it'}")
    return 0


# ---------------------------------------------------------------- replay ---------------------------------------------
def cmd_replay(args) -> int:
    from socbots_tools import bag as B
    stop = B.StopFlag().install()
    try:
        bag = B.Bag(args.bag)
    except B.BagError as exc:
        return _fail("replay", str(exc))
    try:
        topics = bag.check_topics(args.topics)
        start, stop_ns = B.seconds_to_ns(args.t_from), B.seconds_to_ns(args.t_to)
        if bag.message_count == 0:
            return _fail("replay", f"{args.bag} holds no messages")
        lo, hi = max(bag.start_ns, start or bag.start_ns), min(bag.end_ns, bag.end_ns if stop_ns is None else stop_ns)
        if lo > hi or sum(bag.topics[t].count for t in topics) == 0:
            return _fail("replay", f"empty time window: the bag's log times span {bag.start_ns / 1e9:.3f} to "
                         f"{bag.end_ns / 1e9:.3f} s, selected {_window(args.t_from, args.t_to)}")
        replay_clock = B.CLOCK_TOPIC in topics
        clock = args.clock == "on" or (args.clock == "auto" and not replay_clock and bag.time_source == "sim")
        if clock and replay_clock:
            return _fail("replay", "--clock on would publish /clock twice: the bag's /clock is replayed "
                         "(leave it out with --topics)")
        from socbots_tools import bag_nodes
        n_total = sum(bag.topics[t].count for t in topics)
        bar = _bar(n_total, args.quiet, "replaying", "msg")
        if not args.quiet:
            print(f"socbots replay: {n_total} messages on {len(topics)} topics at rate {args.rate:g}"
                  + (" (with /clock from log times)" if clock else ""), file=sys.stderr, flush=True)
        try:
            summary = bag_nodes.replay(bag, topics, args.rate, start, stop_ns, args.delay,
                                       [t if t.startswith("/") else "/" + t for t in args.wait_for_subscriber],
                                       args.wait_timeout, clock, ros_args=list(getattr(args, "ros_args", []) or []),
                                       on_progress=(lambda _n: bar.update(1)) if bar else None, stop=stop)
        finally:
            if bar is not None:
                bar.close()
    except B.BagError as exc:
        return _fail("replay", str(exc))
    finally:
        bag.close()
    if summary["messages"] == 0 and not summary["interrupted"]:
        return _fail("replay", f"empty time window: no message between {_window(args.t_from, args.t_to)}")
    if not args.quiet:
        print(f"socbots replay: published {summary['messages']} messages in {summary['wall_seconds']:.2f} s"
              + (" (interrupted)" if summary["interrupted"] else ""), file=sys.stderr)
    if args.json:
        print(json.dumps(summary), flush=True)
    return 0


def _window(a, b) -> str:
    return f"{'start' if a is None else f'{a:g} s'} to {'end' if b is None else f'{b:g} s'}"


# ---------------------------------------------------------------- render ---------------------------------------------
def cmd_render(args) -> int:
    import os
    from socbots_tools import bag as B
    from socbots_tools import render as R

    out = args.output
    kind = os.path.splitext(out)[1].lower().lstrip(".")
    if kind not in ("png", "gif", "mp4"):
        return _fail("render", f"--output must end in .png, .gif or .mp4, not {out!r}")
    if args.at is not None and kind != "png":
        return _fail("render", "--at draws one frame: use it with a .png output (or --from/--to for animations)")
    if kind == "mp4" and R.ffmpeg_path() is None:
        return _fail("render", "writing MP4 needs ffmpeg, which the imageio-ffmpeg package bundles; it is not "
                     "installed (pip install imageio-ffmpeg), or write a .gif")
    parent = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(parent):
        return _fail("render", f"cannot write {out}: folder {parent} does not exist")
    try:
        with B.Bag(args.bag) as bag:
            track = B.world_track(bag)
    except B.BagError as exc:
        return _fail("render", str(exc))
    t_first, t_last = track.span()
    t0 = t_first if args.t_from is None else args.t_from
    t1 = t_last if args.t_to is None else args.t_to
    window = [s for s in track.snapshots if t0 - 1e-9 <= float(s["stamp"]) <= t1 + 1e-9]
    if not window or t1 < t0:
        return _fail("render", f"empty time window: no /sim/world snapshot from {_window(args.t_from, args.t_to)} "
                     f"(the bag's snapshots span {t_first:g} to {t_last:g} s)")
    common = {"ring_life_s": args.ring_life}
    if kind == "png":
        if args.at is not None:
            if not (float(window[0]["stamp"]) - 1e-9 <= args.at <= t1 + 1e-9):
                return _fail("render", f"--at {args.at:g} s is outside the snapshots of the window "
                             f"({float(window[0]['stamp']):g} to {t1:g} s)")
            t = args.at
        else:
            t = float(window[-1]["stamp"])
        snap = R.snapshot_at(window, t)
        R.render_png(snap, out, args.width, args.height, radio_rings=R.rings_at(snap, track.radio, t,
                                                                                 common["ring_life_s"]), stamp=t)
        summary = {"output": out, "frames": 1, "width": args.width, "height": args.height, "t": t,
                   "snapshot_stamp": float(snap["stamp"]), "radio_source": track.radio_source}
    else:
        a = float(window[0]["stamp"]) if args.t_from is None else t0
        n_frames = R.frame_count(a, t1, args.speedup, args.fps)  # counted before they are listed: it may be huge
        if n_frames > args.max_frames:
            return _fail("render", f"{n_frames} frames exceed --max-frames {args.max_frames}: raise --speedup, "
                         f"narrow --from/--to, or raise --max-frames")
        times = R.frame_times(a, t1, args.speedup, args.fps)
        decimals = R.time_decimals(args.speedup, args.fps)
        bar = _bar(len(times), args.quiet, "rendering", "frame")

        def frames():
            with R.FrameRenderer(args.width, args.height) as fr:
                for t in times:
                    snap = R.snapshot_at(window, t)
                    yield fr.rgb(snap, radio_rings=R.rings_at(snap, track.radio, t, common["ring_life_s"]),
                                 stamp=t, time_decimals=decimals)
                    if bar is not None:
                        bar.update(1)
        try:
            if kind == "gif":
                n = R.write_gif(frames(), out, args.fps)
            else:
                n = R.write_mp4(frames(), out, args.width, args.height, args.fps)
        except RuntimeError as exc:
            return _fail("render", str(exc))
        finally:
            if bar is not None:
                bar.close()
        summary = {"output": out, "frames": n, "width": args.width, "height": args.height, "from": a, "to": t1,
                   "speedup": args.speedup, "fps": args.fps, "radio_source": track.radio_source}
    if track.rejected:
        print(f"socbots render: warning: {track.rejected} unreadable /sim/world snapshot(s) skipped", file=sys.stderr)
    if args.json:
        print(json.dumps(summary), flush=True)
    elif not args.quiet:
        print(f"socbots render: wrote {out} ({summary['frames']} frame{'s' if summary['frames'] != 1 else ''}, "
              f"{args.width} x {args.height})", file=sys.stderr)
    return 0
