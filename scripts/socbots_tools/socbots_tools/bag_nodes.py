"""The recorder and replayer nodes behind ``socbots record`` and ``socbots replay``.

Thin: they subscribe/publish raw CDR bytes (``raw=True``; ``publish(bytes)``) and leave the bag
format, log times and scheduling to :mod:`socbots_tools.bag`. Both install their own SIGINT/SIGTERM
handler (rclpy's is disabled) so that Ctrl-C stops the loop, the queued messages are still taken
and the bag is closed: an interrupted recording always opens.
"""
from __future__ import annotations

import re
import signal
import sys
import time


import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from msgs_json.rosutil import RosSession, message_class, qos_for_subscribing
from socbots_tools import bag as B

DEFAULT_POLL_S = 0.1  # wall seconds between graph polls for new topics
COMPAT_EVERY = 10  # polls between QoS compatibility checks of the topics already subscribed
DEFAULT_DEPTH = 1000  # reader history depth while recording, so bursts are not lost
DRAIN_S = 2.0  # wall seconds at most spent taking queued messages after a stop
#: wall seconds the ROS shutdown may take once the bag is closed. Under load it once hung for more than 6 s (the
#: recorder of a four-robot `socbots run --record`, with everything else stopping at once), and the launcher's
#: SIGKILL then failed the run although the bag was complete
TEARDOWN_S = 5.0


def _warn(msg: str) -> None:
    print(f"socbots record: warning: {msg}", file=sys.stderr, flush=True)


def _close_within(session: RosSession, seconds: float, writer, exit_code: int) -> None:
    """``session.close()``, the bag being closed already: if the ROS shutdown has not returned within ``seconds``,
    say so with every thread's stack (on stderr, the recorder's log) and end the process with ``exit_code``, as
    its bag is complete. A process stuck there would otherwise be killed, and its run counted as failed."""
    import faulthandler
    import os
    import threading

    def stuck():
        print(f"socbots record: the bag {writer.path} is complete ({sum(writer.counts.values())} messages), but the "
              f"ROS shutdown has not returned after {seconds:g} s: exiting without it; where it hangs:",
              file=sys.stderr, flush=True)
        faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
        sys.stderr.flush()
        os._exit(exit_code)
    watchdog = threading.Timer(seconds, stuck)
    watchdog.daemon = True
    watchdog.start()
    try:
        session.close()
    finally:
        watchdog.cancel()


def _ns(d) -> int | None:
    """rclpy Duration -> ns, None if infinite or unknown."""
    try:
        ns = int(d.nanoseconds)
    except AttributeError:
        return None
    return None if ns < 0 or ns >= B.INFINITE_SEC * 10**9 else ns


