"""Recordings of a run: rosbag2 folders in MCAP storage, written and read with the ``rosbags`` library.

This module has no rclpy import (the recorder and replayer nodes in :mod:`socbots_tools.bag_nodes`
only move bytes between DDS and the functions here). Messages stay ROS 2 CDR under their real
type names (``std_msgs/msg/String``...), so ``ros2 bag info/play`` and Foxglove open a bag.

- :class:`BagWriter`: a rosbag2 v9 folder (``metadata.yaml`` + ``<name>.mcap``) with the
  message definitions, type hashes and offered QoS profiles of every topic.
- :class:`LogTimer`: the log time of each received message, from the time it was sent: simulated
  time from ``/clock`` (the clock value in force when the message was published, as a
  ``use_sim_time`` node reads it), or wall time when no ``/clock`` is seen.
- :class:`Bag`: read a recording; every failure is a :class:`BagError` with a plain message.
- :func:`world_track`: the ``/sim/world`` snapshots and radio events of a bag, for the renderer.
- :func:`play_schedule`: when (wall seconds after the start) each replayed message is due.

Times: log times are integer nanoseconds; everything called ``t`` or ``*_s`` is seconds.
"""
from __future__ import annotations

import bisect
import heapq
import math
import os
import re
import signal
import sys
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

CLOCK_TOPIC = "/clock"
WORLD_TOPIC = "/sim/world"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
RADIO_TX_RE = re.compile(r"^/robot_(\d+)/radio/tx$")
RADIO_RX_RE = re.compile(r"^/robot_(\d+)/radio/rx$")
# custom_data keys in metadata.yaml
KEY_TIME_SOURCE = "socbots.time_source"  # "sim" (log times from /clock) or "wall"
KEY_RECORDER = "socbots.recorder"
# rmw's "infinite" duration as rosbag2 writes it in metadata.yaml
INFINITE_SEC, INFINITE_NSEC = 2147483647, 4294967295

DEFAULT_CLOCK_WAIT_S = 5.0  # wall seconds to wait for a /clock publisher before falling back to wall time
DEFAULT_MAX_HELD = 200_000  # messages held back while the time source is undecided
DEFAULT_HOLD_S = 1.0  # wall seconds a message waits for a later /clock before it takes the newest one


class BagError(Exception):
    """A bag that cannot be written or read, with a message fit for the user."""


class StopFlag:
    """Set by SIGINT/SIGTERM once :meth:`install` has replaced their handlers (no KeyboardInterrupt then),
    so a recorder can finish its loop and close its bag. A second Ctrl-C interrupts at once (the bag is
    still closed by the ``finally`` blocks it unwinds through)."""

    def __init__(self):
        self.event = threading.Event()
        self.signal: int | None = None

    def install(self) -> "StopFlag":
        def handler(signum, _frame):
            self.signal = signum
            self.event.set()
            signal.signal(signal.SIGINT, signal.default_int_handler)
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, handler)
        return self

    def __bool__(self) -> bool:
        return self.event.is_set()


# ---------------------------------------------------------------- message types ---------------------------------------
_TYPESTORE = None
_TYPE_RE = re.compile(r"^[A-Za-z_]\w*/msg/[A-Za-z_]\w*$")


