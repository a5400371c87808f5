"""What a robot process tells its user: a bad --config in one line; that no sensor bundle comes (no simulator, an
id the simulator does not have, a simulator that died), and nothing while bundles come; and a flood of clock
jumps in its bundles counted every time but not logged every time."""
from __future__ import annotations

import argparse
import subprocess
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from graph import SOCBOTS, diag_values, wait_until
from msgs_json import codec, qos


def test_a_bad_robot_config_is_one_line_and_exit_2(spawns, tmp_path):
    (tmp_path / "torn.json").write_text('{"arena": ')
    for cfg, says in ((tmp_path / "missing.json", "cannot read arena config"), (tmp_path / "torn.json", "not valid JSON")):
        p = subprocess.run([SOCBOTS, "robot", "--id", "1", "--config", str(cfg)], capture_output=True, text=True,
                           timeout=60)
        out = (p.stdout + p.stderr).strip()
        assert p.returncode == 2 and len(out.splitlines()) == 1, f"exit {p.returncode}, {len(out.splitlines())} lines:\n{out}"
        assert out.startswith("socbots robot:") and str(cfg) in out and says in out, out


def _silence_warnings(proc, rid: int) -> int:
    return proc.output().count(f"no bundle on /robot_{rid}/sensors")


def test_each_robot_kind_says_when_no_bundle_comes_and_nothing_while_bundles_come(ros, procs):
    kinds = {1: [], 2: ["--role", "leader"], 3: ["--behaviour", "pattern"]}  # forager, troupe member, test pattern
    robots = {rid: procs.start([SOCBOTS, "robot", "--id", str(rid), *extra], name=f"robot_{rid}")
              for rid, extra in kinds.items()}
    ros.subscribe("/clock", Clock, qos.CLOCK)
    ros.subscribe("/diagnostics", DiagnosticArray)
    for rid, p in robots.items():  # no simulator yet
        wait_until(lambda p=p, rid=rid: _silence_warnings(p, rid) or not p.alive(), 60,
                   f"robot_{rid} warning that no bundle comes\n{p.describe()}")
        assert p.alive() and f"at least {rid} robot" in p.output(), p.describe()
    sim = procs.start([SOCBOTS, "sim", "--robots", "3", "--seed", "3", "--rtf", "1"], name="sim")
    stranger = procs.start([SOCBOTS, "robot", "--id", "4", "--behaviour", "pattern"], name="robot_4")  # not simulated
    for rid, p in robots.items():
        wait_until(lambda p=p, rid=rid: f"sensor bundles on /robot_{rid}/sensors at last" in p.output(), 60,
                   f"robot_{rid} saying that bundles came at last\n{p.describe()}\n{sim.describe()}")
    warned = {rid: _silence_warnings(p, rid) for rid, p in robots.items()}
    t0 = ros.wait_for("/clock", 1, timeout=30, procs=[sim])[-1]
    t0 = t0.clock.sec + t0.clock.nanosec * 1e-9
    # 8 simulated s at rtf 1: longer than the 5 wall s after which a silence is reported
    wait_until(lambda: ros.got("/clock")[-1].clock.sec > t0 + 8, 60, "/clock 8 s on\n" + sim.describe())
    again = {rid: _silence_warnings(p, rid) for rid, p in robots.items()}
    assert again == warned, f"warnings (per robot) while bundles came: from {warned} to {again}"

    def silences():
        got = {rid: (v or {}).get("sensor_silences") for rid in (1, 2)
               for v in [diag_values(ros.got("/diagnostics"), f"robot_{rid}: behaviour")]}
        return got if all(got.values()) else None
    got = wait_until(silences, 30, "/diagnostics of robot_1 and robot_2 with sensor_silences")
    assert got == {1: "1", 2: "1"}, f"one silence each was expected in /diagnostics: {got}"
    wait_until(lambda: _silence_warnings(stranger, 4), 60,
               f"robot_4, which the simulator does not simulate, warning\n{stranger.describe()}")
    assert "at least 4 robots" in stranger.output(), stranger.describe()
    sim.kill()  # SIGKILL: the simulator dies
    for rid, p in robots.items():
        wait_until(lambda p=p, rid=rid: "has the simulator stopped?" in p.output(), 60,
                   f"robot_{rid} warning after the simulator died\n{p.describe()}")


class Sent(list):
    """A publisher that keeps what it is given (and, like one with no subscribers, has nothing to wait for)."""

    def publish(self, msg):
        self.append(msg)

    def wait_for_all_acked(self, timeout=None) -> bool:
        return True


@pytest.mark.parametrize("kind", ["forage", "troupe"])
def test_a_flood_of_clock_jumps_in_the_bundles_is_counted_every_time_and_logged_at_most_once_a_second(context, capfd,
                                                                                                     kind):
    from robot_nodes.robot_process import make_nodes
    from sim_bridge.world import World
    args = argparse.Namespace(id=1, learner=None, role="leader" if kind == "troupe" else None, behaviour=None, seed=0,
                              size=2, checkpoint="", config="", force_fresh=False, compose="",
                              join_on_announcement=False)
    nodes = make_nodes(args, context=context, parameter_overrides=[Parameter("use_sim_time", value=True)])
    behaviour = nodes[0]
    for name in ("grip", "tx", "events"):
        if hasattr(behaviour, name):
            setattr(behaviour, name, Sent())
    try:
        bundle = World(n_robots=1, seed=1).step().sensors[1]
        capfd.readouterr()
        t0 = time.monotonic()
        n = 100
        for k in range(n):  # forged: the time swings between ~10 s and ~10,000 s, a jump every bundle
            b = dict(bundle, seq=k + 1, stamp=(10.0 if k % 2 == 0 else 10_000.0) + 0.1 * k)
            behaviour.on_sensors(String(data=codec.encode("sensors", b, validate_payload=False)))
        wall = time.monotonic() - t0
        err = capfd.readouterr().err
        epochs = behaviour.epochs if kind == "forage" else behaviour.counters()["epochs"]
        assert epochs == n - 1, f"{epochs} epochs counted for {n - 1} jumps"
        logged = err.count("new epoch at")
        assert 1 <= logged <= 2 + wall, f"{logged} 'new epoch' warnings for {n - 1} jumps in {wall:.2f} s:\n{err[-2000:]}"
    finally:
        for nd in nodes:
            nd.destroy_node()