def profile_dict(q) -> dict:
    """rclpy QoSProfile -> the plain dict of :func:`socbots_tools.bag.bag_qos`."""
    def name(v, default):
        try:
            return v.name.lower()
        except AttributeError:
            return default
    return {"history": name(q.history, "unknown"), "depth": int(q.depth),
            "reliability": name(q.reliability, "unknown"), "durability": name(q.durability, "unknown"),
            "deadline": _ns(q.deadline), "lifespan": _ns(q.lifespan),
            "liveliness": name(q.liveliness, "automatic"),
            "liveliness_lease_duration": _ns(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}


def _init(ros_args, name: str):
    """The one lifecycle (:class:`RosSession`) on a context of its own, with no rclpy signal handler: the
    recorder handles SIGINT/SIGTERM itself, so that it closes the bag with everything it took."""
    session = RosSession(ros_args, own_context=True, signals=False).open()
    node = session.add(rclpy.create_node(name, context=session.context, start_parameter_services=False,
                                         enable_rosout=False))
    return session, node, session.executor


class Recorder:
    """Subscribes (raw) to the chosen topics as they appear and writes them to a :class:`BagWriter`.

    topics: exact names to record, or None with all=True for every topic with a publisher
    (``exclude``: a regex of names to leave out). ``/clock`` is always subscribed for log times.
    """

    def __init__(self, node, writer: B.BagWriter, timer: B.LogTimer, topics: list[str] | None,
                 all_topics: bool, exclude: str | None = None, depth: int = DEFAULT_DEPTH,
                 duration_s: float | None = None):
        self.node = node
        self.writer = writer
        self.duration_ns = int(duration_s * 1e9) if duration_s else None
        self.start_wall_ns = time.time_ns()
        self.dropped_after_end = 0
        self.timer = timer
        self.wanted = None if all_topics else set(topics or [])
        self.exclude = re.compile(exclude) if exclude else None
        self.depth = int(depth)
        self.subs: dict[str, object] = {}
        self.sub_qos: dict[str, QoSProfile] = {}
        self.sub_cls: dict[str, tuple] = {}  # topic -> (message class, recorded?)
        self.type_of: dict[str, str] = {}
        self.early: set[str] = set()  # subscribed before any publisher appeared
        self.skipped: set[str] = set()
        self.received = 0
        self.own = (node.get_name(), node.get_namespace())

    def records(self, topic: str) -> bool:
        if self.wanted is not None:
            return topic in self.wanted
        return not (self.exclude and self.exclude.search(topic))

    def _publishers(self, topic: str):
        return [i for i in self.node.get_publishers_info_by_topic(topic)
                if (i.node_name, i.node_namespace) != self.own]

    def discover(self, check_compatible: bool = True) -> None:
        """Subscribe to newly appeared topics; with check_compatible, also loosen a subscription that a
        new publisher cannot serve."""
        for name, types in self.node.get_topic_names_and_types():
            record = self.records(name)
            if not record and name != B.CLOCK_TOPIC:
                continue
            if name in self.subs:
                if name in self.early:  # subscribed before any publisher: check each poll until one shows
                    pubs = self._publishers(name)
                    if pubs:
                        self.early.discard(name)
                        self._check_compatible(name, pubs, quiet=True)
                elif check_compatible:
                    self._check_compatible(name, self._publishers(name))
                continue
            if name in self.skipped or not types:
                continue
            pubs = self._publishers(name)
            # a topic that some node subscribes to but nobody publishes yet (e.g. the simulator's cmd_vel
            # inputs before the robots start): subscribe now, RELIABLE + VOLATILE, so its first messages
            # are not lost to discovery; loosened if its publisher turns out BEST_EFFORT
            subs = [] if pubs or not record else [i for i in self.node.get_subscriptions_info_by_topic(name)
                                                  if (i.node_name, i.node_namespace) != self.own]
            early = bool(subs)
            if not pubs and not early:
                continue
            type_name = types[0]
            if len(types) > 1:
                _warn(f"{name} has several types {types}; recording {type_name}")
            try:
                cls = message_class(type_name)
                if record:
                    B.type_definition(type_name)  # fail now, not at the first message
            except (ValueError, B.BagError) as exc:
                _warn(f"not recording {name}: {exc}")
                self.skipped.add(name)
                continue
            self.type_of[name] = type_name
            if record and pubs:
                self._add_to_bag(name, pubs)
            if early:  # as reliable as the subscribers there ask for (sensor streams are BEST_EFFORT)
                self.early.add(name)
                best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in subs)
                rel = ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE
                qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth, reliability=rel,
                                 durability=DurabilityPolicy.VOLATILE)
            else:
                qos = qos_for_subscribing(self.node, name, self.depth)
            self._subscribe(name, cls, qos, record)

    def _add_to_bag(self, name: str, pubs=None) -> None:
        """Declare a topic in the bag with its publishers' offered QoS profiles and type hash."""
        pubs = self._publishers(name) if pubs is None else pubs
        hashes = [str(i.topic_type_hash) for i in pubs]
        self.writer.add_topic(name, self.type_of[name], [profile_dict(i.qos_profile) for i in pubs],
                              type_hash=hashes[0] if hashes else None)

    def _subscribe(self, name, cls, qos, record):
        is_clock = name == B.CLOCK_TOPIC
        from rosgraph_msgs.msg import Clock
        from rclpy.serialization import deserialize_message

        def cb(data, info):  # two parameters: rclpy passes the message info (source timestamp)
            self.received += 1
            recv = int(info.get("received_timestamp") or 0) or time.time_ns()
            src = int(info.get("source_timestamp") or 0) or recv
            out = []
            if is_clock:
                try:
                    c = deserialize_message(data, Clock).clock
                    out += self.timer.clock(int(c.sec) * 10**9 + int(c.nanosec), src, recv)
                except Exception:
                    _warn("a /clock message could not be decoded; not used for log times")
            if record:
                out += self.timer.message(name, data, src, recv)
            self._write(out)
        self.subs[name] = self.node.create_subscription(cls, name, cb, qos, raw=True)
        self.sub_qos[name] = qos
        self.sub_cls[name] = (cls, record)

    def _check_compatible(self, name, pubs, quiet: bool = False) -> None:
        q = self.sub_qos[name]
        looser = None
        if q.reliability == ReliabilityPolicy.RELIABLE and any(
                i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in pubs):
            looser = "BEST_EFFORT"
        if q.durability == DurabilityPolicy.TRANSIENT_LOCAL and any(
                i.qos_profile.durability == DurabilityPolicy.VOLATILE for i in pubs):
            looser = (looser + " + " if looser else "") + "VOLATILE"
        if looser:
            if not quiet:
                _warn(f"a new publisher on {name} cannot serve the recorder's QoS; resubscribing {looser}")
            self.node.destroy_subscription(self.subs.pop(name))
            cls, record = self.sub_cls[name]
            self._subscribe(name, cls, qos_for_subscribing(self.node, name, self.depth), record)

    def _end_ns(self) -> int | None:
        """Last log time of a --duration recording (None: no limit, or not known yet)."""
        if self.duration_ns is None or self.timer.source is None:
            return None
        if self.timer.source == "sim":
            return None if self.timer.first_clock_ns is None else self.timer.first_clock_ns + self.duration_ns
        return self.start_wall_ns + self.duration_ns

    def _write(self, items) -> None:
        end = self._end_ns()
        for topic, t_ns, data in items:
            if end is not None and t_ns > end:
                self.dropped_after_end += 1
                continue
            if not self.writer.has_topic(topic):  # subscribed early: declared at its first message
                self._add_to_bag(topic)
            self.writer.write(topic, t_ns, data)

    def poll_time(self, elapsed_s: float) -> None:
        clock_pubs = len(self._publishers(B.CLOCK_TOPIC)) if self.timer.source is None else 1
        self._write(self.timer.poll(elapsed_s, clock_pubs, time.time_ns()))

    def finish(self) -> None:
        self._write(self.timer.flush())


