"""``socbots robot``, ``socbots instructor``, ``socbots run`` and ``socbots demo``."""
from __future__ import annotations

import argparse


def _ros_args(example: str) -> str:
    return (f" Anything after --ros-args goes on to every process it starts (e.g. `--ros-args -p {example}` or "
            "`--params-file FILE`).")


def register(sub: argparse._SubParsersAction) -> None:
    from robot_nodes.robot_process import add_arguments
    r = sub.add_parser("robot", help="run one robot: its behaviour and learner nodes in one process",
                       description="Run one robot process (behaviour + learner nodes) in namespace /robot_<id>. "
                       "Anything after --ros-args goes to rclpy, as with `ros2 run robot_nodes robot`.")
    add_arguments(r)
    r.set_defaults(func=lambda a: _robot(a))

    i = sub.add_parser("instructor", help="run the troupe's instructor (IR signals, judging, reinforcement)",
                       description="Run the instructor node of the adaptive communication protocol experiment. Anything after "
                       "--ros-args goes to rclpy, as with `ros2 run robot_nodes instructor`.")
    from robot_nodes.instructor_node import add_arguments
    add_arguments(i)
    i.set_defaults(func=lambda a: _instructor(a))

    from socbots_tools.troupe_graph import register_args
    tr = sub.add_parser("troupe", help="the embodied troupe (Yanco & Stein) in the node graph, to convergence",
                        description="Run the simulator, a leader, followers and the instructor as separate processes "
                        "until the troupe converges on a language; prints iterations and dialect."
                        + _ros_args("z:=0.5"))
    register_args(tr)
    tr.set_defaults(func=lambda a: __import__("socbots_tools.troupe_graph", fromlist=["run"]).run(a))

    from socbots_tools.run_cli import add_run_arguments
    run = sub.add_parser("run", help="start the simulator and N robots as separate processes, for a trial",
                         description="Start the simulator and N robot processes (one per robot), show progress, "
                         "stop them all at the end, on Ctrl-C or SIGTERM, and write a summary and a picture."
                         + _ros_args("sigma_interfere:=0.5"))
    add_run_arguments(run, minutes=5.0)
    run.set_defaults(func=lambda a: _run(a))

    demo = sub.add_parser("demo", help="the README's demo: a short learning-society trial, faster than real time",
                          description="Four learning robots (A_dov) forage in lockstep, as fast as the machine "
                          "allows, for a few simulated minutes; prints a summary and writes a picture."
                          + _ros_args("sigma_interfere:=0.5"))
    add_run_arguments(demo, minutes=3.0)
    demo.set_defaults(func=lambda a: _run(a))


def _robot(args) -> int:
    from robot_nodes.robot_process import run
    return run(args, list(getattr(args, "ros_args", []) or []))


def _instructor(args) -> int:
    from robot_nodes.instructor_node import run
    return run(args, list(getattr(args, "ros_args", []) or []))


def _run(args) -> int:
    from socbots_tools.run_cli import run_trial
    return run_trial(args)
