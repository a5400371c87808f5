"""The simulator node with robot processes over real DDS: driving, radio, watchdog, lockstep, bad input."""
import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String, UInt8MultiArray

from graph import SOCBOTS, clock_s, diag_values, wait_until
from msgs_json import codec, qos, radio


def sim_cmd(robots, *extra):
    return [SOCBOTS, "sim", "--robots", str(robots), "--seed", "3", *extra]


def pattern(rid, v=0.0, w=0.0, beacon=0.0):
    return [SOCBOTS, "robot", "--id", str(rid), "--behaviour", "pattern", "--ros-args",
            "-p", f"v:={v}", "-p", f"w:={w}", "-p", f"beacon_period_s:={beacon}"]


def test_robot_process_drives_the_simulator_and_reads_its_sensors(ros, procs):
    sim = procs.start(sim_cmd(1, "--rtf", "4"), name="sim")
    bot = procs.start(pattern(1, v=0.2, w=0.0), name="robot_1")
    ros.subscribe("/robot_1/sensors", String, qos.SENSOR)
    ros.subscribe("/robot_1/ground_truth", Odometry, qos.SENSOR)
    sensors = ros.wait_for("/robot_1/sensors", 5, timeout=30, procs=[sim, bot])
    bundle = codec.decode("sensors", sensors[-1].data)
    assert len(bundle["ir"]) == 8 and len(bundle["bump"]) == 8 and bundle["robot"] == 1
    truth = ros.wait_for("/robot_1/ground_truth", 2, timeout=30, procs=[sim, bot])
    x0 = truth[0].pose.pose.position.x, truth[0].pose.pose.position.y

    def moved():
        m = ros.got("/robot_1/ground_truth")[-1]
        p = m.pose.pose.position
        return math.hypot(p.x - x0[0], p.y - x0[1]) > 0.2 and m.twist.twist.linear.x > 0.1
    wait_until(moved, 30, "robot_1 to move 0.2 m forward at the commanded 0.2 m/s (ground_truth)")


def test_two_robots_exchange_radio_packets_through_the_simulator(ros, procs):
    sim = procs.start(sim_cmd(2, "--rtf", "4"), name="sim")
    a = procs.start(pattern(1, beacon=1.0), name="robot_1")
    b = procs.start(pattern(2, beacon=1.0), name="robot_2")
    ros.subscribe("/robot_1/radio/rx", UInt8MultiArray)
    ros.subscribe("/robot_2/radio/rx", UInt8MultiArray)
    for rid, sender in ((2, 1), (1, 2)):
        got = ros.wait_for(f"/robot_{rid}/radio/rx", 5, timeout=60, procs=[sim, a, b])
        stamps = []
        for m in got:
            data = bytes(m.data)
            assert len(data) == radio.PACKET_BYTES, f"robot_{rid} received a {len(data)}-byte packet"
            name, who, fields = radio.unpack(data)
            assert (name, who) == ("beacon", sender), (name, who)
            stamps.append(fields["stamp_ds"] / 10.0)
        gaps = [t1 - t0 for t0, t1 in zip(stamps, stamps[1:])]
        assert min(gaps) >= 1.0 - 1e-6, f"robot_{sender} got packets through faster than 1 Hz: gaps {gaps}"