def record(output: str, topics: list[str] | None, all_topics: bool, exclude: str | None = None,
           duration_s: float | None = None, clock_mode: str = "auto", clock_wait_s: float = B.DEFAULT_CLOCK_WAIT_S,
           poll_s: float = DEFAULT_POLL_S, depth: int = DEFAULT_DEPTH, ros_args=None,
           on_progress=None, stop: B.StopFlag | None = None) -> dict:
    """Record until SIGINT/SIGTERM or ``duration_s`` (seconds of the recording's clock); returns a summary.

    Raises BagError if the bag cannot be created. The bag is closed whatever happens.
    """
    stop = stop if stop is not None else B.StopFlag().install()
    writer = B.BagWriter(output, {B.KEY_RECORDER: "socbots record"})
    timer = B.LogTimer(clock_mode, clock_wait_s)
    session = node = ex = None
    rec = None
    t0 = time.monotonic()
    try:
        session, node, ex = _init(ros_args, "socbots_record")
        rec = Recorder(node, writer, timer, topics, all_topics, exclude, depth, duration_s)
        next_poll = 0.0
        polls = 0
        warned_late = False
        while not stop:
            now = time.monotonic()
            if now >= next_poll:
                rec.discover(check_compatible=polls % COMPAT_EVERY == 0)
                polls += 1
                next_poll = now + poll_s
            rec.poll_time(now - t0)
            ex.spin_once(timeout_sec=min(0.05, poll_s))
            if timer.late_clock and not warned_late:
                warned_late = True
                _warn("a /clock appeared after the recorder chose wall time; log times stay wall time "
                      "(use --clock sim to wait for /clock)")
            if on_progress:
                on_progress(timer.elapsed_s(now - t0), sum(writer.counts.values()))
            if duration_s and timer.elapsed_s(time.monotonic() - t0) >= duration_s:
                break
        # take what is still queued: spin until a pass brings nothing new (bounded)
        if ex is not None:
            end = time.monotonic() + DRAIN_S
            quiet = 0
            while quiet < 3 and time.monotonic() < end:
                before = rec.received
                ex.spin_once(timeout_sec=0.02)
                quiet = quiet + 1 if rec.received == before else 0
    finally:
        try:
            if rec is not None:
                rec.finish()
            else:
                timer.flush()
            writer.set_custom(B.KEY_TIME_SOURCE, timer.source or "wall")
            writer.close()
        finally:
            missing = sorted(set(topics or []) - set(writer.counts)) if not all_topics else []
            if session is not None:
                _close_within(session, TEARDOWN_S, writer, exit_code=1 if missing else 0)
    return {"output": str(writer.path), "time_source": timer.source, "time_source_reason": timer.reason,
            "messages": sum(writer.counts.values()), "topics": dict(sorted(writer.counts.items())),
            "types": dict(sorted(writer.types.items())), "missing_topics": missing,
            "wall_seconds": round(time.monotonic() - t0, 3),
            "dropped_after_end": rec.dropped_after_end if rec is not None else 0,
            "stopped_by": signal.Signals(stop.signal).name if stop.signal else "duration"}


