"""What a ROS tool sees of a running simulator: REP 2003 QoS, the arena as markers, the standard
mirrors of the sensor bundle, and per-robot /diagnostics."""
import math

from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import BatteryState, LaserScan
from std_msgs.msg import Float32MultiArray, String
from visualization_msgs.msg import Marker, MarkerArray

from graph import SOCBOTS, wait_until
from msgs_json import codec, qos


def sim_and_pattern(procs, robots=1, *sim_extra):
    sim = procs.start([SOCBOTS, "sim", "--robots", str(robots), "--seed", "3", "--rtf", "4", *sim_extra], name="sim")
    bots = [procs.start([SOCBOTS, "robot", "--id", str(r), "--behaviour", "pattern", "--ros-args", "-p", "v:=0.1",
                         "-p", "w:=0.3"], name=f"robot_{r}") for r in range(1, robots + 1)]
    return sim, bots


def test_a_default_qos_subscriber_receives_sensors_published_reliable(ros, procs):
    sim, bots = sim_and_pattern(procs)
    ros.subscribe("/robot_1/sensors", String, QoSProfile(depth=10))  # what create_subscription(..., 10) asks for
    got = ros.wait_for("/robot_1/sensors", 3, timeout=30, procs=[sim, *bots])
    assert codec.decode("sensors", got[-1].data)["robot"] == 1
    pubs = ros.node.get_publishers_info_by_topic("/robot_1/sensors")
    assert pubs and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs), \
        [(p.node_name, p.qos_profile.reliability) for p in pubs]
    subs = wait_until(lambda: [s for s in ros.node.get_subscriptions_info_by_topic("/robot_1/sensors")
                               if s.node_name == "pattern"], 20, "the robot's sensors subscription in the graph")
    assert subs[0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT, \
        "the robot's own subscription should use the sensor-data profile (BEST_EFFORT)"


def test_the_arena_is_a_latched_marker_array_with_walls_home_pucks_and_each_robot(ros, procs):
    sim, bots = sim_and_pattern(procs, robots=2)
    ros.subscribe("/sim/world", String, qos.LATCHED)
    world = codec.decode("world_snapshot", ros.wait_for("/sim/world", 1, timeout=30, procs=[sim, *bots])[-1].data)
    ros.subscribe("/sim/markers", MarkerArray, qos.LATCHED)
    arr = ros.wait_for("/sim/markers", 1, timeout=30, procs=[sim, *bots])[-1]
    by_ns: dict = {}
    for m in arr.markers:
        assert m.header.frame_id == "map", m.ns
        by_ns.setdefault(m.ns, []).append(m)
    walls = by_ns["walls"][0]
    assert walls.type == Marker.LINE_STRIP and len(walls.points) == 5
    assert max(p.x for p in walls.points) == world["arena"]["width"]
    home = by_ns["home"][0]
    x0, y0, x1, y1 = world["arena"]["home"]
    assert home.type == Marker.CUBE and math.isclose(home.scale.x, x1 - x0) and math.isclose(home.scale.y, y1 - y0)
    pucks = by_ns["pucks"][0]
    assert pucks.type == Marker.SPHERE_LIST and len(pucks.points) == len(world["pucks"]) == len(pucks.colors)
    for ns, kind in (("robots", Marker.CYLINDER), ("heading", Marker.ARROW), ("gripper", Marker.CUBE)):
        assert sorted(m.id for m in by_ns[ns]) == [1, 2] and all(m.type == kind for m in by_ns[ns]), ns
    # a marker array and the snapshot published together agree on where robot_1 is
    pairs = []
    for w_msg in ros.got("/sim/world"):
        w = codec.decode("world_snapshot", w_msg.data)
        for a in ros.got("/sim/markers"):
            if abs(a.markers[0].header.stamp.sec + a.markers[0].header.stamp.nanosec * 1e-9 - w["stamp"]) < 1e-6:
                pairs.append((w, a))
    assert pairs, "no marker array with the stamp of a /sim/world snapshot"
    w, a = pairs[-1]
    r1 = next(r for r in w["robots"] if r["id"] == 1)
    body = next(m for m in a.markers if m.ns == "robots" and m.id == 1)
    assert math.isclose(body.pose.position.x, r1["x"]) and math.isclose(body.pose.position.y, r1["y"])


def test_standard_mirrors_carry_the_bundle_values(ros, procs):
    sim, bots = sim_and_pattern(procs)
    ros.subscribe("/robot_1/sensors", String, qos.SENSOR)
    for topic, cls in (("/robot_1/ir/scan", LaserScan), ("/robot_1/battery", BatteryState),
                       ("/robot_1/motor_current", Float32MultiArray), ("/robot_1/gripper/force", Float32MultiArray)):
        ros.subscribe(topic, cls, qos.SENSOR)
    for topic in ("/robot_1/ir/scan", "/robot_1/battery", "/robot_1/motor_current", "/robot_1/gripper/force"):
        ros.wait_for(topic, 3, timeout=30, procs=[sim, *bots])
    bundles = {}

    def matched():
        for m in ros.got("/robot_1/sensors"):
            b = codec.decode("sensors", m.data)
            bundles[round(b["stamp"], 6)] = b
        for s in ros.got("/robot_1/ir/scan"):
            t = round(s.header.stamp.sec + s.header.stamp.nanosec * 1e-9, 6)
            if t in bundles:
                return s, bundles[t]
        return None
    scan, bundle = wait_until(matched, 20, "an ir/scan with the stamp of a sensor bundle")
    assert scan.header.frame_id == "robot_1/base_link" and len(scan.ranges) == 8
    assert math.isclose(scan.angle_increment, math.pi / 4, rel_tol=1e-6)  # float32
    for r, ir in zip(scan.ranges, bundle["ir"]):
        assert (math.isinf(r) and ir >= scan.range_max - 1e-6) or math.isclose(r, ir, rel_tol=1e-6), (r, ir)
    batt = ros.got("/robot_1/battery")[-1]
    assert 9.0 < batt.voltage < 13.0 and 0.0 <= batt.percentage <= 1.0 and batt.present
    cur = ros.got("/robot_1/motor_current")[-1]
    assert len(cur.data) == 2 and cur.layout.dim[0].label == "left_right_A"
    force = ros.got("/robot_1/gripper/force")[-1]
    assert len(force.data) == 2 and all(f >= 0 for f in force.data)


def _status(msgs, name):
    for m in reversed(msgs):
        for s in m.status:
            if s.name == name:
                return s
    return None


def test_diagnostics_per_robot_ok_then_warn_then_error_when_a_robot_stops_answering(ros, procs):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    sim, bots = sim_and_pattern(procs, 2, "--ros-args", "-p", "diagnostics_period_s:=0.2",
                                "-p", "answer_timeout_s:=600.0")
    ros.subscribe("/diagnostics", DiagnosticArray)

    def level(rid, want):
        s = _status(ros.got("/diagnostics"), f"sim: robot_{rid}")
        return s is not None and s.level == want and s
    for rid in (1, 2):
        s = wait_until(lambda rid=rid: level(rid, DiagnosticStatus.OK), 30, f"robot_{rid} reported OK")
        assert s.hardware_id == f"robot_{rid}", s.hardware_id
    bots[1].kill()  # robot_2 stops answering: the watchdog stops it (WARN) ...
    s = wait_until(lambda: level(2, DiagnosticStatus.WARN), 30, "robot_2 reported WARN after the watchdog stop")
    assert "watchdog" in s.message, s.message
    assert level(1, DiagnosticStatus.OK), "robot_1 still answers and should stay OK"
    res = ros.set_parameter("/sim", "answer_timeout_s", 1.0)  # ... and once silent for this long, ERROR
    assert res.successful, res.reason
    s = wait_until(lambda: level(2, DiagnosticStatus.ERROR), 30, "robot_2 reported ERROR (not answering)")
    assert "not answering" in s.message and s.hardware_id == "robot_2", (s.message, s.hardware_id)
    world = _status(ros.got("/diagnostics"), "sim: world")
    assert world.level == DiagnosticStatus.OK, world


def test_robot_level_rules():
    from diagnostic_msgs.msg import DiagnosticStatus as D
    from sim_bridge.sim_node import robot_level
    assert robot_level(0.1, 5.0, False, 0, False)[0] == D.OK
    assert robot_level(0.6, 5.0, True, 0, False)[0] == D.WARN
    level, msg = robot_level(0.2, 5.0, False, 2, True)
    assert level == D.WARN and "lockstep timeout" in msg
    level, msg = robot_level(6.0, 5.0, True, 1, True)
    assert level == D.ERROR and "not answering" in msg


def test_tf_carries_map_to_every_robots_base_link_from_ground_truth(ros, procs):
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        raise AssertionError("tf2_msgs is not installed: scripts/setup builds it (scripts/build_tf2_msgs)") from None
    from nav_msgs.msg import Odometry
    sim, bots = sim_and_pattern(procs, robots=2)
    ros.subscribe("/tf", TFMessage, qos.TF)
    ros.subscribe("/robot_2/ground_truth", Odometry, qos.SENSOR)
    ros.wait_for("/tf", 3, timeout=30, procs=[sim, *bots])
    tf = ros.got("/tf")[-1]
    assert sorted((t.header.frame_id, t.child_frame_id) for t in tf.transforms) == \
        [("map", "robot_1/base_link"), ("map", "robot_2/base_link")]

    def same_stamp():
        truths = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in ros.got("/robot_2/ground_truth")}
        for msg in ros.got("/tf"):
            for tr in msg.transforms:
                key = (tr.header.stamp.sec, tr.header.stamp.nanosec)
                if tr.child_frame_id == "robot_2/base_link" and key in truths:
                    return tr, truths[key]
        return None
    tr, odom = wait_until(same_stamp, 20, "a /tf transform with the stamp of a robot_2 ground_truth")
    p = odom.pose.pose
    assert math.isclose(tr.transform.translation.x, p.position.x) and math.isclose(tr.transform.translation.y,
                                                                                    p.position.y)
    assert math.isclose(tr.transform.rotation.z, p.orientation.z) and math.isclose(tr.transform.rotation.w,
                                                                                    p.orientation.w)
