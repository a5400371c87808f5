"""``socbots view``: a live view of the graph in Foxglove, over the Foxglove WebSocket protocol.

A thin bridge like foxglove_bridge, built on the ``foxglove-sdk`` package: a Foxglove WebSocket server
(127.0.0.1:8765 by default) that advertises every topic of the graph as a channel with its ROS 2
schema (``ros2msg`` encoding, the definition text rosbag2 stores) and CDR messages, as
foxglove_bridge does. A topic is subscribed in ROS only while some Foxglove client subscribes to its
channel; messages are passed on as their serialized CDR bytes, untouched. ``/sim/markers``
(visualization_msgs/MarkerArray) is the arena for the 3D panel; the server's time follows ``/clock``.

Open Foxglove, "Open connection", ``ws://127.0.0.1:8765``, and import the layout
``socbots_tools/foxglove_layout.json`` (3D arena, plots of a robot's IR ring and battery, raw
sensor bundle, diagnostics).
"""
from __future__ import annotations

import argparse
import sys
import threading
import time

DEFAULT_PORT = 8765
DISCOVERY_PERIOD_S = 1.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="live view in Foxglove: a Foxglove WebSocket server for every topic of the graph",
                       description="Run a Foxglove WebSocket server that advertises every topic of the ROS graph "
                       "(ros2msg schemas, CDR messages, as foxglove_bridge does). Connect Foxglove to "
                       "ws://HOST:PORT; a layout is shipped as socbots_tools/foxglove_layout.json.")
    add_arguments(p)
    p.set_defaults(func=cmd_view)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"WebSocket port (default {DEFAULT_PORT})")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1, this machine only; 0.0.0.0 opens it to the network)")
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many wall seconds (0 = until Ctrl-C)")


class Bridge:
    """ROS topics -> Foxglove channels. From the ROS thread, ``discover()`` advertises new topics and ``reconcile()`` matches
    the ROS subscriptions to what clients subscribe to (``discover()`` then ``reconcile()``); the listener callbacks only
    record wishes."""

    def __init__(self, node, context=None):
        import foxglove
        self.node = node
        self.context = context
        self.channels: dict[str, object] = {}  # topic -> foxglove Channel
        self.topic_of: dict[int, str] = {}  # channel id -> topic
        self.types: dict[str, str] = {}
        self.subs: dict[str, object] = {}  # topic -> rclpy raw subscription
        self.wanted: dict[int, int] = {}  # channel id -> number of client subscriptions
        self.skipped: dict[str, str] = {}  # topic -> why it has no channel
        self.lock = threading.Lock()
        self.sim_ns: int | None = None
        self.foxglove = foxglove

    # listener side (foxglove's thread)
    def subscribed(self, channel_id: int, delta: int) -> None:
        with self.lock:
            self.wanted[channel_id] = max(0, self.wanted.get(channel_id, 0) + delta)

    # ROS side
    def discover(self) -> None:
        own = self.node.get_fully_qualified_name()
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.channels or topic in self.skipped or not types:
                continue
            infos = self.node.get_publishers_info_by_topic(topic)
            if not any(i.node_namespace.rstrip("/") + "/" + i.node_name != own for i in infos):
                continue  # advertised once some other node publishes it
            self._advertise(topic, types[0])

    def reconcile(self) -> None:
        with self.lock:
            wanted = {self.topic_of[c] for c, n in self.wanted.items() if n > 0 and c in self.topic_of}
        for topic in wanted - set(self.subs):
            self._subscribe(topic)
        for topic in set(self.subs) - wanted - {"/clock"}:
            self.node.destroy_subscription(self.subs.pop(topic))

    def _advertise(self, topic: str, type_name: str) -> None:
        from msgs_json.rosutil import message_class
        from socbots_tools.bag import BagError, type_definition
        try:
            message_class(type_name)
            definition, _ = type_definition(type_name)
        except (ValueError, BagError) as exc:
            self.skipped[topic] = str(exc)
            self.node.get_logger().warn(f"{topic}: not advertised ({exc})")
            return
        fg = self.foxglove
        schema = fg.Schema(name=type_name, encoding="ros2msg", data=definition.encode())
        ch = fg.Channel(topic, schema=schema, message_encoding="cdr", context=self.context)
        self.channels[topic] = ch
        self.topic_of[ch.id()] = topic
        self.types[topic] = type_name
        if topic == "/clock" and "/clock" not in self.subs:
            self._subscribe(topic)  # the server's time follows the simulation

    def _subscribe(self, topic: str) -> None:
        from msgs_json.rosutil import message_class, qos_for_subscribing
        cls = message_class(self.types[topic])
        ch = self.channels[topic]
        is_clock = topic == "/clock"

        def on_raw(data: bytes):
            if is_clock and len(data) >= 12:  # CDR header (4 bytes), then int32 sec, uint32 nanosec
                sec = int.from_bytes(data[4:8], "little", signed=True)
                self.sim_ns = sec * 1_000_000_000 + int.from_bytes(data[8:12], "little")
                self.on_time(self.sim_ns)
            ch.log(bytes(data), log_time=self.sim_ns if self.sim_ns is not None else time.time_ns())
        self.subs[topic] = self.node.create_subscription(cls, topic, on_raw, qos_for_subscribing(self.node, topic),
                                                         raw=True)

    def on_time(self, ns: int) -> None:  # replaced by the server's broadcast_time once it runs
        pass


def cmd_view(args) -> int:
    import foxglove
    import rclpy

    from msgs_json.rosutil import RosSession

    class Listener(foxglove.ServerListener):
        def on_subscribe(self, client, channel):
            bridge.subscribed(channel.id, +1)

        def on_unsubscribe(self, client, channel):
            bridge.subscribed(channel.id, -1)

    with RosSession(getattr(args, "ros_args", [])) as session:  # Ctrl-C or an external shutdown: a clean stop
        node = session.add(rclpy.create_node("socbots_view", context=session.context))
        context = foxglove.Context()
        bridge = Bridge(node, context)
        try:
            server = foxglove.start_server(name="socbots", host=args.host, port=args.port, context=context,
                                           capabilities=[foxglove.Capability.Time], server_listener=Listener(),
                                           supported_encodings=["cdr"])
        except Exception as exc:  # the SDK raises its own error type, e.g. when the port is taken
            print(f"socbots view: cannot listen on {args.host}:{args.port}: {exc}", file=sys.stderr)
            return 1
        try:
            bridge.on_time = server.broadcast_time
            print(f"socbots view: Foxglove WebSocket server on ws://{args.host}:{server.port}", file=sys.stderr,
                  flush=True)
            end = time.monotonic() + args.duration if args.duration > 0 else None
            next_poll = 0.0
            while session.ok() and (end is None or time.monotonic() < end):
                if time.monotonic() >= next_poll:
                    bridge.discover()
                    next_poll = time.monotonic() + DISCOVERY_PERIOD_S
                bridge.reconcile()
                session.executor.spin_once(timeout_sec=0.05)
        finally:
            server.stop()
    return 0
