"""The simulator node and a fake robot on one executor, in this process: the lockstep loop without processes."""
import contextlib
import math

import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from graph import spin_until
from msgs_json import codec, qos, topics
from msgs_json.conversions import stamp


class FakeRobot(Node):
    """Answers every sensor bundle with a fixed forward speed, stamped with the bundle's tick, as a robot
    process's behaviour node would. ``echo``: also answer each bundle a second time, and answer the previous
    bundle again after it (a duplicate and a stale answer per tick)."""

    def __init__(self, robot_id: int, v: float, echo: bool = False, **kwargs):
        super().__init__("fake_robot", namespace=topics.robot_ns(robot_id), **kwargs)
        self.v = v
        self.echo = echo
        self.stamps: list[float] = []
        self.cmd = self.create_publisher(TwistStamped, topics.CMD_VEL, qos.COMMAND)
        self.create_subscription(String, topics.SENSORS, self.on_sensors, qos.SENSOR)

    def answer(self, t: float, v: float) -> None:
        m = TwistStamped()
        m.header.stamp = stamp(t)
        m.twist.linear.x = v
        self.cmd.publish(m)

    def on_sensors(self, msg):
        t = codec.decode("sensors", msg.data)["stamp"]
        if self.echo and self.stamps:
            self.answer(self.stamps[-1], -self.v)  # stale: the last tick's, reversing
        self.stamps.append(t)
        self.answer(t, self.v)
        if self.echo:
            self.answer(t, -self.v)  # a duplicate, reversing


@contextlib.contextmanager
def lockstep_with(context, robot_factory, duration_s: float):
    """A one-robot lockstep simulator and the robot ``robot_factory(context)`` on one executor; both destroyed after."""
    from sim_bridge.sim_node import SimNode
    sim = SimNode(context=context, parameter_overrides=[
        Parameter("robots", value=1), Parameter("lockstep", value=True), Parameter("rtf", value=0.0),
        Parameter("duration_s", value=duration_s), Parameter("startup_timeout_s", value=10.0),
        Parameter("lockstep_timeout_s", value=5.0)])
    robot = robot_factory(context)
    ex = SingleThreadedExecutor(context=context)
    for n in (sim, robot):
        ex.add_node(n)
    try:
        yield sim, robot, ex
    finally:
        ex.shutdown()
        for n in (robot, sim):
            n.destroy_node()


def _steps_of(robot, what=lambda t, bundle, fix: fix) -> list:
    """What the forage robot's controller is stepped with, one ``what(t, bundle, fix)`` per step, as it steps
    (the controller still steps)."""
    got, inner = [], robot.controller.step

    def step(t, bundle, fix, rx):
        got.append(what(t, bundle, fix))
        return inner(t, bundle, fix, rx)
    robot.controller.step = step
    return got


@pytest.mark.timeout(120)
def test_the_simulator_and_a_fake_robot_on_one_executor_run_lockstep_and_the_robot_drives(context):
    with lockstep_with(context, lambda ctx: FakeRobot(1, 0.1, context=ctx), 3.0) as (sim, robot, ex):
        g0 = sim.world.ground_truth(1)
        sim.run(ex)
        s = sim.summary()
        assert s["sim_seconds"] == pytest.approx(3.0, abs=0.11), s
        assert s["counts"]["robot_1"].get("lockstep_timeouts", 0) == 0, s["counts"]
        # one answer per sensor tick (10 Hz): the robot saw every bundle in order
        assert len(robot.stamps) >= 29 and robot.stamps == sorted(robot.stamps), robot.stamps[:5]
        g1 = sim.world.ground_truth(1)
        moved = math.hypot(g1["x"] - g0["x"], g1["y"] - g0["y"])
        assert 0.15 < moved < 0.35, f"at 0.1 m/s for 3 s the robot drove {moved:.3f} m"


