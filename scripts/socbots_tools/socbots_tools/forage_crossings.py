"""``socbots forage crossings``: where does a yield let the other robot pass? (The physical premise, two robots.)

The paper's yield rule rests on a physical claim: two robots that both go on inside ``sigma_interfere`` lose
progress to interference, and one that stops and waits lets the other pass, so that a yield "benefits the group as
a whole". ``forage encounters`` measures it in the foraging arena, where most meetings are glancing. This command
measures it in its simplest form, free of the foraging: two robots, alone in the arena with the foraging
controller (the basis behaviours, the social conditions and the radio as in a trial; no pucks), each driving to a
goal ``2 x --leg`` metres away along a straight path. The paths cross at the arena's centre at an angle (180:
head-on), robot 2's path shifted sideways by an offset (positive: towards robot 1's start, so that robot 1 reaches
the crossing point first, by ``offset x tan(angle / 2)``; negative: robot 2 does; head-on, a shift sideways only).
For each (angle, offset) and seed, four pairings of fixed rules run from the same start, and each robot alone on
its path (the other parked in a corner):

* ``both_go_on``: both robots go on under every condition (proceed; the base dispersion is suppressed);
* ``one_yields``: robot 1 yields too near a moving agent (stop and wait, the paper's yield), robot 2 goes on;
* ``both_yield``: both yield too near a moving agent;
* ``base``: no social rule at all (the base controller's dispersion, as in greedy foraging).

Each run ends when both robots have reached their goals (each controller's own judgement, within ``goto_radius_m``)
or at ``--limit`` seconds (a robot that never arrives counts the limit: jammed). An arrived robot is moved at once
to a corner, off the other's path, and forgotten by the other; the puck detector is off (no pucks are in play),
and it is always day. A run's measure is the pair's total travel time, its excess over the two robots' times
alone on their paths (their delay), and their collisions. Per cell the yield margin is ``both_go_on`` minus
``one_yields``, paired by seed: positive where a yield saves the pair time, negative where it costs. The premise
holds in a cell where the margin is at least two standard errors above zero.

Every world and controller option applies as in the other commands (``--preset``, ``--set forage.*``,
``--set config.*``, ``--config``); learner values are refused (no learner runs), and so are puck values
(``--pucks``, ``config.pucks``: the pucks are lined up out of the way; a ``--config`` file's puck section draws a
note that it is not used). Runs are seeded from the master seed (:mod:`msgs_json.seeding`): the same command gives
the same JSON.
"""
from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from learner_nodes.social import CONDITIONS, FixedPolicy

#: every condition -> proceed: the robot goes on with its current behaviour
GO_ON = {c: "proceed" for c in CONDITIONS}
#: going on, except too near a moving agent: yield (stop and wait)
YIELD = dict(GO_ON, too_near_moving="yield")
PAIRINGS: dict[str, tuple[dict, dict]] = {
    "both_go_on": (GO_ON, GO_ON),
    "one_yields": (YIELD, GO_ON),
    "both_yield": (YIELD, YIELD),
    "base": ({}, {}),
}
DEFAULT_ANGLES = (180.0, 150.0, 120.0, 90.0, 60.0, 30.0)
DEFAULT_OFFSETS = (-0.4, -0.2, 0.0, 0.2, 0.4)
FORMAT = 3  # 3: arrival is the controller's own, a parked robot is forgotten, always day; 2: arrived robots park
#            off the paths, the puck detector is off (1 froze robots in approaches)


def path_ends(arena: tuple[float, float], angle_deg: float, offset_m: float, leg_m: float):
    """(start, goal, heading) of robot 1 and of robot 2. Robot 1 drives along +x through the arena's centre; robot
    2 crosses its path from above (away from the home corner) at ``angle_deg`` to it (180: head-on), through the
    centre shifted ``offset_m`` towards robot 1's start, so that with a positive offset robot 1 reaches the
    crossing point first (it is ``offset / sin(angle)`` nearer to it, robot 2 ``offset * cot(angle)``: robot 1 leads
    by ``offset * tan(angle / 2)``). Head-on (180) the shift is sideways only and neither robot leads."""
    cx, cy = arena[0] / 2.0, arena[1] / 2.0
    th = math.radians(angle_deg)
    ux, uy = math.cos(th), -math.sin(th)         # robot 2's heading
    nx, ny = -math.sin(th), -math.cos(th)        # its normal towards robot 1's start (n . x <= 0)
    ox, oy = cx + offset_m * nx, cy + offset_m * ny
    r1 = ((cx - leg_m, cy), (cx + leg_m, cy), 0.0)
    r2 = ((ox - leg_m * ux, oy - leg_m * uy), (ox + leg_m * ux, oy + leg_m * uy), -th)
    return r1, r2


