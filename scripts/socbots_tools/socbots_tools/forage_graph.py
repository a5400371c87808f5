"""``socbots forage learn --ros``: the learning experiment over the whole node graph.

Each trial is a whole graph (the simulator and four robot processes, lockstep, as fast as the
machine allows), run one after another. Per trial the learners' states, as the robots published
them, give the same measures as a headless trial (``forage_run.group_learning``): whether the
team converged, the policy fraction over time, and when each rule was learned.

A trial that fails (its graph did not run to the end, or its learners' states are unusable: a robot without a
state, one missing what the measures need, see ``monitor.learner_state_problem``) is reported on stderr with its
reason and its logs, listed under ``failed_trials`` in the result, and left out of the measures; the other trials
still run (unless the command was interrupted). The command then exits 1, after writing
``learn_ros_<function>.json`` for every function with a trial that succeeded.
"""
from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path


def run(args) -> int:
    if getattr(args, "hosts", 0):  # robots on separate hosts: this process joins the simulator's host
        from socbots_tools import hosts as H
        try:
            link = H.Link(args.delay_ms, args.jitter_ms, args.loss)
            with H.session(args.hosts + 1, link, stem="sbf", seed=args.seed) as hosts:
                return _run(args, hosts.prefix)
        except H.HostsError as exc:
            print(f"forage learn --ros --hosts: {exc}", file=sys.stderr)
            return 2
    return _run(args, "")


def _run(args, hosts: str) -> int:
    from socbots_tools.forage_results import emit_learn, learn_result
    from socbots_tools.forage_run import group_learning
    from socbots_tools.run_cli import graph_trial
    from socbots_tools.trial import GraphOptions, TrialConfig

    if getattr(args, "set", None) or getattr(args, "config", None) or getattr(args, "pucks", None):
        print("forage learn --ros: --set, --config and --pucks are headless-only; give a robot's parameters with "
              "`socbots robot ... --ros-args -p name:=value` instead", file=sys.stderr)
        return 2
    fns = ["A_d", "A_do", "A_dov"] if args.reinforcement == "all" else [args.reinforcement]
    # per-trial folders (logs, checkpoints, arena.png, summaries): under --out (forage_cli sets ros_trials to
    # <out>/ros_trials), else a new folder under runs/, whose pid keeps two commands started in one second apart
    out_dir = Path(trials_dir(args))
    results = {}
    w0 = time.perf_counter()
    failed_any = interrupted = False
    for fn in fns:
        if interrupted:
            break
        trials, graph_counts, failed = [], [], []
        for i in range(args.trials):
            seed = args.seed + i
            trial_dir = out_dir / f"{fn}_seed{seed}"
            if trial_dir.exists():  # an earlier run's: its learners' checkpoints would be resumed from
                shutil.rmtree(trial_dir)
            cfg = TrialConfig(mode=fn, seed=seed, minutes=args.minutes, n_robots=4,
                              graph=GraphOptions(command="forage-learn", output=str(trial_dir),
                                                 quiet=args.quiet, ros_args=tuple(getattr(args, "ros_args", None) or ()),
                                                 hosts=hosts))
            summ, _ = graph_trial(cfg, quiet=args.quiet)
            why = (f"its graph did not run to the end ({summ['state']})" if not summ["ok"]
                   else unusable_states(summ.get("learner_states") or {}, cfg.n_robots))
            trial = None
            if why is None:
                try:
                    trial = _trial(fn, seed, args, summ, group_learning)
                except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
                    why = f"its learners' states are unusable ({type(exc).__name__}: {exc})"
            if trial is None:
                failed_any = True
                failed.append({"seed": seed, "reason": why, "output": summ.get("output")})
                print(f"forage learn --ros: trial {fn} seed {seed} failed: {why}; left out of the measures; logs "
                      f"in {summ.get('output')}/logs", file=sys.stderr)
                if summ.get("state") == "interrupted":  # Ctrl-C / SIGTERM: no further trial
                    interrupted = True
                    break
                continue
            trials.append(trial)
            graph_counts.append(_graph_counts(summ, seed))
            if not args.quiet:
                print(f"{fn} seed {seed}: converged {trial['converged']}, policy fraction "
                      f"{trial['policy_fraction']:.2f}, {trial['wall_s']:.0f} s wall", file=sys.stderr)
        if not trials:
            print(f"forage learn --ros: no trial of {fn} succeeded ({len(failed)} failed); no learn_ros_{fn}.json",
                  file=sys.stderr)
            continue
        res = learn_result(fn, trials, args, ros=True)
        res["graph"] = {"hosts": args.hosts if hosts else 0, "link": _link(args) if hosts else None,
                        "trials": graph_counts}
        if failed:
            res["failed_trials"] = failed
        results[fn] = res
        if args.out:
            Path(args.out).mkdir(parents=True, exist_ok=True)
            (Path(args.out) / f"learn_ros_{fn}.json").write_text(json.dumps(res, indent=1))
    done = [fn for fn in fns if fn in results]
    rc = emit_learn(results, done, args.json, round(time.perf_counter() - w0, 1), ros=True) if done else 1
    return 1 if failed_any else rc