@pytest.mark.timeout(120)
def test_the_simulator_takes_one_answer_per_tick_and_drops_duplicate_and_stale_ones(context):
    """A second answer to a bundle, and an answer to the last bundle that comes after the next one, name a tick
    the simulator is not waiting on: counted and dropped, never taken for the next tick's (here both reverse,
    so a robot that had taken them would not drive forward)."""
    with lockstep_with(context, lambda ctx: FakeRobot(1, 0.1, echo=True, context=ctx), 3.0) as (sim, robot, ex):
        g0 = sim.world.ground_truth(1)
        sim.run(ex)
        c = sim.summary()["counts"]["robot_1"]
        ticks = sim.summary()["ticks"]
    assert c.get("lockstep_timeouts", 0) == 0, c
    assert c["cmd_vel_received"] == ticks, f"{c['cmd_vel_received']} answers taken for {ticks} ticks: {c}"
    assert c.get("duplicate_answers", 0) + c.get("stale_answers", 0) >= ticks, \
        f"the robot sent two extra answers per tick, but only these were dropped: {c}"
    g1 = sim.world.ground_truth(1)
    moved = math.hypot(g1["x"] - g0["x"], g1["y"] - g0["y"])
    assert 0.15 < moved < 0.35, f"taking only each tick's first answer (0.1 m/s for 3 s), the robot drove {moved:.3f} m"


@pytest.mark.timeout(120)
def test_each_bundle_names_the_position_fix_published_with_its_tick(context):
    from geometry_msgs.msg import PoseWithCovarianceStamped
    bundles, fixes = [], []

    class Recording(FakeRobot):
        def __init__(self, ctx):
            super().__init__(1, 0.0, context=ctx)
            self.create_subscription(PoseWithCovarianceStamped, topics.POSITION,
                                     lambda m: fixes.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9), 100)

        def on_sensors(self, msg):
            bundles.append(codec.decode("sensors", msg.data))
            super().on_sensors(msg)
    with lockstep_with(context, Recording, 4.0) as (sim, robot, ex):
        sim.run(ex)
        for _ in range(50):  # what is still on its way
            ex.spin_once(timeout_sec=0.01)
        named = sorted({round(b["stamp"], 6) for b in bundles if b["deliveries"]["position"]})
        assert len(named) >= 3, f"4 s of bundles named only {len(named)} fixes"
        assert named == sorted({round(t, 6) for t in fixes}), f"bundles name fixes at {named}, fixes came at {fixes}"
        assert all(b["deliveries"]["radio"] == b["deliveries"]["ir"] == 0 for b in bundles), "one robot: no packets"


@pytest.mark.timeout(120)
def test_the_handshake_repeats_the_first_bundle_until_the_lockstep_instructor_has_answered(context):
    """A lockstep instructor answers only once it has heard the leader's cmd_vel, which the leader sends only in
    answer to a bundle: while the instructor owes the first tick, the robots get that bundle again (here the
    instructor answers only after the robot has seen it three times; without the repeats the start would wait
    for startup_timeout_s and then go on without it). An answer to one more repeat than was needed, coming once
    the simulator has gone on, is expected and not counted as a stale answer (here one is sent on purpose); nor
    are the robot's answers to the repeats after its first."""
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from sim_bridge.sim_node import SimNode
    from std_msgs.msg import Header
    sim = SimNode(context=context, parameter_overrides=[
        Parameter("robots", value=1), Parameter("lockstep", value=True), Parameter("rtf", value=0.0),
        Parameter("duration_s", value=0.5), Parameter("startup_timeout_s", value=5.0),
        Parameter("lockstep_timeout_s", value=5.0), Parameter("lockstep_instructor", value=True)])
    robot = FakeRobot(1, 0.0, context=context)
    inst = Node("fake_instructor", context=context)
    answered, first = [], []  # the ground truths answered: their times, their stamps
    tick = inst.create_publisher(Header, topics.INSTRUCTOR_TICK, qos.COMMAND)

    def on_truth(msg):
        if robot.stamps and robot.stamps.count(robot.stamps[0]) >= 3:
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            if answered and t > answered[0] and len(set(answered)) == 1:  # the first tick after the handshake's
                tick.publish(Header(stamp=first[0], frame_id="instructor"))  # (a late extra answer)
            answered.append(t)
            first.append(msg.header.stamp)
            tick.publish(Header(stamp=msg.header.stamp, frame_id="instructor"))
    inst.create_subscription(Odometry, topics.robot_topic(1, topics.GROUND_TRUTH), on_truth, qos.COMMAND)
    ex = SingleThreadedExecutor(context=context)
    for n in (sim, robot, inst):
        ex.add_node(n)
    try:
        sim.run(ex)
        s = sim.summary()
    finally:
        ex.shutdown()
        for n in (inst, robot, sim):
            n.destroy_node()
    assert robot.stamps.count(robot.stamps[0]) >= 3, \
        f"the robot saw the first bundle {robot.stamps.count(robot.stamps[0])} time(s) while the instructor owed it"
    assert answered and answered[0] == robot.stamps[0], f"the instructor answered {answered[:3]}"
    assert s["sim_seconds"] == pytest.approx(0.5, abs=0.11), s
    assert len(set(answered)) > 1, f"the instructor answered only {sorted(set(answered))}"
    assert not s["instructor_counts"], f"counted against the instructor: {s['instructor_counts']}"
    c = s["counts"]["robot_1"]
    assert not c.get("duplicate_answers") and not c.get("stale_answers"), f"counted against the robot: {c}"