def test_killed_robot_is_stopped_by_the_watchdog_and_lockstep_goes_on(ros, procs):
    # a lockstep timeout of 5 s wall: with 0.5 s, a fresh-clone CI run once saw robot_2 too answer later than the
    # timeout at the kill, marked absent, and stopped by the watchdog while the world raced on at rtf max; the
    # default 1 s leaves the same to a stall of a second. The kill then costs the world 5 s of wall time, once
    sim = procs.start(sim_cmd(2, "--rtf", "max", "--lockstep", "--ros-args", "-p", "lockstep_timeout_s:=5.0"),
                      name="sim")
    ros.subscribe("/clock", Clock, qos.CLOCK)
    ros.subscribe("/robot_1/ground_truth", Odometry, qos.SENSOR)
    ros.subscribe("/diagnostics", DiagnosticArray)
    # a lockstep simulator waits for its robots: start them once this harness is matched, or at rtf max
    # the run would be over before the harness saw it
    for topic in ("/clock", "/robot_1/ground_truth", "/diagnostics"):
        wait_until(lambda topic=topic: ros.node.count_publishers(topic) > 0, 30, f"the simulator's {topic}")
    victim = procs.start(pattern(1, v=0.1), name="robot_1")  # robot_1 starts facing open floor
    other = procs.start(pattern(2), name="robot_2")
    wait_until(lambda: ros.got("/clock") and clock_s(ros.got("/clock")[-1]) > 3, 60,
               "/clock past 3 s in lockstep" + ("" if sim.alive() else sim.describe()))
    wait_until(lambda: ros.got("/robot_1/ground_truth")
               and ros.got("/robot_1/ground_truth")[-1].twist.twist.linear.x > 0.05, 30,
               "robot_1 driving")
    victim.kill()
    t_kill = clock_s(ros.got("/clock")[-1])
    # the lockstep world keeps going without robot_1 ...
    wait_until(lambda: clock_s(ros.got("/clock")[-1]) > t_kill + 10, 90,
               "/clock to advance 10 s after robot_1 was killed" + ("" if sim.alive() else sim.describe()))
    # ... and the watchdog stopped robot_1
    last = ros.got("/robot_1/ground_truth")[-1]
    assert abs(last.twist.twist.linear.x) < 0.01, f"robot_1 still driving at {last.twist.twist.linear.x} m/s"

    def counted():
        vals = diag_values(ros.got("/diagnostics"), "sim: robot_1")
        return vals if vals and int(vals["watchdog_stops"]) >= 1 and int(vals["lockstep_timeouts"]) >= 1 else None
    wait_until(counted, 30, "/diagnostics counting robot_1's watchdog stop and lockstep timeout")
    assert other.alive() and sim.alive()
    survivor = diag_values(ros.got("/diagnostics"), "sim: robot_2")
    assert int(survivor["watchdog_stops"]) == 0, \
        f"the surviving robot_2 was stopped too: {survivor}\n{other.describe()}\n{sim.describe()}"


def test_bad_input_is_rejected_counted_and_never_stalls_the_world(ros, procs):
    # no robot process here: the test itself is the (misbehaving) robot, so don't wait for one
    sim = procs.start(sim_cmd(1, "--rtf", "4", "--ros-args", "-p", "startup_timeout_s:=0.0"), name="sim")
    ros.subscribe("/clock", Clock, qos.CLOCK)
    ros.subscribe("/diagnostics", DiagnosticArray)
    ros.subscribe("/robot_1/ground_truth", Odometry, qos.SENSOR)
    cmd = ros.publisher("/robot_1/cmd_vel", TwistStamped)
    grip = ros.publisher("/robot_1/gripper/command", String)
    tx = ros.publisher("/robot_1/radio/tx", UInt8MultiArray)
    ros.wait_for_subscribers("/robot_1/cmd_vel", 1, timeout=30)
    ros.wait_for_subscribers("/robot_1/radio/tx", 1, timeout=30)
    ros.wait_for("/clock", 1, timeout=30, procs=[sim])
    ros.wait_for("/robot_1/ground_truth", 1, timeout=30, procs=[sim])
    start = ros.got("/robot_1/ground_truth")[-1].pose.pose.position
    bad = TwistStamped()
    bad.twist.linear.x = float("nan")
    huge = TwistStamped()
    huge.twist.linear.x = 1e9
    huge.twist.angular.z = -float("inf")
    seven = UInt8MultiArray()
    seven.data = bytes(7)
    for i in range(1000):  # a flood, as fast as we can publish
        cmd.publish(bad if i % 2 else huge)
        if i % 10 == 0:
            grip.publish(String(data='{"grip": "squeeze"' if i % 20 else "not json"))
            tx.publish(seven)
    t0 = clock_s(ros.got("/clock")[-1])
    wait_until(lambda: clock_s(ros.got("/clock")[-1]) > t0 + 5, 60,
               "/clock to keep advancing after the flood" + ("" if sim.alive() else sim.describe()))

    def counted():
        v = diag_values(ros.got("/diagnostics"), "sim: robot_1")
        return v if v and int(v["rejected_cmd_vel"]) > 0 and int(v["rejected_gripper"]) > 0 \
            and int(v["radio_dropped"]) > 0 else None
    wait_until(counted, 30, "/diagnostics counting rejected cmd_vel, gripper JSON and 7-byte radio packets")
    assert sim.alive(), sim.describe()
    # the robot never moved on the garbage: every command had a NaN or an infinite component and was rejected
    truth = ros.got("/robot_1/ground_truth")
    end = truth[-1].pose.pose.position
    assert math.hypot(end.x - start.x, end.y - start.y) < 1e-3, (
        f"robot_1 moved from ({start.x:.3f}, {start.y:.3f}) to ({end.x:.3f}, {end.y:.3f}) on rejected commands")
    assert all(math.isfinite(m.twist.twist.linear.x) and math.isfinite(m.twist.twist.angular.z) for m in truth), \
        "a non-finite velocity reached the physics"
    out = sim.output()
    assert out.count("rejected_gripper") < 60, "rejections are not log-throttled"
