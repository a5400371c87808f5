"""``socbots bench sim --ros --hosts N``: the graph benchmark with the robots on separate hosts.

The simulator runs on a host of its own and the robots are spread over N more (network namespaces on a
bridge, :mod:`socbots_tools.hosts`), with the link delay, jitter and loss asked for, DDS discovery over the
subnet and UDP only (:data:`socbots_tools.hosts.HOST_DDS_ENV`). The same benchmark on one host (the default
graph: loopback discovery, shared memory) runs first in the same command, so the two figures share the
machine's load. Root only.
"""
from __future__ import annotations

import json
import os
import sys


def add_arguments(p) -> None:
    p.add_argument("--hosts", type=int, default=0, metavar="N",
                   help="with --ros: spread the robots over N hosts (network namespaces; root), the simulator on "
                        "one more, and print the one-host figure beside it")
    p.add_argument("--delay-ms", type=float, default=0.0, help="with --hosts: added delay per link end and "
                   "direction, ms (a host-to-host packet crosses two link ends)")
    p.add_argument("--jitter-ms", type=float, default=0.0, help="with --hosts: jitter, +- ms")
    p.add_argument("--loss", type=float, default=0.0, help="with --hosts: loss per link end and direction, percent")


def run_on_hosts(hosts, robots: int, seconds: float, seed: int, lockstep: bool, config: str = "",
                 on_poll=None) -> dict | None:
    """The pattern graph with its processes placed on ``hosts`` (see :meth:`Hosts.placement`)."""
    from socbots_tools.graph_bench import run_pattern_graph
    from socbots_tools.hosts import HOST_DDS_ENV
    return run_pattern_graph(robots, seconds, seed, lockstep, config, place=hosts.placement(),
                             extra_env=dict(HOST_DDS_ENV), on_poll=on_poll)


def run(args) -> int:
    from socbots_tools import hosts as H
    from socbots_tools.graph_bench import run_pattern_graph
    if args.hosts < 1:
        print("bench sim --hosts: N must be >= 1", file=sys.stderr)
        return 2
    try:
        link = H.Link(args.delay_ms, args.jitter_ms, args.loss)
    except H.HostsError as exc:
        print(f"bench sim --hosts: {exc}", file=sys.stderr)
        return 2
    why = H.impairment_unavailable() if link.impaired() else H.unavailable()
    if why:
        print(f"bench sim --hosts: {why}", file=sys.stderr)
        return 2
    one = run_pattern_graph(args.robots, args.seconds, args.seed, args.lockstep, args.config or "")
    if one is None:
        return 1
    prefix = f"sbb{os.getpid()}"
    H.down_stale("sbb")
    try:
        hosts = H.up(args.hosts + 1, prefix, link=link, seed=args.seed)
        many = run_on_hosts(hosts, args.robots, args.seconds, args.seed, args.lockstep, args.config or "")
        info = hosts.to_dict()
    except H.HostsError as exc:
        print(f"bench sim --hosts: {exc}", file=sys.stderr)
        return 2
    finally:
        H.down(prefix)
    if many is None:
        return 1
    keys = ("sim_seconds", "wall_seconds", "real_time_factor", "answered_fraction", "lockstep_timeouts",
            "watchdog_stops", "total_wall_seconds")
    res = {"robots": args.robots, "ros": True, "lockstep": bool(args.lockstep), "seed": args.seed,
           "hosts": args.hosts, "link": {"delay_ms": link.delay_ms, "jitter_ms": link.jitter_ms,
                                         "loss_pct": link.loss_pct}, "impairment": info["backend"],
           "dds": dict(H.HOST_DDS_ENV),
           "one_host": {k: one[k] for k in keys}, "multi_host": {k: many[k] for k in keys}}
    if args.json:
        print(json.dumps(res))
    else:
        mode = "lockstep" if args.lockstep else "free-running"
        print(f"ROS graph, {args.robots} pattern robots, {mode}, {args.seconds:g} s simulated; "
              f"{args.hosts} robot hosts + 1 simulator host, link {link.delay_ms:g} ms +- {link.jitter_ms:g} ms, "
              f"{link.loss_pct:g} % loss ({info['backend']})")
        print(f"{'':12} {'rtf':>7} {'answered':>9} {'timeouts':>9} {'watchdog':>9}")
        for name, r in (("one host", one), ("multi-host", many)):
            print(f"{name:12} {r['real_time_factor']:7.2f} {r['answered_fraction']:9.3f} {r['lockstep_timeouts']:9d} "
                  f"{r['watchdog_stops']:9d}")
    return 0