# ---------------------------------------------------------------- replay ---------------------------------------------
def replay_qos(info: B.TopicInfo) -> QoSProfile:
    """The QoS to republish a topic with: the recorded publishers' reliability and durability;
    depth 1 for latched (TRANSIENT_LOCAL) topics as the simulator offers them, else 100."""
    prof = info.qos[0] if info.qos else {}
    rel = ReliabilityPolicy.BEST_EFFORT if prof.get("reliability") == "best_effort" else ReliabilityPolicy.RELIABLE
    latched = prof.get("durability") == "transient_local"
    dur = DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1 if latched else 100, reliability=rel, durability=dur)


def replay(bag: B.Bag, topics: list[str], rate: float, start_ns: int | None, stop_ns: int | None,
           delay_s: float, wait_for: list[str], wait_timeout_s: float, clock: bool, ros_args=None,
           on_progress=None, stop: B.StopFlag | None = None) -> dict:
    """Republish ``topics`` of ``bag`` with their recorded timing divided by ``rate``.

    clock: also publish /clock from the log times (for bags whose /clock is not replayed).
    Raises BagError for a bag read error; returns a summary (``interrupted`` if stopped by a signal).
    """
    stop = stop if stop is not None else B.StopFlag().install()
    session, node, ex = _init(ros_args, "socbots_replay")
    pubs = {}
    published = 0
    try:
        for t in topics:
            try:
                cls = message_class(bag.topics[t].type)
            except ValueError as exc:
                print(f"socbots replay: warning: not replaying {t}: {exc}", file=sys.stderr)
                continue
            pubs[t] = node.create_publisher(cls, t, replay_qos(bag.topics[t]))
        clock_pub = None
        if clock:
            from rosgraph_msgs.msg import Clock
            from msgs_json import qos
            clock_pub = node.create_publisher(Clock, B.CLOCK_TOPIC, qos.CLOCK_REPLAY)
        writers = list(pubs.items()) + ([(B.CLOCK_TOPIC, clock_pub)] if clock_pub is not None else [])
        deadline = time.monotonic() + wait_timeout_s
        for t in wait_for:
            # the graph seeing a subscriber is not enough: until this topic's publisher has matched it, what is
            # published (and wait_for_all_acked below) does not wait for it, and a replay of one message could end
            # before the subscriber had it (a `socbots echo` then waited out its timeout); /clock's too
            while not stop and (node.count_subscribers(t) < 1
                                or any(w == t and p.get_subscription_count() < 1 for w, p in writers)):
                if time.monotonic() > deadline:
                    raise B.BagError(f"no subscriber on {t} (matched by the replay's publisher) within "
                                     f"{wait_timeout_s:g} s")
                ex.spin_once(timeout_sec=0.05)
        end = time.monotonic() + delay_s
        while not stop and time.monotonic() < end:
            ex.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))
        wall0 = time.monotonic()
        first = None
        last_clock = None
        for topic, _type, t_ns, data in bag.messages(list(pubs), start_ns, stop_ns):
            if stop:
                break
            if first is None:
                first = t_ns
            due = wall0 + (t_ns - first) / 1e9 / rate
            while not stop:
                left = due - time.monotonic()
                if left <= 0:
                    break
                stop.event.wait(min(left, 0.05))
            if stop:
                break
            if clock_pub is not None and t_ns != last_clock:
                from rosgraph_msgs.msg import Clock
                c = Clock()
                c.clock.sec, c.clock.nanosec = divmod(int(t_ns), 10**9)
                clock_pub.publish(c)
                last_clock = t_ns
            pubs[topic].publish(data)
            published += 1
            if on_progress:
                on_progress(published)
        # let reliable readers take the tail before the publishers go away (/clock's too)
        for _, p in writers:
            if not stop:
                p.wait_for_all_acked(Duration(seconds=2))
        return {"messages": published, "topics": sorted(pubs), "rate": rate,
                "wall_seconds": round(time.monotonic() - wall0, 3), "interrupted": bool(stop)}
    finally:
        session.close()
