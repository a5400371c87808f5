"""A user who starts the simulator and the robots by hand, one terminal each, sees that each is up."""
from __future__ import annotations

import signal

from graph import SOCBOTS, wait_until


def test_a_robot_says_it_is_up_and_the_simulator_says_whom_it_waits_for_and_when_it_starts(procs):
    sim = procs.start([SOCBOTS, "sim", "--robots", "1", "--ros-args", "-p", "startup_timeout_s:=60.0"], name="sim")
    wait_until(lambda: "waiting up to 60 s for robots [1]" in sim.output() or not sim.alive(), 30,
               f"the simulator's line naming the robots it waits for\n{sim.describe()}")
    robot = procs.start([SOCBOTS, "robot", "--id", "1"], name="robot_1")
    wait_until(lambda: "robot_1 up (forager, A_dov)" in robot.output() or not robot.alive(), 30,
               f"the robot's line saying it is up\n{robot.describe()}")
    wait_until(lambda: "every robot is up: starting" in sim.output() or not sim.alive(), 30,
               f"the simulator's line saying it starts\n{sim.describe()}")
    sim.kill(signal.SIGINT)
    sim.wait(20)
    out = sim.output()
    assert "stopped at t=" in out, f"the simulator did not say where it stopped\n{sim.describe()}"
    assert "Failed to publish log message to rosout" not in out, f"the simulator's stop logged an rcl error\n{out}"