def check_geometry(cfg: dict, offsets, leg_m: float, angles) -> None:
    """ValueError unless every start and goal keeps a robot clear of the walls."""
    a = cfg["arena"]
    W, H, R = a["width"], a["height"], cfg["robot"]["radius"]
    for ang in angles:
        for off in offsets:
            for start, goal, _ in path_ends((W, H), ang, off, leg_m):
                for x, y in (start, goal):
                    if not (R + 0.05 <= x <= W - R - 0.05 and R + 0.05 <= y <= H - R - 0.05):
                        raise ValueError(f"angle {ang:g}, offset {off:g}: a path end ({x:.2f}, {y:.2f}) is too near "
                                         f"the walls of the {W:g} x {H:g} m arena; use a shorter --leg")


def job_key(job: dict) -> str:
    """The run's cache key: the job, the harness's FORMAT and the rules of its pairing."""
    rules = PAIRINGS.get(job["pairing"], GO_ON)
    return "crossing_" + hashlib.sha256(json.dumps([job, FORMAT, rules], sort_keys=True).encode()).hexdigest()[:16]


def parking(arena: tuple[float, float], radius: float) -> dict[int, tuple[float, float]]:
    """Where each robot waits out of every path: robot 1 (whose goal is on the right) in the top right corner,
    robot 2 in the bottom right one (robot 2's paths run from the top down)."""
    W, H = arena
    return {1: (W - radius - 0.05, H - radius - 0.05), 2: (W - radius - 0.05, radius + 0.05)}