@pytest.mark.timeout(120)
@pytest.mark.parametrize("kind", ["forage", "troupe", "pattern"])
def test_a_robot_answers_every_repeat_of_a_bundle_with_its_tick_and_steps_it_once(context, kind):
    """The lockstep start-up handshake repeats the first tick's sensors. A robot answers each repeat again (its
    first answer may have gone out before the simulator's subscription matched, e.g. when a recorder's matched
    first), with the same stamp, the bundle's: the simulator takes one answer per tick. It steps the bundle once."""
    from sim_bridge.world import World
    tick = World(n_robots=1, seed=2).step()
    bundle = dict(tick.sensors[1], deliveries={"position": 0, "radio": 0, "ir": 0, "reinforcement": 0})
    steps = []
    if kind == "forage":
        from robot_nodes.forage_node import ForageBehaviourNode
        robot = ForageBehaviourNode(1, policy=None, context=context)
        steps = _steps_of(robot, lambda t, bundle, fix: t)
    else:
        from robot_nodes.pattern_node import PatternNode
        from robot_nodes.troupe_node import TroupeBehaviourNode
        robot = (TroupeBehaviourNode if kind == "troupe" else PatternNode)(1, context=context)
        robot.answer.is_repeat = lambda seq, t, inner=robot.answer.is_repeat: (
            inner(seq, t) or steps.append(t) or False)
    test = Node("repeat_test", context=context)
    sensors = test.create_publisher(String, "/robot_1/" + topics.SENSORS, qos.SENSOR_PUBLISH)
    answers = []
    test.create_subscription(TwistStamped, "/robot_1/" + topics.CMD_VEL, answers.append, qos.COMMAND)
    ex = SingleThreadedExecutor(context=context)
    for n in (robot, test):
        ex.add_node(n)
    try:
        spin_until(ex, "match of the test's sensors publisher and the robot's cmd_vel publisher",
                    lambda: sensors.get_subscription_count() >= 1 and robot.cmd.get_subscription_count() >= 1)
        for k in range(4):  # the bundle, then three repeats
            sensors.publish(String(data=codec.encode("sensors", bundle)))
            spin_until(ex, f"the answer to the bundle's {k}th repeat", lambda k=k: len(answers) == k + 1)
        want = stamp(bundle["stamp"])
        assert all((a.header.stamp.sec, a.header.stamp.nanosec) == (want.sec, want.nanosec) for a in answers), \
            f"answers to one bundle stamped {[(a.header.stamp.sec, a.header.stamp.nanosec) for a in answers]}, " \
            f"not the bundle's {want}"
        assert all(a.header.frame_id == "robot_1/base_link" for a in answers), answers[0].header
        assert len(steps) == 1, f"one bundle repeated 3 times was stepped {len(steps)} times"
        nxt = dict(bundle, seq=bundle["seq"] + 1, stamp=bundle["stamp"] + 0.1)
        sensors.publish(String(data=codec.encode("sensors", nxt)))
        spin_until(ex, "the answer to the next bundle", lambda: len(answers) == 5)
        want = stamp(nxt["stamp"])
        assert (answers[-1].header.stamp.sec, answers[-1].header.stamp.nanosec) == (want.sec, want.nanosec)
        assert len(steps) == 2
    finally:
        ex.shutdown()
        for n in (test, robot):
            n.destroy_node()