def typestore():
    """The ROS 2 Jazzy type store of rosbags, extended on demand with the .msg files installed here."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def _share_dirs() -> list[Path]:
    dirs = [Path(sys.prefix) / "share"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share")
    return dirs


def _referenced_types(obj) -> set[str]:
    found: set[str] = set()
    if isinstance(obj, str):
        if _TYPE_RE.match(obj):
            found.add(obj)
    elif isinstance(obj, (tuple, list)):
        for x in obj:
            found |= _referenced_types(x)
    elif isinstance(obj, dict):
        for x in obj.values():
            found |= _referenced_types(x)
    return found


def ensure_type(type_name: str, _depth: int = 0) -> None:
    """Make ``type_name`` known to :func:`typestore`, loading ``share/<pkg>/msg/<Name>.msg`` if needed.

    Raises BagError if no definition is found.
    """
    ts = typestore()
    if type_name in ts.fielddefs:
        return
    if _depth > 20 or not _TYPE_RE.match(type_name):
        raise BagError(f"no message definition for {type_name}")
    pkg, _, name = type_name.split("/")
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            from rosbags.typesys import get_types_from_msg
            types = get_types_from_msg(path.read_text(), type_name)
            for dep in sorted(_referenced_types(types) - {type_name}):
                if dep not in ts.fielddefs:
                    ensure_type(dep, _depth + 1)
            ts.register(types)
            return
    raise BagError(f"no message definition for {type_name} (looked for {pkg}/msg/{name}.msg under "
                   f"{', '.join(str(d) for d in _share_dirs())})")


def type_definition(type_name: str) -> tuple[str, str]:
    """(message definition text as rosbag2 stores it, RIHS01 type hash) of a message type."""
    ensure_type(type_name)
    ts = typestore()
    msgdef, _ = ts.generate_msgdef(type_name, ros_version=2)
    return msgdef, ts.hash_rihs01(type_name)


def decode(type_name: str, data: bytes):
    """CDR bytes -> a rosbags message object (attribute access like an rclpy message)."""
    ensure_type(type_name)
    return typestore().deserialize_cdr(data, type_name)


def encode(type_name: str, msg) -> bytes:
    """A rosbags message object -> CDR bytes."""
    ensure_type(type_name)
    return bytes(typestore().serialize_cdr(msg, type_name))


def message(type_name: str, **fields):
    """Build a rosbags message object, e.g. ``message('std_msgs/msg/String', data='x')``."""
    ensure_type(type_name)
    return typestore().types[type_name](**fields)


# ---------------------------------------------------------------- QoS ------------------------------------------------
def _bag_time(value) -> tuple[int, int]:
    """(sec, nsec) from nanoseconds, (sec, nsec) or None (= infinite)."""
    if value is None:
        return INFINITE_SEC, INFINITE_NSEC
    if isinstance(value, (tuple, list)):
        return int(value[0]), int(value[1])
    ns = int(value)
    if ns < 0 or ns >= INFINITE_SEC * 10**9:
        return INFINITE_SEC, INFINITE_NSEC
    return ns // 10**9, ns % 10**9


def bag_qos(profile: dict):
    """A rosbags ``Qos`` from a plain dict of policies (names as in rosbag2's metadata: ``reliable``...).

    Keys: history, depth, reliability, durability, liveliness (lower-case policy names),
    deadline, lifespan, liveliness_lease_duration (ns, (sec, nsec) or None for infinite),
    avoid_ros_namespace_conventions.
    """
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def enum(cls, key, default):
        name = str(profile.get(key, default)).upper()
        return cls[name] if name in cls.__members__ else cls.UNKNOWN

    return Qos(
        history=enum(QosHistory, "history", "keep_last"),
        depth=int(profile.get("depth", 0)),
        reliability=enum(QosReliability, "reliability", "reliable"),
        durability=enum(QosDurability, "durability", "volatile"),
        deadline=QosTime(*_bag_time(profile.get("deadline"))),
        lifespan=QosTime(*_bag_time(profile.get("lifespan"))),
        liveliness=enum(QosLiveliness, "liveliness", "automatic"),
        liveliness_lease_duration=QosTime(*_bag_time(profile.get("liveliness_lease_duration"))),
        avoid_ros_namespace_conventions=bool(profile.get("avoid_ros_namespace_conventions", False)),
    )


def qos_policies(qos) -> dict:
    """A rosbags ``Qos`` as plain lower-case policy names: {history, depth, reliability, durability}."""
    return {"history": qos.history.name.lower(), "depth": int(qos.depth),
            "reliability": qos.reliability.name.lower(), "durability": qos.durability.name.lower()}


# ---------------------------------------------------------------- writing --------------------------------------------
class BagWriter:
    """A rosbag2 (version 9) folder in MCAP storage. Use as a context manager or call :meth:`close`.

    ``path`` must not exist yet (rosbag2 never overwrites a recording).
    """

    def __init__(self, path: str | os.PathLike, custom_data: dict[str, str] | None = None):
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} exists already; rosbag2 never overwrites a recording (choose a new --output)")
        if not self.path.parent.exists():
            raise BagError(f"cannot create {self.path}: folder {self.path.parent} does not exist")
        try:
            self._w = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            self._w.open()
        except (WriterError, OSError) as exc:
            raise BagError(f"cannot create bag {self.path}: {exc}") from None
        self.custom_data = dict(custom_data or {})
        self._conns: dict[str, object] = {}
        self.types: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def has_topic(self, topic: str) -> bool:
        return topic in self._conns

    def add_topic(self, topic: str, type_name: str, offered_qos: Iterable[dict] = (),
                  type_hash: str | None = None) -> None:
        """Declare a topic. ``type_hash``: the publisher's RIHS01 hash if the graph gave one (kept if it
        differs from the definition's, so the bag names what was really on the wire)."""
        if topic in self._conns:
            return
        msgdef, rihs = type_definition(type_name)
        if type_hash and type_hash.startswith("RIHS01_") and type_hash != rihs:
            rihs = type_hash
        self._conns[topic] = self._w.add_connection(topic, type_name, msgdef=msgdef, rihs01=rihs,
                                                    offered_qos_profiles=[bag_qos(q) for q in offered_qos])
        self.types[topic] = type_name
        self.counts[topic] = 0

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Append one CDR message with log time ``t_ns`` (ns)."""
        self._w.write(self._conns[topic], int(t_ns), data)
        self.counts[topic] += 1

    def set_custom(self, key: str, value: str) -> None:
        self.custom_data[key] = str(value)

    def close(self) -> None:
        """Write the MCAP summary and metadata.yaml. Safe to call twice."""
        if self.closed:
            return
        self.closed = True
        for k, v in self.custom_data.items():
            self._w.set_custom_data(k, str(v))
        self._w.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ---------------------------------------------------------------- log times ------------------------------------------
class LogTimer:
    """Chooses each received message's log time (ns) from the time it was *sent*.

    Every message comes with its DDS source timestamp ``src_ns`` (the publisher's wall clock at
    ``publish``; the receive time if the middleware gives none), so the log times do not depend on
    how far the recorder lags behind a fast simulation.

    mode ``sim``: the value of the newest ``/clock`` message published at or before the message was
    (what a ``use_sim_time`` node would have read when it published); a message is held until a
    ``/clock`` sent after it has been received (or ``hold_s`` wall seconds passed, e.g. while a
    simulator is paused), and messages sent before the first ``/clock`` get its value.
    mode ``wall``: the source timestamp.
    mode ``auto``: ``sim`` once a ``/clock`` message arrives; ``wall`` if, ``clock_wait_s`` after the
    start, there is neither a ``/clock`` message nor a ``/clock`` publisher on the graph (a publisher
    that has not sent yet, e.g. a simulator waiting for its robots, is waited for); ``max_held``
    bounds the messages held while undecided (then wall time).

    Messages are released in send order, so log times mostly increase through the file; a message that
    reaches the recorder after later-sent ones were written keeps its true log time (MCAP readers,
    rosbags and ``ros2 bag play`` read in log-time order through the chunk indexes).
    Resolution: the rate at which ``/clock`` is published (the simulator's ``clock_rate_hz``, per wall second).
    ``clock()``, ``message()``, ``poll()`` and ``flush()`` return the (topic, t_ns, data) ready to write.
    """

    def __init__(self, mode: str = "auto", clock_wait_s: float = DEFAULT_CLOCK_WAIT_S,
                 hold_s: float = DEFAULT_HOLD_S, max_held: int = DEFAULT_MAX_HELD):
        if mode not in ("auto", "sim", "wall"):
            raise ValueError(f"time source must be auto, sim or wall, not {mode!r}")
        self.mode = mode
        self.clock_wait_s = float(clock_wait_s)
        self.hold_ns = int(float(hold_s) * 1e9)
        self.max_held = int(max_held)
        self.source: str | None = "wall" if mode == "wall" else None
        self.reason = "forced by --clock wall" if mode == "wall" else ""
        self.first_clock_ns: int | None = None
        self.newest_clock_ns: int | None = None
        self.watermark_ns = -1  # newest source timestamp of a /clock message received
        self._clock_src: list[int] = []  # source timestamps of the /clock samples, ascending
        self._clock_val: list[int] = []  # their clock values
        self._held: list[tuple[int, int, int, str, bytes]] = []  # heap of (src, seq, recv, topic, data)
        self._seq = 0
        self.late_clock = False  # a /clock arrived after wall time was chosen

    @property
    def held(self) -> int:
        return len(self._held)

    def clock(self, t_ns: int, src_ns: int, recv_ns: int | None = None) -> list[tuple[str, int, bytes]]:
        """A /clock message with value ``t_ns`` sent at ``src_ns`` was received."""
        if self.source == "wall":
            self.late_clock = True
            return []
        t_ns, src_ns = int(t_ns), int(src_ns)
        if self.first_clock_ns is None:
            self.first_clock_ns = t_ns
        self.newest_clock_ns = t_ns if self.newest_clock_ns is None else max(self.newest_clock_ns, t_ns)
        i = bisect.bisect_right(self._clock_src, src_ns)
        self._clock_src.insert(i, src_ns)
        self._clock_val.insert(i, t_ns)
        self.watermark_ns = max(self.watermark_ns, src_ns)
        if self.source is None:
            self.source = "sim"
            self.reason = "log times from /clock"
        self._prune()
        return self._release(recv_ns)

    def message(self, topic: str, data: bytes, src_ns: int, recv_ns: int) -> list[tuple[str, int, bytes]]:
        heapq.heappush(self._held, (int(src_ns), self._seq, int(recv_ns), topic, data))
        self._seq += 1
        if self.source is None and self.mode == "auto" and len(self._held) > self.max_held:
            self.source = "wall"
            self.reason = f"{self.max_held} messages arrived before any /clock message"
        return self._release(recv_ns)

    def poll(self, elapsed_wall_s: float, clock_publishers: int, now_ns: int) -> list[tuple[str, int, bytes]]:
        """Call periodically: ``elapsed_wall_s`` since the start, ``clock_publishers`` on the graph now,
        ``now_ns`` the wall clock (releases messages held longer than ``hold_s``)."""
        if self.source is None and self.mode == "auto" and elapsed_wall_s >= self.clock_wait_s \
                and clock_publishers == 0:
            self.source = "wall"
            self.reason = f"no /clock within {self.clock_wait_s:g} s"
        return self._release(now_ns)

    def flush(self) -> list[tuple[str, int, bytes]]:
        """At the end: decide (wall time if still undecided) and release everything held."""
        if self.source is None:
            self.source = "wall"
            self.reason = "no /clock message before the recording ended"
        return self._release(None, everything=True)

    def _stamp(self, src_ns: int) -> int:
        if self.source == "wall":
            t = src_ns
        else:
            i = bisect.bisect_right(self._clock_src, src_ns) - 1
            t = self._clock_val[i] if i >= 0 else self.first_clock_ns
        return int(t)

    def _release(self, now_ns: int | None, everything: bool = False) -> list[tuple[str, int, bytes]]:
        out = []
        while self._held:
            src, _seq, recv, topic, data = self._held[0]
            if not everything:
                if self.source is None:
                    break
                if self.source == "sim" and src >= self.watermark_ns and (
                        now_ns is None or now_ns - recv < self.hold_ns):
                    break
            heapq.heappop(self._held)
            out.append((topic, self._stamp(src), data))
        return out

    def _prune(self, keep: int = 10000) -> None:
        if len(self._clock_src) <= keep:
            return
        oldest = self._held[0][0] if self._held else self.watermark_ns
        i = max(0, bisect.bisect_right(self._clock_src, oldest - 60 * 10**9) - 1)
        del self._clock_src[:i]
        del self._clock_val[:i]

    def elapsed_s(self, wall_elapsed_s: float) -> float:
        """Seconds recorded so far on the recording's own clock."""
        if self.source == "sim" and self.first_clock_ns is not None:
            return (self.newest_clock_ns - self.first_clock_ns) / 1e9
        if self.source == "wall":
            return wall_elapsed_s
        return 0.0


# ---------------------------------------------------------------- reading --------------------------------------------
@dataclass
class TopicInfo:
    name: str
    type: str
    count: int
    qos: list[dict] = field(default_factory=list)  # offered profiles, plain policy names


class Bag:
    """A recording opened for reading: a rosbag2 folder (or a bare .mcap file).

    Raises BagError (never another exception) for a missing path, a folder that is not a bag,
    or a storage file that cannot be read (e.g. truncated).
    """

    def __init__(self, path: str | os.PathLike):
        from rosbags.rosbag2 import Reader, ReaderError

        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"no bag at {self.path}: no such file or folder")
        if self.path.is_dir() and not (self.path / "metadata.yaml").exists():
            mcaps = sorted(p.name for p in self.path.glob("*.mcap"))
            hint = (f"; it holds {', '.join(mcaps)} without metadata.yaml: the recorder was killed before it "
                    f"closed the bag" if mcaps else "")
            raise BagError(f"{self.path} is not a rosbag2 folder (no metadata.yaml){hint}")
        try:
            self._r = Reader(self.path)
            self._r.open()
        except (ReaderError, OSError, ValueError, KeyError, IndexError, EOFError) as exc:
            raise BagError(f"cannot read bag {self.path}: {exc or type(exc).__name__} "
                           f"(truncated or not a rosbag2/MCAP recording?)") from None
        except Exception as exc:  # the storage parser met bytes it cannot parse
            raise BagError(f"cannot read bag {self.path}: {type(exc).__name__}: {exc} "
                           f"(truncated or corrupt storage file?)") from None
        self.topics: dict[str, TopicInfo] = {}
        for c in self._r.connections:
            info = self.topics.get(c.topic)
            qos = [qos_policies(q) for q in getattr(c.ext, "offered_qos_profiles", []) or []]
            if info is None:
                self.topics[c.topic] = TopicInfo(c.topic, c.msgtype, int(c.msgcount), qos)
            else:
                info.count += int(c.msgcount)
        meta = self._r.storage.metadata
        self.custom: dict[str, str] = dict(getattr(meta, "custom", None) or {})
        self.message_count = int(self._r.message_count)
        self.start_ns = int(self._r.start_time) if self.message_count else 0
        self.end_ns = int(self._r.end_time) - 1 if self.message_count else 0

    @property
    def time_source(self) -> str:
        return self.custom.get(KEY_TIME_SOURCE, "unknown")

    def check_topics(self, topics: Iterable[str] | None) -> list[str]:
        """Normalise names (leading /) and fail naming any topic the bag does not hold."""
        if not topics:
            return sorted(self.topics)
        names = [t if t.startswith("/") else "/" + t for t in topics]
        unknown = [t for t in names if t not in self.topics]
        if unknown:
            raise BagError(f"topic{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} not in {self.path} "
                           f"(it holds {', '.join(sorted(self.topics)) or 'no topics'})")
        return names

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, type, log time ns, CDR bytes) in log-time order; ``stop_ns`` is inclusive."""
        names = set(self.check_topics(topics))
        conns = [c for c in self._r.connections if c.topic in names]
        if not conns:
            return
        stop = None if stop_ns is None else int(stop_ns) + 1
        try:
            for c, t, data in self._r.messages(connections=conns, start=start_ns, stop=stop):
                yield c.topic, c.msgtype, int(t), bytes(data)
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f"cannot read the messages of {self.path}: {type(exc).__name__}: {exc} "
                           f"(truncated or corrupt storage file?)") from None

    def close(self) -> None:
        try:
            self._r.close()
        except Exception:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_bag(path) -> Bag:
    return Bag(path)


# ---------------------------------------------------------------- world track (for render) ---------------------------
@dataclass
class RadioEvent:
    t: float  # simulated seconds
    robot: int
    kind: str  # "tx" (robot sent) or "rx" (robot received)


@dataclass
class WorldTrack:
    """The /sim/world snapshots of a bag (sorted by their stamp, s) and its radio events."""
    snapshots: list[dict]
    radio: list[RadioEvent]
    radio_source: str  # "radio/tx topics", "radio/rx topics", "snapshot radio_tx flags" or "none"
    rejected: int = 0  # snapshots that were not valid JSON objects with the required fields

    @property
    def times(self) -> list[float]:
        return [float(s["stamp"]) for s in self.snapshots]

    def span(self) -> tuple[float, float]:
        return float(self.snapshots[0]["stamp"]), float(self.snapshots[-1]["stamp"])


def world_track(bag: Bag) -> WorldTrack:
    """Read every /sim/world snapshot and the radio events of ``bag``.

    Radio events come from ``/robot_<id>/radio/tx`` (the sender) when the bag has those topics,
    and from ``/robot_<id>/radio/rx`` (a receiver) too; otherwise from the snapshots' ``radio_tx`` flags.
    In a sim-time bag the log times of radio messages are simulated time; in any other bag they are
    mapped to it through the snapshots (log time - stamp of the nearest snapshot).
    """
    if WORLD_TOPIC not in bag.topics:
        raise BagError(f"{bag.path} has no {WORLD_TOPIC} topic, so there is nothing to draw "
                       f"(it holds {', '.join(sorted(bag.topics)) or 'no topics'})")
    from msgs_json import codec
    snaps: list[dict] = []
    logs: list[int] = []
    rejected = 0
    for _topic, type_name, t_ns, data in bag.messages([WORLD_TOPIC]):
        try:
            snap = codec.decode("world_snapshot", decode(type_name, data).data)  # the schema, as the nodes check it
        except Exception:
            rejected += 1
            continue
        snaps.append(snap)
        logs.append(t_ns)
    if not snaps:
        raise BagError(f"{bag.path}: {WORLD_TOPIC} holds no usable world snapshot ({rejected} rejected)")
    order = sorted(range(len(snaps)), key=lambda i: float(snaps[i]["stamp"]))
    snaps = [snaps[i] for i in order]
    logs = [logs[i] for i in order]
    offsets = [(lg, lg / 1e9 - float(s["stamp"])) for lg, s in zip(logs, snaps)]
    offsets.sort()

    sim_bag = bag.time_source == "sim"

    def to_sim(t_ns: int) -> float:
        if sim_bag:
            return t_ns / 1e9
        i = bisect.bisect_left(offsets, (t_ns, -math.inf))
        cands = [offsets[j] for j in (i - 1, i) if 0 <= j < len(offsets)]
        lg, off = min(cands, key=lambda c: abs(c[0] - t_ns))
        return t_ns / 1e9 - off

    events: list[RadioEvent] = []
    tx_topics = {t: int(m.group(1)) for t in bag.topics if (m := RADIO_TX_RE.match(t))}
    rx_topics = {t: int(m.group(1)) for t in bag.topics if (m := RADIO_RX_RE.match(t))}
    sources = []
    if tx_topics or rx_topics:
        for topic, _type, t_ns, _data in bag.messages(sorted(tx_topics) + sorted(rx_topics)):
            if topic in tx_topics:
                events.append(RadioEvent(to_sim(t_ns), tx_topics[topic], "tx"))
            else:
                events.append(RadioEvent(to_sim(t_ns), rx_topics[topic], "rx"))
        sources = [s for s, d in (("radio/tx topics", tx_topics), ("radio/rx topics", rx_topics)) if d]
    if not tx_topics:
        flagged = [RadioEvent(float(s["stamp"]), int(r["id"]), "tx") for s in snaps for r in s["robots"]
                   if r.get("radio_tx")]
        if flagged:
            events.extend(flagged)
            sources.append("snapshot radio_tx flags")
    events.sort(key=lambda e: e.t)
    return WorldTrack(snaps, events, " + ".join(sources) or "none", rejected)


# ---------------------------------------------------------------- replay timing --------------------------------------
def play_schedule(times_ns: Iterable[int], rate: float) -> Iterator[float]:
    """Wall seconds after the start at which each message is due: (t - t_first) / rate."""
    if not (rate > 0 and math.isfinite(rate)):
        raise ValueError(f"rate must be a positive number, not {rate!r}")
    first = None
    for t in times_ns:
        if first is None:
            first = t
        yield (t - first) / 1e9 / rate


def seconds_to_ns(t: float | None) -> int | None:
    return None if t is None else int(round(float(t) * 1e9))