def run_crossing(job: dict) -> dict:
    """One run: ``job`` has cfg (arena config), forage (ForagingParams overrides), angle, offset, leg, limit_s,
    seed and pairing (a key of PAIRINGS; "alone1"/"alone2": that robot's path with the other parked in a corner;
    "parked2": robot 1's path with robot 2 stopped at the middle of its own path, which is the crossing point on
    robot 1's path at offset 0 only, as if picking up: its controller runs and beacons, its wheels never turn).
    Returns the arrival times of the robots that drive (``limit_s`` if never; None for one that does not drive) and
    the robot-robot collisions.

    A robot has arrived when its own controller says so (its goto ends in the local search around the goal, as a
    stored location's trip does), and is then moved at once to its parking corner, off the other robot's path; the
    other robot forgets it (a parked robot sends nothing more, and what it sent is dropped). The pucks are lined up
    along the left wall, out of every path, and the robots' puck detector is off (there is nothing to pick up;
    another robot's fingers would otherwise read as a puck and start an approach that the harness cuts short). It
    is always day (no trip home at dusk)."""
    from msgs_json.seeding import robot_seed_sequences, world_seed
    from robot_nodes.foraging import ForagingController, ForagingParams
    from sim_bridge.world import World
    cfg = json.loads(json.dumps(job["cfg"]))
    cfg.setdefault("day_night", {})["night_length"] = 0.0
    world = World(config=cfg, n_robots=2, seed=world_seed(job["seed"]))
    W, H = cfg["arena"]["width"], cfg["arena"]["height"]
    R = cfg["robot"]["radius"]
    for pid in range(world.n_pucks):
        world.place_puck(pid, 0.05 + 0.07 * (pid // 40), H - 0.05 - 0.07 * (pid % 40))
    ends = dict(zip((1, 2), path_ends((W, H), job["angle"], job["offset"], job["leg"])))
    park = parking((W, H), R)
    pairing = job["pairing"]
    alone = {"alone1": 1, "alone2": 2}.get(pairing)
    blocker = 2 if pairing == "parked2" else None
    pols = (GO_ON, GO_ON) if alone or blocker else PAIRINGS[pairing]
    for rid, (start, goal, th) in ends.items():
        if alone and rid != alone:
            world.place_robot(rid, *park[rid], 0.0)
        elif rid == blocker:
            world.place_robot(rid, (start[0] + goal[0]) / 2, (start[1] + goal[1]) / 2, th)
        else:
            world.place_robot(rid, *start, th)
    fp = ForagingParams.from_arena_config(cfg, **job["forage"])
    movers = [alone] if alone else [1] if blocker else [1, 2]
    ctrl = {rid: ForagingController(rid, fp, np.random.default_rng(robot_seed_sequences(job["seed"], rid)[0]),
                                    FixedPolicy(pols[rid - 1]))
            for rid in movers + ([blocker] if blocker else [])}
    arrived = {rid: None for rid in movers}
    limit = float(job["limit_s"])
    tick = world.step()
    while tick.time < limit and any(v is None for v in arrived.values()):
        t = tick.time
        for rid, c in ctrl.items():
            if rid == blocker:  # stopped on the path: it beacons (a stopped peer), it never drives
                act = c.step(t, tick.sensors[rid], tick.positions.get(rid), tick.radio_rx.get(rid, ()))
                world.set_cmd_vel(rid, 0.0, 0.0)
                c.v_est = 0.0  # what it commanded never reached its wheels (else its first beacon says "moving")
                if act.radio_tx is not None:
                    world.radio_send(rid, act.radio_tx)
                continue
            if arrived[rid] is not None:
                continue  # parked: out of the run
            goal = ends[rid][1]
            c.no_approach_until = math.inf  # no pucks: never an approach
            if c.state != "goto" or c.goto_target != goal:  # drive to the goal (never a search or a trip home)
                c.state, c.goto_target, c.t_state = "goto", goal, t
            rx = [(snd, pkt) for snd, pkt in tick.radio_rx.get(rid, ()) if snd not in arrived or arrived[snd] is None]
            act = c.step(t, tick.sensors[rid], tick.positions.get(rid), rx)
            if c.local_search is not None and c.local_search[:2] == goal:  # the controller reached its goal
                arrived[rid] = t
                world.set_cmd_vel(rid, 0.0, 0.0)
                world.place_robot(rid, *park[rid], 0.0)
                for other in ctrl.values():  # a parked robot is gone: nobody keeps it as a peer
                    other.peers.pop(rid, None)
                    other.peer_class.pop(rid, None)
                continue
            world.set_cmd_vel(rid, act.v, act.w)
            if act.radio_tx is not None:
                world.radio_send(rid, act.radio_tx)
        tick = world.step()
    times = {rid: (arrived[rid] if arrived[rid] is not None else limit) for rid in movers}
    return {"format": FORMAT, "arrive_s": [times.get(1), times.get(2)],
            "jammed": sum(arrived[r] is None for r in movers),
            "collisions": int(world.stats[1]["robot_collisions"]) if not alone else 0}


def jobs(cfg: dict, forage: dict, angles, offsets, seeds, leg_m: float, limit_s: float) -> list[dict]:
    out = []
    for ang in angles:
        for off in offsets:
            for s in seeds:
                for pairing in (*PAIRINGS, "alone1", "alone2"):
                    out.append({"cfg": cfg, "forage": forage, "angle": float(ang), "offset": float(off),
                                "leg": float(leg_m), "limit_s": float(limit_s), "seed": int(s), "pairing": pairing})
    return out


def _mean_se(x) -> tuple[float, float | None]:
    x = np.asarray(x, float)
    return float(x.mean()), (float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else None)


def summarize(job_list: list[dict], results: list[dict]) -> dict:
    """Per (angle, offset): each pairing's pair time, delay over the robots alone, collisions and jammed runs; the
    yield margin (both_go_on minus one_yields, paired by seed) with its standard error."""
    runs: dict[tuple, dict] = {}
    for j, r in zip(job_list, results):
        if r.get("format") != FORMAT:
            raise ValueError("a cached crossing run has another format: delete the cache and run again")
        runs.setdefault((j["angle"], j["offset"]), {}).setdefault(j["pairing"], {})[j["seed"]] = r
    cells = []
    for (ang, off), by in sorted(runs.items(), key=lambda kv: (-kv[0][0], kv[0][1])):
        seeds = sorted(by["both_go_on"])
        free = {s: by["alone1"][s]["arrive_s"][0] + by["alone2"][s]["arrive_s"][1] for s in seeds}
        cell = {"angle": ang, "offset": off, "seeds": len(seeds), "alone_s": _mean_se(list(free.values()))[0],
                "alone_jammed_runs": int(sum(by[a][s]["jammed"] > 0 for a in ("alone1", "alone2") for s in seeds)),
                "pairings": {}}
        for p in PAIRINGS:
            tot = [sum(by[p][s]["arrive_s"]) for s in seeds]
            m, se = _mean_se(tot)
            cell["pairings"][p] = {"pair_s": m, "pair_se": se,
                                   "delay_s": float(np.mean([tot[i] - free[s] for i, s in enumerate(seeds)])),
                                   "collisions": float(np.mean([by[p][s]["collisions"] for s in seeds])),
                                   "jammed_runs": int(sum(by[p][s]["jammed"] > 0 for s in seeds))}
        diff = [sum(by["both_go_on"][s]["arrive_s"]) - sum(by["one_yields"][s]["arrive_s"]) for s in seeds]
        m, se = _mean_se(diff)
        cell["yield_margin_s"], cell["yield_margin_se"] = m, se
        cell["verdict"] = ("pays" if se is not None and m >= 2 * se and m > 0
                           else "costs" if se is not None and m <= -2 * se and m < 0 else "tie")
        cells.append(cell)
    margins = [c["yield_margin_s"] for c in cells]
    return {"cells": cells,
            "summary": {"cells": len(cells),
                        "yield_pays_in": sum(c["verdict"] == "pays" for c in cells),
                        "yield_costs_in": sum(c["verdict"] == "costs" for c in cells),
                        "mean_yield_margin_s": float(np.mean(margins)) if margins else None,
                        "mean_delay_s": {p: float(np.mean([c["pairings"][p]["delay_s"] for c in cells]))
                                         for p in PAIRINGS} if cells else {}}}


def _run(js: list[dict], workers: int, progress: bool, cache_dir: str | None, executor) -> list[dict]:
    """Every job's result through ``executor`` (default: ``workers`` local processes), kept in ``cache_dir``."""
    from socbots_tools.executor import LocalExecutor, run_jobs
    return run_jobs(run_crossing, js, [job_key(j) for j in js], executor or LocalExecutor(workers, method="fork"),
                    cache_dir=cache_dir, progress=progress, desc="crossings", unit="run")


def run_crossings(cfg: dict, forage: dict, angles=DEFAULT_ANGLES, offsets=DEFAULT_OFFSETS, seeds=(0, 1, 2),
                  leg_m: float = 1.2, limit_s: float = 60.0, workers: int = 2, progress: bool = True,
                  cache_dir: str | None = None, executor=None) -> dict:
    check_geometry(cfg, offsets, leg_m, angles)
    js = jobs(cfg, forage, angles, offsets, seeds, leg_m, limit_s)
    out = summarize(js, _run(js, workers, progress, cache_dir, executor))
    out.update(angles=[float(a) for a in angles], offsets=[float(o) for o in offsets], seeds=list(seeds),
               leg_m=leg_m, limit_s=limit_s)
    return out


def format_table(out: dict) -> str:
    """One Markdown row per (angle, offset): each pairing's delay over the robots alone (s), and the yield margin."""
    lines = ["| angle | offset m | alone s | " + " | ".join(f"{p} delay s" for p in PAIRINGS)
             + " | yield margin s | verdict |",
             "|---|---|---|" + "---|" * len(PAIRINGS) + "---|---|"]
    for c in out["cells"]:
        cols = []
        for p in PAIRINGS:
            x = c["pairings"][p]
            cols.append(f"{x['delay_s']:+.1f}" + (f" ({x['jammed_runs']} jammed)" if x["jammed_runs"] else ""))
        se = c["yield_margin_se"]
        alone = f"{c['alone_s']:.1f}" + (f" ({c['alone_jammed_runs']} cut at the limit)"
                                          if c.get("alone_jammed_runs") else "")
        lines.append(f"| {c['angle']:g} | {c['offset']:+.2f} | {alone} | " + " | ".join(cols)
                     + f" | {c['yield_margin_s']:+.1f}" + (f" ±{se:.1f}" if se is not None else "")
                     + f" | {c['verdict']} |")
    return "\n".join(lines)


def plot(out: dict, path: str) -> None:
    """Heat maps over angle x offset: the yield margin, and the delay of both going on."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    angles, offsets = out["angles"], out["offsets"]
    cell = {(c["angle"], c["offset"]): c for c in out["cells"]}
    margin = np.array([[cell[(a, o)]["yield_margin_s"] for o in offsets] for a in angles])
    delay = np.array([[cell[(a, o)]["pairings"]["both_go_on"]["delay_s"] for o in offsets] for a in angles])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    lim = max(1.0, float(np.abs(margin).max()))
    for ax, data, title, cmap, vmin, vmax in (
            (axes[0], margin, "yield margin, s (both go on minus robot 1 yields)", "RdBu", -lim, lim),
            (axes[1], delay, "delay when both go on, s (over each robot alone)", "Oranges", 0.0, max(1.0, delay.max()))):
        im = ax.imshow(data, cmap=cmap, vmin=vmin, vmax=vmax, aspect="auto")
        ax.set_xticks(range(len(offsets)), [f"{o:+.2f}" for o in offsets])
        ax.set_yticks(range(len(angles)), [f"{a:g}" for a in angles])
        ax.set_xlabel("offset of robot 2's path, m (+: robot 1 reaches the crossing first; 180: sideways only)")
        ax.set_ylabel("crossing angle, degrees (180: head-on)")
        ax.set_title(title, fontsize=10)
        for i in range(len(angles)):
            for k in range(len(offsets)):
                txt = f"{data[i, k]:+.1f}"
                if data is margin:
                    txt += {"pays": "\n*", "costs": "\n-"}.get(cell[(angles[i], offsets[k])]["verdict"], "")
                if data is margin:  # diverging: dark at both ends
                    dark = abs(data[i, k] - (vmin + vmax) / 2) > 0.35 * (vmax - vmin)
                else:  # sequential: dark at the top
                    dark = data[i, k] > vmin + 0.6 * (vmax - vmin)
                ax.text(k, i, txt, ha="center", va="center", fontsize=8, color="white" if dark else "black")
        fig.colorbar(im, ax=ax, shrink=0.85)
    s = out["summary"]
    fig.suptitle(f"two-robot crossings, {len(out['seeds'])} seeds per cell: a yield pays (* : >= 2 SE) in "
                 f"{s['yield_pays_in']} of {s['cells']} cells, costs (-) in {s['yield_costs_in']}", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def sweep(variants: list[tuple[dict, dict, dict, str | None]], seeds=(0, 1, 2), angles=DEFAULT_ANGLES,
          offsets=DEFAULT_OFFSETS, leg_m: float = 1.2, limit_s: float = 60.0, workers: int = 2,
          progress: bool = True, cache_dir: str | None = None, executor=None) -> dict:
    """``forage sweep --measure crossings``: the crossing grid for every variant of a sweep grid, one row each (the
    counts of crossings where a yield pays and costs, the mean margin and delays, and each crossing's margin).

    ``variants``: (variant, its ForagingParams overrides, its arena config overrides, why the parameters refuse it or
    None), as :mod:`socbots_tools.forage_sweep` reads a grid. Learner values change nothing here, so variants that
    differ only in them run the same jobs (each job runs once)."""
    from msgs_json.arena import load_config
    from socbots_tools.forage_run import build_config
    from socbots_tools.trial import TrialConfig
    per_variant, invalid, all_jobs = {}, {}, []
    for v, forage, cfg, why in variants:
        if why is None:
            try:
                arena = load_config(build_config(TrialConfig(mode="greedy", seed=0, config_overrides=cfg)))
                check_geometry(arena, offsets, leg_m, angles)
            except (OSError, ValueError) as exc:
                why = str(exc)
        if why is not None:  # reported, not run
            invalid[v["name"]] = why
            continue
        js = jobs(arena, forage, angles, offsets, seeds, leg_m, limit_s)
        per_variant[v["name"]] = (v, js)
        all_jobs += js
    res = _run(all_jobs, workers, progress, cache_dir, executor)
    by_key = {job_key(j): r for j, r in zip(all_jobs, res)}
    rows = []
    for name, (v, js) in per_variant.items():
        s = summarize(js, [by_key[job_key(j)] for j in js])
        rows.append({"variant": name, "set": v.get("set", {}), "preset": v.get("preset", "default"),
                     **s["summary"],
                     "margins": [{k: c[k] for k in ("angle", "offset", "yield_margin_s", "yield_margin_se", "verdict")}
                                 for c in s["cells"]]})
    return {"measure": "crossings", "seeds": list(seeds), "angles": [float(a) for a in angles],
            "offsets": [float(o) for o in offsets], "leg_m": leg_m, "limit_s": limit_s, "rows": rows,
            "invalid": invalid}


def format_sweep_table(out: dict) -> str:
    lines = ["| variant | crossings where a yield pays / costs (2 SE) | mean yield margin s | mean delay s: both go on, "
             "one yields, both yield, no rule |", "|---|---|---|---|"]
    for r in out["rows"]:
        d = r["mean_delay_s"]
        lines.append(f"| {r['variant']} | {r['yield_pays_in']} / {r['yield_costs_in']} of {r['cells']} | "
                     f"{r['mean_yield_margin_s']:+.1f} | " + ", ".join(f"{d[p]:.1f}" for p in PAIRINGS) + " |")
    return "\n".join(lines)