@contextlib.contextmanager
def _fix_holder(context, name: str, probe: bool = False):
    """A foraging robot whose hold waits 60 s (a slow machine must not run it out while a test watches), and a test
    node that publishes its sensor bundles and position fixes and hears its cmd_vel, on one executor, matched.
    With ``probe``, a second node on its own executor also hears the fixes (``seen``): what the robot's reader has
    been handed, with the robot not spinning. Yields a namespace; ``bundle`` is a tick's bundle naming one fix."""
    from types import SimpleNamespace
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from msgs_json.conversions import fix_to_pose
    from robot_nodes.forage_node import ForageBehaviourNode
    from sim_bridge.world import World
    tick = World(n_robots=1, seed=2).step()
    robot = ForageBehaviourNode(1, policy=None, context=context)
    robot.hold.timeout_s = 60.0
    r = SimpleNamespace(robot=robot, stepped=_steps_of(robot), answers=[], seen=[], tick=tick,
                        bundle=dict(tick.sensors[1], deliveries={"position": 1, "radio": 0, "ir": 0, "reinforcement": 0}),
                        fix={"x": 1.0, "y": 1.0, "theta": 0.0, "cov": [0.01, 0.01, 0.01]})
    test = Node(name, context=context)
    sensors = test.create_publisher(String, "/robot_1/" + topics.SENSORS, qos.SENSOR_PUBLISH)
    position = test.create_publisher(PoseWithCovarianceStamped, "/robot_1/" + topics.POSITION, qos.SENSOR_PUBLISH)
    test.create_subscription(TwistStamped, "/robot_1/" + topics.CMD_VEL, r.answers.append, qos.COMMAND)
    r.ex, r.probe_ex = SingleThreadedExecutor(context=context), SingleThreadedExecutor(context=context)
    nodes = [robot, test]
    if probe:
        nodes.append(Node(name + "_probe", context=context))
        nodes[-1].create_subscription(PoseWithCovarianceStamped, "/robot_1/" + topics.POSITION, r.seen.append,
                                      qos.SENSOR)
        r.probe_ex.add_node(nodes[-1])
    for n in nodes[:2]:
        r.ex.add_node(n)
    r.send_bundle = lambda: sensors.publish(String(data=codec.encode("sensors", r.bundle)))
    r.send_fix = lambda: position.publish(fix_to_pose(r.fix, tick.time))
    try:
        spin_until(r.ex, "match of the test's publishers", lambda: sensors.get_subscription_count() >= 1
                    and position.get_subscription_count() >= 1 + probe and test.count_publishers("/robot_1/cmd_vel") >= 1)
        yield r
    finally:
        r.ex.shutdown()
        r.probe_ex.shutdown()
        for n in reversed(nodes):
            n.destroy_node()


@pytest.mark.timeout(120)
def test_a_robot_holds_a_bundle_until_the_fix_it_names_has_come_then_answers(context):
    """DDS orders no messages across topics: a bundle can come before the fix published just before it. The
    behaviour node then waits for the fix (and answers the tick with cmd_vel only once it has stepped)."""
    with _fix_holder(context, "holder_test") as r:
        r.send_bundle()
        spin_until(r.ex, "held bundle", lambda: r.robot.hold.held is not None)
        checks = r.robot.hold.checks
        spin_until(r.ex, "two of the hold's timer checks", lambda: r.robot.hold.checks >= checks + 2)
        assert not r.stepped and not r.answers, "the robot stepped and answered before its fix came"
        assert r.robot.hold.held is not None and r.robot.hold.released == 0, "the hold let the bundle go without its fix"
        r.send_fix()
        spin_until(r.ex, "cmd_vel answer after the fix", lambda: r.answers)
        assert len(r.stepped) == 1 and r.stepped[0] is not None and r.stepped[0]["x"] == pytest.approx(1.0), r.stepped
        assert r.robot.hold.released == 0


@pytest.mark.timeout(120)
def test_a_robot_woken_past_the_hold_timeout_takes_the_fix_that_came_meanwhile(context):
    """A robot held off the CPU past the hold's timeout wakes to its ready hold timer and the ready fix at once,
    and rclpy serves the timer first: the hold must not step the bundle without the fix waiting behind it."""
    with _fix_holder(context, "woken_test", probe=True) as r:
        hold = r.robot.hold
        timer = next(t for t in r.robot.timers if getattr(t.callback, "__self__", None) is hold)  # the hold's
        r.send_bundle()
        spin_until(r.ex, "held bundle", lambda: hold.held is not None)
        r.send_fix()
        spin_until(r.probe_ex, "the fix at the probe", lambda: r.seen)
        hold.timeout_s = 0.0  # the robot was off the CPU past its timeout ...
        # ... and wakes with its hold timer ready beside the fix (only the probe spins meanwhile)
        spin_until(r.probe_ex, "the robot's hold timer coming due", lambda: timer.time_until_next_call() <= 0, 10.0)
        spin_until(r.ex, "cmd_vel answer", lambda: r.answers)
        assert hold.released == 0, "the hold stepped the bundle without the fix that was waiting"
        assert len(r.stepped) == 1 and r.stepped[0] is not None and r.stepped[0]["x"] == pytest.approx(1.0), r.stepped


