"""`socbots view` against a live graph, with a real WebSocket client speaking the Foxglove protocol:
connect, read the advertised channels (every topic, ros2msg schemas, CDR), subscribe, decode."""
import json
import socket
import struct
import time

import websockets.sync.client as ws_client
from mcap_ros2._dynamic import generate_dynamic

from graph import REPO, SOCBOTS, wait_until
from msgs_json import codec

MESSAGE_DATA = 0x01  # Foxglove WebSocket binary opcode: subscription id, log time, payload


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_foxglove_view_advertises_the_graph_and_streams_decodable_cdr(ros, procs):
    sim = procs.start([SOCBOTS, "sim", "--robots", "1", "--rtf", "2"], name="sim")
    bot = procs.start([SOCBOTS, "robot", "--id", "1", "--behaviour", "pattern", "--ros-args", "-p", "v:=0.1"],
                      name="robot_1")
    port = free_port()
    view = procs.start([SOCBOTS, "view", "--port", str(port)], name="view")
    wait_until(lambda: "Foxglove WebSocket server on ws://127.0.0.1" in view.output() or not view.alive(), 30,
               "the view to listen")
    assert view.alive(), view.describe()
    with ws_client.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=20) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        info = json.loads(ws.recv(timeout=20))
        assert info["op"] == "serverInfo" and "cdr" in info["supportedEncodings"], info
        channels: dict = {}
        need = {"/sim/world", "/robot_1/sensors", "/sim/markers", "/robot_1/ir/scan", "/diagnostics", "/clock"}

        def missing() -> set:  # what others publish and the view has not advertised yet (it looks every second)
            graph = {t for t, types in ros.node.get_topic_names_and_types()
                     if any(i.node_name not in ("test_harness", "socbots_view")
                            for i in ros.node.get_publishers_info_by_topic(t))}
            return (graph | need) - set(channels)
        deadline = time.monotonic() + 30
        while missing() and time.monotonic() < deadline:
            try:
                m = ws.recv(timeout=5)
            except TimeoutError:
                continue
            if isinstance(m, str) and json.loads(m)["op"] == "advertise":
                channels.update({c["topic"]: c for c in json.loads(m)["channels"]})
        assert need <= set(channels), f"not advertised: {need - set(channels)}\n{view.describe()}"
        assert not missing(), f"published topics the view does not advertise: {missing()}"
        for topic, c in channels.items():
            assert c["encoding"] == "cdr" and c["schemaEncoding"] == "ros2msg", c
            assert c["schemaName"].count("/msg/") == 1 and c["schema"], c
        assert channels["/sim/markers"]["schemaName"] == "visualization_msgs/msg/MarkerArray"

        subs = {1: "/sim/world", 2: "/robot_1/sensors"}
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": sid, "channelId": channels[topic]["id"]} for sid, topic in subs.items()]}))
        decoded: dict = {}
        deadline = time.monotonic() + 30
        while len(decoded) < 2 and time.monotonic() < deadline:
            m = ws.recv(timeout=10)
            if not isinstance(m, bytes) or m[0] != MESSAGE_DATA:
                continue
            sid, log_time = struct.unpack_from("<IQ", m, 1)
            topic = subs[sid]
            c = channels[topic]
            msg = generate_dynamic(c["schemaName"], c["schema"])[c["schemaName"]](m[13:])
            decoded[topic] = (msg, log_time)
        assert set(decoded) == set(subs.values()), f"no message on {set(subs.values()) - set(decoded)}"
        world = codec.decode("world_snapshot", decoded["/sim/world"][0].data)
        bundle = codec.decode("sensors", decoded["/robot_1/sensors"][0].data)
        assert [r["id"] for r in world["robots"]] == [1] and bundle["robot"] == 1 and len(bundle["ir"]) == 8
    assert sim.alive() and bot.alive(), sim.describe() + bot.describe()


def test_the_shipped_foxglove_layout_names_topics_the_view_serves():
    layout = json.loads((REPO / "scripts" / "socbots_tools" / "socbots_tools" / "foxglove_layout.json").read_text())
    text = json.dumps(layout["configById"])
    for topic in ("/sim/markers", "/robot_1/battery", "/robot_1/ir/scan", "/robot_1/sensors", "/diagnostics"):
        assert topic in text, f"the layout shows no {topic}"
    assert set(layout["configById"]) == set(_panels(layout["layout"])), "layout tree and panel configs differ"


def _panels(node):
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])