def unusable_states(states: dict, n_robots: int) -> str | None:
    """Why a trial's learner states (``robot_<id>`` -> state) cannot give its measures, or None."""
    from learner_nodes.social import ALGORITHM
    from socbots_tools.monitor import learner_state_problem
    problems = []
    for rid in range(1, n_robots + 1):
        st = states.get(f"robot_{rid}")
        why = "no learner state" if st is None else learner_state_problem(st, rid, ALGORITHM)
        if why:
            problems.append(f"robot_{rid}: {why}")
    extra = sorted(set(states) - {f"robot_{rid}" for rid in range(1, n_robots + 1)})
    if extra:
        problems.append(f"states of robots not in the trial: {', '.join(extra)}")
    return f"its learners' states are unusable ({'; '.join(problems)})" if problems else None


def _trial(fn: str, seed: int, args, summ: dict, group_learning) -> dict:
    """One trial's measures from its summary (raises on states that lack what they need)."""
    from msgs_json.topics import robot_order
    # in robot order, not the order their results came in: the same run gives the same sums and the same JSON
    states = {rid: summ["learner_states"][rid] for rid in sorted(summ["learner_states"], key=robot_order)}
    learned = {rid: st["learned"] for rid, st in states.items()}
    fractions = {rid: st["detail"]["policy_fraction"] for rid, st in states.items()}
    curve = learning_curve(states, summ["sim_seconds"], args.record_every)
    return {"mode": fn, "seed": seed, "minutes": args.minutes, "sim_s": summ["sim_seconds"],
            "wall_s": summ["wall_seconds"], "real_time_factor": summ["real_time_factor"],
            "pucks_home": summ["pucks_at_home"], "n_pucks": summ["pucks"],
            "curve": curve,
            "robots": {rid: {"learned": learned[rid], "policy_fraction": fractions[rid],
                             "matrix": states[rid]["matrix"]} for rid in states},
            **group_learning(learned, fractions)}


def trials_dir(args) -> str:
    """Where each graph trial's folder goes: ``args.ros_trials`` (``forage learn --ros --out DIR``:
    DIR/ros_trials), else ``runs/forage-ros-<time>-<pid>``."""
    return getattr(args, "ros_trials", None) or os.path.join(
        "runs", f"forage-ros-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}")


def learning_curve(states: dict, sim_s: float, every: float) -> dict:
    """A graph trial's learning curve from its learners' final states: each robot's policy fraction at 0, every,
    2 every, ... up to ``sim_s``, as a headless trial samples it while it runs. Computed from the stretches in
    which each rule was correct (``correct_since``, ``correct_intervals``), so the same run gives the same curve
    however the monitor's samples fell."""
    from learner_nodes.social import policy_fraction_at
    ts = [round(k * every, 3) for k in range(int(sim_s / every + 1e-9) + 1)]
    per = {}
    for rid, st in sorted(states.items()):
        det = st["detail"]
        per[rid] = [policy_fraction_at(det["correct_since"], det.get("correct_intervals") or {},
                                       det["params"]["stability_window_s"], t) for t in ts]
    return {"t": ts, "policy_fraction": [sum(v[i] for v in per.values()) / len(per) if per else 0.0
                                         for i in range(len(ts))],
            "policy_fraction_robot": per}


def _link(args) -> dict:
    return {"delay_ms": args.delay_ms, "jitter_ms": args.jitter_ms, "loss_pct": args.loss}


def _graph_counts(summ: dict, seed: int) -> dict:
    """What the simulator counted of the graph in one trial: lockstep timeouts, watchdog stops, answered ticks."""
    f = Path(summ["output"]) / "sim_summary.json"
    s = json.loads(f.read_text()) if f.exists() else {"counts": {}, "ticks": 0}
    counts = s["counts"].values()
    return {"seed": seed, "output": summ["output"], "ticks": s["ticks"], "real_time_factor": s.get("real_time_factor"),
            "lockstep_timeouts": sum(c.get("lockstep_timeouts", 0) for c in counts),
            "watchdog_stops": sum(c.get("watchdog_stops", 0) for c in counts),
            "answered_fraction": round(sum(c.get("cmd_vel_received", 0) for c in counts)
                                       / max(1, s["ticks"] * max(1, len(s["counts"]))), 4)}