def test_the_hold_steps_a_bundle_without_what_it_misses_only_at_the_second_overdue_look():
    """No ROS: the timer's first look past the timeout marks the bundle; a delivery before the next look is taken
    (stepped, not released); a bundle still missing it at the next look is released. An arrival's poll never
    releases."""
    from robot_nodes.bundle_hold import BundleHold

    class Log:
        def warn(self, *a, **k):
            pass

    have, stepped = [], []
    hold = BundleHold(lambda b: [] if have else ["position"], stepped.append, Log(), timeout_s=0.0)
    hold.offer({"seq": 1})
    hold.poll()
    hold.expire()
    assert hold.held is not None and not stepped, "the first overdue look stepped the bundle"
    have.append(1)
    hold.poll()
    assert stepped == [{"seq": 1}] and hold.released == 0
    have.clear()
    hold.offer({"seq": 2})
    hold.expire()
    assert hold.held is not None and hold.released == 0
    hold.expire()
    assert hold.held is None and hold.released == 1 and stepped[-1] == {"seq": 2}, "the second look did not release"


def test_after_a_simulator_restart_a_repeated_held_bundle_is_stepped_once(context):
    """A restarted simulator (a new /sim/epoch) repeats its first bundle in the start-up handshake and sends the
    fix it names once: each repeat while the bundle is held waits with it, and the bundle is stepped once, with
    the fix, as on a first start."""
    from std_msgs.msg import UInt32
    from robot_nodes.forage_node import ForageBehaviourNode
    from sim_bridge.world import World
    tick = World(n_robots=1, seed=2).step()
    robot = ForageBehaviourNode(1, policy=None, context=context)
    try:
        robot.hold.timeout_s = 60.0  # the test watches the hold; it must not run out meanwhile
        stepped = _steps_of(robot)
        robot.on_sim_epoch(UInt32(data=1))
        robot.on_sim_epoch(UInt32(data=2))  # the simulator restarted
        bundle = dict(tick.sensors[1], deliveries={"position": 1, "radio": 0, "ir": 0, "reinforcement": 0})
        msg = String(data=codec.encode("sensors", bundle))
        for _ in range(3):  # the bundle, then two handshake repeats; its fix is not here yet
            robot.on_sensors(msg)
        assert robot.hold.held is not None and not stepped and robot.hold.released == 0, \
            f"a repeat stepped the held tick: {len(stepped)} steps, {robot.hold.released} released"
        robot.fix = {"x": 1.0, "y": 1.0, "theta": 0.0, "cov": [0.01, 0.01, 0.01]}
        robot.hold.poll()
        assert len(stepped) == 1 and stepped[0] is not None and robot.hold.released == 0, stepped
        assert robot.epochs == 1, "the restart is a new epoch"
    finally:
        robot.destroy_node()


def _sink(receive):
    """A stand-in publisher: what is published goes to ``receive``; every subscriber acknowledges at once."""
    return type("Sink", (), {"publish": staticmethod(receive), "wait_for_all_acked": staticmethod(lambda d: True),
                             "topic_name": "sink"})()


def _troupe_leader(context):
    """A troupe leader's behaviour and learner nodes, as its robot process builds them."""
    from robot_nodes.troupe_node import make_troupe_nodes
    args = type("A", (), {"id": 1, "role": "leader", "seed": 0, "size": 2})()
    return make_troupe_nodes(args, context=context)


def _bundle(k: int, ir: int) -> dict:
    """Robot 1's sensor bundle of the k-th tick after a fixed one, its manifest naming ``ir`` IR codes."""
    from sim_bridge.world import World
    b0 = World(n_robots=1, seed=2).step().sensors[1]
    return dict(b0, seq=b0["seq"] + k, stamp=b0["stamp"] + 0.1 * k,
                deliveries={"position": 0, "radio": 0, "ir": ir, "reinforcement": 0})


def _time_out(hold) -> None:
    """Make the held bundle's hold run out, and let the hold's timer see it twice (the first look marks it)."""
    from robot_nodes.bundle_hold import HOLD_TIMEOUT_S
    hold.held = (hold.held[0], hold.held[1] - HOLD_TIMEOUT_S - 0.01)
    hold.expire()
    hold.expire()


