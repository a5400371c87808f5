"""``socbots run`` / ``socbots demo``: a whole graph for one trial, watched from this process.

The simulator and each robot run as separate processes (see :mod:`socbots_tools.launcher`);
this process holds a monitor node that follows /clock (the progress bar), /sim/world and
every robot's learner/state, then writes ``summary.json`` and ``arena.png`` to the output folder.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from robot_nodes.robot_process import LEARNERS
from socbots_tools.argtypes import POSITIVE
from socbots_tools.trial import GraphOptions, TrialConfig


def add_run_arguments(p, minutes: float) -> None:
    from socbots_tools.launcher import add_graph_options
    p.add_argument("--robots", type=int, default=4, help="number of robots (default 4)")
    p.add_argument("--learner", choices=LEARNERS, default="A_dov", help="reinforcement function or policy (default A_dov)")
    p.add_argument("--minutes", type=POSITIVE, default=minutes,
                   help=f"simulated minutes, > 0 (default {minutes:g})")
    add_graph_options(p, "default: 20 x simulated time + 120", 0.0)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--view", nargs="?", const=8765, type=int, default=None, metavar="PORT",
                   help="also run `socbots view`: a Foxglove WebSocket server on 127.0.0.1:PORT (default 8765)")


def graph_trial(cfg: TrialConfig, quiet: bool = False) -> tuple[dict, object]:
    """Run one whole-graph trial (``cfg.graph`` holds the graph's options); return (summary, graph).

    The summary holds the learners' final states (``learner_states``); a learning curve is computed from them
    (``forage_graph.learning_curve``), not sampled while the graph runs.
    """
    from socbots_tools.launcher import (Graph, Interrupts, advance_to, graph_progress, sim_argv, socbots_argv,
                                        startup_subscribers, wait_graph)
    from msgs_json.seeding import world_seed

    g = cfg.graph or GraphOptions()
    if g.record and Path(g.record).exists():  # before anything starts (the recorder would refuse it after)
        raise SystemExit(f"socbots {g.command}: --record {g.record} already exists: a recording needs a new folder")
    duration = float(cfg.minutes) * 60.0
    out = Path(g.output or f"runs/{g.command}-{time.strftime('%Y%m%d-%H%M%S')}")
    summary_file = out / "sim_summary.json"
    graph = Graph(out / "logs", ros_args=list(g.ros_args))
    place, host_env = _placement(g.hosts)
    # the world gets the same derived seed as in a headless trial with this master seed
    # the simulator starts once this process's monitor listens too (it follows /sim/world)
    sim = graph.add("sim", place("sim", sim_argv(cfg.n_robots, world_seed(cfg.seed), g.rtf, g.lockstep, duration,
                                                 summary_file, prog=f"socbots {g.command}",
                                                 extra_params=startup_subscribers("/sim/world", *g.wait_for_subscriber))))
    out.mkdir(parents=True, exist_ok=True)  # (after sim_argv, which refuses a robot count the graph cannot run)
    for rid in range(1, cfg.n_robots + 1):
        argv = socbots_argv("robot", "--id", str(rid), "--learner", cfg.mode, "--seed", str(cfg.seed),
                            "--checkpoint", str(out / f"learner_{rid}.json"))
        graph.add(f"robot_{rid}", place(f"robot_{rid}", argv))
    if g.record:
        graph.add("record", socbots_argv("record", "--all", "--output", g.record))
    if g.view:
        graph.add("view", socbots_argv("view", "--port", str(g.view)))
        if not quiet:
            print(f"socbots {g.command}: live view for Foxglove on ws://127.0.0.1:{g.view}", file=sys.stderr)
    if not quiet:
        print(f"socbots {g.command}: simulator + {cfg.n_robots} robot processes ({cfg.mode}), "
              f"{cfg.minutes:g} simulated minutes, {'lockstep' if g.lockstep else 'free-running'}, "
              f"rtf {g.rtf}; logs in {out / 'logs'}", file=sys.stderr)

    from socbots_tools.monitor import Monitor, expected_algorithm
    mon = Monitor(cfg.n_robots, algorithm=expected_algorithm(cfg.mode))
    bar = None
    if not quiet and not g.quiet:
        bar = graph_progress(round(duration), "sim s", "trial")

    def poll():
        mon.spin(0.05)
        if bar is not None:
            advance_to(bar, min(round(mon.sim_time), round(duration)), f"pucks home {mon.pucks_home()}")

    timeout = g.timeout_s or (20 * duration + 120)
    wall0 = time.monotonic()
    with Interrupts() as interrupts:  # Ctrl-C and SIGTERM: stop the graph, then write the summary
        graph.start(host_env)
        try:
            state = wait_graph(graph, sim, timeout, on_poll=poll, poll_s=0.05, interrupts=interrupts)
        except KeyboardInterrupt:  # from a caller's own handler (Interrupts off the main thread)
            state = "interrupted"
        finally:
            mon.spin(0.5)  # last latched states
            # always: an interrupted run must not leave its processes behind (a second signal: at once)
            codes = graph.stop(forced=lambda: interrupts.forced)
            mon.spin(0.3)  # the learners' final states, published as they shut down
            mon.close()
            if bar is not None:
                bar.close()
    wall = time.monotonic() - wall0
    sim_summary = json.loads(summary_file.read_text()) if summary_file.exists() else {}
    if state == "done" and sim_summary.get("sim_seconds", 0.0) + 1e-3 < duration:
        state = "failed:sim"  # it exited 0 short of its duration (a SIGTERM of its own), or wrote no summary
    summary = {
        "command": g.command, "state": state, "robots": cfg.n_robots, "learner": cfg.mode, "seed": cfg.seed,
        "duration_s": duration,
        "sim_seconds": sim_summary.get("sim_seconds", mon.sim_time), "wall_seconds": round(wall, 2),
        "real_time_factor": sim_summary.get("real_time_factor"),
        "pucks_at_home": sim_summary.get("pucks_at_home", mon.pucks_home()), "pucks": mon.n_pucks(),
        "learners": mon.learner_summary(), "learner_states": mon.learner_states(),
        "rejected_learner_states": dict(mon.rejected_learner_states), "exit_codes": codes, "output": str(out),
    }
    picture = None
    if mon.world is not None:
        from socbots_tools.render import render_png
        picture = str(out / "arena.png")
        render_png(mon.world, picture)
    summary["picture"] = picture
    (out / "summary.json").write_text(json.dumps(public_summary(summary), indent=1))
    summary["ok"] = state == "done" and all(c in (0, None) for c in codes.values())
    return summary, graph


def _placement(prefix: str):
    """(place(name, argv), env) for a graph on the test hosts ``prefix`` (socbots_tools.hosts), or on this one.
    The calling process must already be on host 0 (:func:`socbots_tools.hosts.session`): its monitor follows the
    graph from the simulator's host."""
    if not prefix:
        return (lambda _name, argv: argv), None
    from socbots_tools import hosts as H
    return H.Hosts.attach(prefix).placement(), dict(H.HOST_DDS_ENV)


def public_summary(summary: dict) -> dict:
    """The summary as written and printed: without the learners' full states (kept for forage_graph)."""
    return {k: v for k, v in summary.items() if k != "learner_states"}


def config_from_args(args) -> TrialConfig:
    """``socbots run`` / ``demo``'s options as a :class:`TrialConfig`."""
    return TrialConfig(mode=args.learner, seed=args.seed, minutes=args.minutes, n_robots=args.robots,
                       graph=GraphOptions.from_args(args))


def run_trial(args) -> int:
    summary, graph = graph_trial(config_from_args(args), quiet=args.json)
    state = summary["state"]
    if args.json:
        print(json.dumps(public_summary(summary)))
    else:
        print_summary(summary)
        if state.startswith("failed"):
            name = state.split(":", 1)[1]
            child = next(c for c in graph.children if c.name == name)
            code = summary["exit_codes"].get(name)
            print(f"\nsocbots {summary['command']}: {name} {how_it_ended(code)} (exit {code}), after "
                  f"{summary['sim_seconds']:.0f} of {summary['duration_s']:.0f} simulated s; the end of its log "
                  f"({child.log_path}):\n{child.tail()}",
                  file=sys.stderr)
    return 0 if summary["ok"] else 1


def how_it_ended(code: int | None) -> str:
    """What a child that ended the run did: "failed" with an error status, else (0, or a signal it handled) it
    "stopped before the end of the run"."""
    return "failed" if code else "stopped before the end of the run"


def print_summary(s: dict) -> None:
    state = s["state"]
    if state.startswith("failed:"):
        name = state.split(":", 1)[1]
        code = s["exit_codes"].get(name)
        state = f"failed ({name} {how_it_ended(code)}, exit {code})"
    rtf = "" if s["real_time_factor"] is None else f" (the simulator's real-time factor {s['real_time_factor']})"
    print(f"\n{s['command']} {state}: {s['sim_seconds']:.0f} simulated s in {s['wall_seconds']:.0f} wall s{rtf}")
    print(f"pucks at home: {s['pucks_at_home']} of {s['pucks']}" if s.get("picture") else
          "pucks at home: unknown (no world snapshot reached this process)")
    for rid, info in sorted(s["learners"].items()):
        learned = info.get("learned") or {}
        got = [c for c, t in learned.items() if t is not None]
        print(f"  {rid}: {info.get('algorithm', '?')}: rules learned {len(got)}/{len(learned)} {got}")
    if s.get("picture"):
        print(f"picture: {s['picture']}")
    print(f"summary: {s['output']}/summary.json")
