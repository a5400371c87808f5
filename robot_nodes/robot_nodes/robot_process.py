"""One robot = one process holding its behaviour node and its learner node (``socbots robot``, ``ros2 run robot_nodes robot``).

    socbots robot --id 2 --learner A_dov          # a foraging robot learning with A_dov
    socbots robot --id 2 --learner social         # the hand-written social policy (control experiment)
    socbots robot --id 1 --role leader --size 2   # a troupe leader (Yanco & Stein)
    socbots robot --id 3 --behaviour pattern      # the test-pattern driver

All nodes run with use_sim_time (the simulator owns /clock) in the namespace /robot_<id>.
"""
from __future__ import annotations

import argparse
import sys

from msgs_json.seeding import master_seed

LEARNERS = ["A_d", "A_do", "A_dov", "greedy", "social"]
DEFAULT_LEARNER = "A_dov"  # with no --learner, --role or --behaviour: a foraging robot learning with A_dov


def build_parser(prog: str = "socbots robot") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    add_arguments(p)
    return p


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--id", type=int, required=True, help="robot id (1..N), the namespace /robot_<id>")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--learner", choices=LEARNERS,
                   help=f"foraging robot with this reinforcement function or policy (the default: {DEFAULT_LEARNER})")
    g.add_argument("--role", choices=["leader", "follower"], help="troupe member (adaptive communication protocol)")
    g.add_argument("--behaviour", choices=["pattern"], help="test-pattern driver (answers sensors with a fixed cmd)")
    p.add_argument("--seed", type=master_seed, default=0, help="master seed; the robot's streams derive from it and its id")
    p.add_argument("--size", type=int, default=2, help="troupe: language size k (default 2)")
    p.add_argument("--checkpoint", default="", help="learner checkpoint file (resumed from if it exists and is this "
                   "robot's; another robot's, algorithm's or shape's is refused and kept aside)")
    p.add_argument("--force-fresh", action="store_true", help="start the learner over even if --checkpoint holds its "
                   "state (the old file is kept aside as <checkpoint>.previous)")
    p.add_argument("--config", default="", help="arena config the robot is told about at start (home region, size, "
                   "day length); use the simulator's (default: the built-in arena)")
    p.add_argument("--compose", default="", metavar="D,S",
                   help="troupe member of a compositional language: D directions x S speed bands (default: flat)")
    p.add_argument("--join-on-announcement", action="store_true", dest="join_on_announcement",
                   help="troupe follower: stay still and learn nothing until the instructor's /instructor/members "
                        "announcement lists this robot (socbots troupe --bootstrap)")


# parameter defaults of every node in a robot process; `-p` and `--params-file` override them
PROCESS_DEFAULTS = {"use_sim_time": True}


def make_nodes(args, **kw):
    if args.behaviour == "pattern":
        from robot_nodes.pattern_node import PatternNode
        return [PatternNode(args.id, **kw)]
    if args.role:
        from robot_nodes.troupe_node import make_troupe_nodes
        return make_troupe_nodes(args, **kw)
    from robot_nodes.forage_node import make_forage_nodes
    args.learner = args.learner or DEFAULT_LEARNER
    return make_forage_nodes(args, **kw)


def run(args, ros_args: list[str]) -> int:
    from msgs_json.rosutil import spin_node
    from msgs_json.arena import MAX_ROBOTS, ConfigError
    if args.id < 1 or args.id > MAX_ROBOTS:
        print(f"socbots robot: --id must be 1..{MAX_ROBOTS}: the radio header's sender field has 4 bits, and the "
              f"simulator takes at most {MAX_ROBOTS} robots", file=sys.stderr)
        return 2

    def build():
        nodes = make_nodes(args)
        what = ("test pattern" if args.behaviour else f"troupe {args.role}, k={args.size}" if args.role
                else f"forager, {args.learner}")
        (nodes[0] if isinstance(nodes, list) else nodes).get_logger().info(
            f"robot_{args.id} up ({what}); it acts on the simulator's /robot_{args.id}/sensors (Ctrl-C to stop)")
        return nodes
    # a bad parameter or --config: one line, exit 2 (as socbots sim)
    return spin_node(build, ros_args, defaults=PROCESS_DEFAULTS, prog="socbots robot", errors=(ConfigError,))


def main(argv: list[str] | None = None) -> int:
    from msgs_json.rosenv import split_ros_args
    argv, ros_args = split_ros_args(sys.argv[1:] if argv is None else argv)
    args = build_parser("robot").parse_args(argv)
    return run(args, ros_args)


if __name__ == "__main__":
    raise SystemExit(main())