def test_a_stamp_a_header_cannot_hold_is_answered_with_the_last_stamp_counted_and_reported(context):
    """A schema-valid bundle stamp such as 1e308 does not fit a builtin_interfaces/Time: the answer keeps the last
    stamp (the simulator drops it as stale or a duplicate), and the forage node reports the count on /diagnostics."""
    from geometry_msgs.msg import Twist
    from robot_nodes.forage_node import ForageBehaviourNode
    robot = ForageBehaviourNode(1, policy=None, context=context)
    sent, diags = [], []
    robot.answer.publisher = _sink(sent.append)
    robot.diag_pub = _sink(diags.append)
    try:
        robot.answer.send(Twist(), 2.5)
        robot.answer.send(Twist(), 1e308)
        robot.answer.send(Twist(), float("nan"))
        stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in sent]
        assert stamps == [(2, 500_000_000)] * 3, f"answers stamped {stamps}, not all with the last good stamp"
        robot.publish_diagnostics()
        values = {kv.key: kv.value for kv in diags[-1].status[0].values}
        assert values.get("unstampable_stamps") == "2", f"/diagnostics values: {values}"
    finally:
        robot.destroy_node()


@pytest.mark.timeout(120)
def test_a_troupe_leader_answers_a_tick_only_after_its_learner_handled_the_ir_it_delivered(context):
    """DDS orders no messages across topics: the bundle of the tick that delivered the IR code can come before the
    code. The leader then holds its answer until its learner has chosen, its signal packet is out and its action
    has come: the answer to that tick already drives the action, which starts at the tick's stamp, and the packet
    arrives before the answer."""
    from std_msgs.msg import UInt8, UInt8MultiArray
    behaviour, learner = _troupe_leader(context)
    bundle = _bundle(0, ir=1)
    test = Node("troupe_hold_test", context=context)
    sensors = test.create_publisher(String, "/robot_1/" + topics.SENSORS, qos.SENSOR_PUBLISH)
    ir = test.create_publisher(UInt8, "/robot_1/" + topics.IR_RX, qos.EVENT)
    order, answers, actions = [], [], []
    test.create_subscription(TwistStamped, "/robot_1/" + topics.CMD_VEL,
                             lambda m: (order.append("answer"), answers.append(m)), qos.COMMAND)
    test.create_subscription(UInt8MultiArray, "/robot_1/" + topics.RADIO_TX, lambda m: order.append("signal"),
                             qos.COMMAND)
    test.create_subscription(String, "/robot_1/" + topics.BEHAVIOUR_EVENTS,
                             lambda m: actions.append(codec.decode("experiment_event", m.data)), qos.EVENT)
    ex = SingleThreadedExecutor(context=context)
    for n in (behaviour, learner, test):
        ex.add_node(n)
    try:
        spin_until(ex, "match of the test's publishers and subscriptions with the leader's",
                    lambda: sensors.get_subscription_count() >= 1 and ir.get_subscription_count() >= 1
                    and behaviour.cmd.get_subscription_count() >= 1 and learner.radio_pub.get_subscription_count() >= 1
                    and behaviour.events.get_subscription_count() >= 1)
        sensors.publish(String(data=codec.encode("sensors", bundle)))
        spin_until(ex, "the leader holding the bundle that names an IR code", lambda: behaviour.hold.held is not None)
        assert not answers, "the leader answered the tick before its IR code had come"
        ir.publish(UInt8(data=1))
        spin_until(ex, "the answer to the held bundle", lambda: answers)
        spin_until(ex, "the action event", lambda: actions)
        assert order[:2] == ["signal", "answer"], f"the signal packet must come before the answer: {order}"
        want = stamp(bundle["stamp"])
        assert (answers[0].header.stamp.sec, answers[0].header.stamp.nanosec) == (want.sec, want.nanosec)
        assert actions[0]["stamp"] == bundle["stamp"], f"the action started at {actions[0]['stamp']}, not the tick"
        assert answers[0].twist.linear.x != 0 or answers[0].twist.angular.z != 0, \
            f"the answer to the tick does not drive the chosen action: {answers[0].twist}"
        assert behaviour.hold.released == 0
    finally:
        ex.shutdown()
        for n in (test, behaviour, learner):
            n.destroy_node()


