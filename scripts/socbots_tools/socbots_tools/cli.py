"""The ``socbots`` command line: one program, many subcommands.

Each subcommand lives in a module of this tools package exposing
``register(subparsers)``; that function adds its parser and sets
``func=<callable(args) -> int>``. Modules must keep heavy imports (rclpy,
pymunk, matplotlib) inside their ``func`` so that ``socbots --help`` is quick.
"""
from __future__ import annotations

import argparse
import importlib
import sys

import msgs_json.rosenv as rosenv

# module paths, in the order their subcommands are listed in --help
SUBCOMMAND_MODULES = [
    "socbots_tools.sim_cli",       # sim
    "socbots_tools.robot_cli",     # robot, instructor, troupe, run, demo
    "socbots_tools.graph_tools",   # topics, echo
    "socbots_tools.param_cli",     # param (list, get, describe, set)
    "socbots_tools.view",          # view (Foxglove)
    "socbots_tools.bench_cli",     # bench
    "socbots_tools.forage_cli",    # forage
    "socbots_tools.language_cli",  # language
    "socbots_tools.bag_cli",       # record, replay, render
    "socbots_tools.hosts",         # hosts (network namespaces as test hosts)
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="socbots",
        description="SocBots: a ROS 2 Jazzy testbed reproducing Mataric's social foraging and "
        "Yanco & Stein's adaptive communication protocol.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in SUBCOMMAND_MODULES:
        try:
            m = importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name == mod:  # not written yet
                continue
            raise
        m.register(sub)
    return parser


def _innermost(parser: argparse.ArgumentParser, args) -> argparse.ArgumentParser:
    """The parser of the deepest subcommand ``args`` chose (``socbots forage learn``'s for its options)."""
    while True:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        chosen = getattr(args, subs[0].dest, None) if subs else None
        if chosen not in (subs[0].choices if subs else {}):
            return parser
        parser = subs[0].choices[chosen]


def main(argv: list[str] | None = None) -> int:
    rosenv.ensure_local_dds()
    # `--ros-args ...` belongs to rclpy; keep it out of argparse but hand it on.
    argv, ros_args = rosenv.split_ros_args(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # said by the (sub)command's own parser, with its usage, unless it came before the command's name
        before = getattr(args, "command", None) in argv and argv.index(extra[0]) < argv.index(args.command)
        (parser if before else _innermost(parser, args)).error(f"unrecognized arguments: {' '.join(extra)}")
    args.ros_args = ros_args
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