def test_a_troupe_bundle_naming_deliveries_that_never_come_costs_one_hold_not_every_later_one(context):
    """A schema-valid bundle whose manifest names a million IR codes (a foreign publisher, a broken simulator) is
    answered after the hold's timeout; the next bundle, naming none, is answered at once."""
    behaviour, learner = _troupe_leader(context)
    sent = []
    behaviour.answer.publisher = _sink(sent.append)
    try:
        behaviour.on_sensors(String(data=codec.encode("sensors", _bundle(0, ir=10**6))))
        assert not sent and behaviour.hold.held is not None, "a bundle naming IR codes that have not come was answered"
        _time_out(behaviour.hold)
        assert len(sent) == 1 and behaviour.hold.released == 1
        behaviour.on_sensors(String(data=codec.encode("sensors", _bundle(1, ir=0))))
        assert len(sent) == 2 and behaviour.hold.held is None, "the next bundle waited for the poisoned one's codes"
    finally:
        for n in (behaviour, learner):
            n.destroy_node()


def test_after_a_hold_runs_out_a_late_delivery_does_not_free_the_tick_after_next(context):
    """A bundle naming an IR code that is late beyond the hold's timeout is answered without it; the code then
    comes, in the next tick's window (which names none). The tick after that, naming its own code, waits for it."""
    from std_msgs.msg import UInt8
    behaviour, learner = _troupe_leader(context)
    sent = []
    behaviour.answer.publisher = _sink(sent.append)
    learner.radio_pub = _sink(lambda m: None)
    learner.action_pub = _sink(behaviour.on_action)

    def bundle(k, ir):
        return String(data=codec.encode("sensors", _bundle(k, ir)))
    try:
        behaviour.on_sensors(bundle(0, 1))
        _time_out(behaviour.hold)
        assert len(sent) == 1 and behaviour.hold.released == 1
        learner.on_input(UInt8(data=0))  # the late code, and the action the leader chose for it
        behaviour.on_sensors(bundle(1, 0))
        assert len(sent) == 2, "the tick that names no delivery waited"
        behaviour.on_sensors(bundle(2, 1))
        assert len(sent) == 2 and behaviour.hold.held is not None, "the late code freed a later tick that names its own"
        learner.on_input(UInt8(data=1))
        assert len(sent) == 3 and behaviour.hold.held is None, "its own code came, and the tick was still not answered"
    finally:
        for n in (behaviour, learner):
            n.destroy_node()


class LossyRobot(FakeRobot):
    """Every 5th tick's bundle is "lost" on the way: ``mode`` "bundle", the robot never sees its first copy;
    ``mode`` "answer", its answer is held back until the bundle comes again, and then goes out together with the
    answer to the repeat (two answers to one tick, as when a robot's answer is late and the simulator resent)."""

    def __init__(self, robot_id: int, mode: str, **kwargs):
        super().__init__(robot_id, 0.1, **kwargs)
        self.mode = mode
        self.seen: dict[float, int] = {}
        self.lost = 0

    def on_sensors(self, msg):
        t = codec.decode("sensors", msg.data)["stamp"]
        n = self.seen[t] = self.seen.get(t, 0) + 1
        lossy = round(t * 10) % 5 == 4
        if lossy and n == 1:
            self.lost += 1
            return
        if lossy and n == 2 and self.mode == "answer":
            self.answer(t, self.v)  # the first answer, late
        self.stamps.append(t)
        self.answer(t, self.v)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("mode", ["bundle", "answer"])
def test_a_bundle_lost_on_the_way_is_sent_again_and_costs_no_lockstep_timeout(context, mode):
    """Sensors are consumed best-effort: under load a bundle can be lost (seen beside two CPU hogs, where 3 of 4
    four-robot runs then counted lockstep timeouts and took a different course). The simulator sends a robot that
    has not answered its bundle again every lockstep_resend_s, and a second answer to a resent tick is expected,
    not a duplicate. Here the lockstep timeout is 5 s: each loss would otherwise cost that, and count."""
    with lockstep_with(context, lambda ctx: LossyRobot(1, mode, context=ctx), 2.0) as (sim, robot, ex):
        sim.set_parameters([Parameter("lockstep_resend_s", value=0.05)])
        sim.run(ex)
        s = sim.summary()
    c = s["counts"]["robot_1"]
    assert robot.lost >= 3, f"the test lost only {robot.lost} bundles"
    assert c.get("lockstep_timeouts", 0) == 0, f"a lost bundle cost a lockstep timeout: {c}"
    assert c.get("sensors_resent", 0) >= robot.lost, f"{robot.lost} bundles lost, {c.get('sensors_resent', 0)} resent"
    assert c["cmd_vel_received"] == s["ticks"], f"{c['cmd_vel_received']} answers taken for {s['ticks']} ticks: {c}"
    assert not c.get("duplicate_answers") and not c.get("stale_answers"), f"counted against the robot: {c}"
    assert s["sim_seconds"] == pytest.approx(2.0, abs=0.11), s


def _losing_first_fixes(robot) -> list:
    """Make the robot's position subscription lose the first copy of every fix (as a best-effort fix is lost under
    load); returns the stamps lost, as they are lost."""
    lost, seen = [], set()
    sub = next(s for s in robot.subscriptions if s.topic_name.endswith("/" + topics.POSITION))

    def lossy(msg, info, inner=sub.callback):
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if key not in seen:
            seen.add(key)
            lost.append(key)
            return
        inner(msg, info)
    sub.callback = lossy
    return lost


@pytest.mark.timeout(120)
def test_a_position_fix_lost_on_the_way_is_sent_again_with_its_bundle_and_the_tick_steps_with_it(context):
    """Position fixes are consumed best-effort too: a lost fix held its bundle for the hold's 0.5 s and the robot then
    stepped without it (deliveries_missing), and took another course (2 of 6 four-robot runs beside two CPU hogs).
    The simulator's resend of an unanswered tick sends its fix again before the bundle. Here the robot loses the
    first copy of every fix, so without that every fix would cost a released hold."""
    from robot_nodes.forage_node import ForageBehaviourNode
    with lockstep_with(context, lambda ctx: ForageBehaviourNode(1, policy=None, context=ctx), 4.0) as (sim, robot, ex):
        stepped = _steps_of(robot, lambda t, bundle, fix: (bundle["deliveries"]["position"], fix))
        lost = _losing_first_fixes(robot)
        sim.set_parameters([Parameter("lockstep_resend_s", value=0.05)])
        sim.run(ex)
        s = sim.summary()
    named = [fix for wanted, fix in stepped if wanted]
    assert len(lost) >= 3, f"the test lost only {len(lost)} fixes"
    assert robot.hold.released == 0, f"{robot.hold.released} bundles stepped without their fix ({len(lost)} lost)"
    assert len(named) >= len(lost) and all(f is not None for f in named), \
        f"of {len(named)} ticks that named a fix, {sum(f is None for f in named)} stepped without it"
    c = s["counts"]["robot_1"]
    # (the first tick's fix comes again with the start-up handshake's repeats of its bundle, the others with resends)
    assert c.get("lockstep_timeouts", 0) == 0 and c.get("sensors_resent", 0) >= len(lost) - 1, c


def test_a_second_copy_of_a_fix_already_taken_is_not_taken_for_the_next_tick(context):
    """A resent fix can come after the first copy was taken and its tick stepped (the first was late, not lost): the
    copy is ignored (counted as position_repeats), and the next bundle that names a fix waits for its own."""
    from msgs_json.conversions import fix_to_pose
    from robot_nodes.forage_node import ForageBehaviourNode
    robot = ForageBehaviourNode(1, policy=None, context=context)
    robot.answer.publisher = _sink(lambda m: None)
    robot.hold.timeout_s = 60.0  # the test looks at the hold; it must not run out meanwhile
    stepped = _steps_of(robot)
    try:
        first = dict(_bundle(0, ir=0), deliveries={"position": 1, "radio": 0, "ir": 0, "reinforcement": 0})
        second = dict(_bundle(1, ir=0), deliveries={"position": 1, "radio": 0, "ir": 0, "reinforcement": 0})
        fix = fix_to_pose({"x": 1.0, "y": 1.0, "theta": 0.0, "cov": [0.01, 0.01, 0.01]}, first["stamp"])
        robot.on_position(fix)
        robot.on_sensors(String(data=codec.encode("sensors", first)))
        assert len(stepped) == 1 and stepped[0] is not None, "the first tick did not step with its fix"
        robot.on_position(fix)  # the resent copy, late
        robot.on_sensors(String(data=codec.encode("sensors", second)))
        assert len(stepped) == 1, "the next tick stepped with the last tick's fix again"
        assert robot.hold.held is not None and robot.fix_repeats == 1, (robot.hold.held, robot.fix_repeats)
    finally:
        robot.destroy_node()
