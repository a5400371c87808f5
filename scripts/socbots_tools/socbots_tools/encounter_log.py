"""The judge's record of the peer encounters of one headless trial (``forage encounters``). No ROS.

Fed by :class:`~socbots_tools.forage_run.TrialRecorder` when a trial's ``encounters_s`` is above zero; reads ground
truth and the controllers' counters, which the robots never see. :mod:`socbots_tools.forage_encounters` pools and
reports it.
"""
from __future__ import annotations

import math

import numpy as np

from learner_nodes.social import CONDITIONS

#: the peer's own choice about me counts as its answer to this onset if its episode began this close to it, s
PAIR_S = 1.0
#: "on a collision course": the centres would come within two robot radii within this long, s
COURSE_S = 5.0
#: who leads (:func:`lead`): a robot below this speed is not going anywhere, m/s (the controllers' moving flag)
LEAD_MOVING = 0.04
#: ... the two reach the crossing point of their paths within this of each other: neither leads, s
LEAD_TIE_S = 0.5
#: ... paths within this of parallel: head-on (opposite) or one behind the other (same way), degrees
LEAD_PARALLEL_DEG = 20.0
LEADS = ("peer", "me", "neither")
PEER_CONDITIONS = tuple(c for c in CONDITIONS if c.startswith(("near_", "too_near_")))
#: one record per onset: its key ("condition|my choice|the peer's|on a collision course|who leads"), its cluster, my
#: and the peer's net progress events, my collisions and both robots' interference seconds in the window
FIELDS = ("key", "cluster", "me", "peer", "collisions", "interference_me", "interference_peer")
#: the trial result's record layout; a trial cached with another one is refused by the summary
FORMAT = 4  # 3: who leads, in the key; 4: one behind the other judged along their common heading


def _net(ctrl) -> int:
    return ctrl.stats["direct_plus"] - ctrl.stats["direct_minus"]


def _interference(ctrl) -> float:
    return float(sum(ctrl.stats["interference_s"].values()))


def collision_course(a: dict, b: dict, within_m: float, horizon_s: float = COURSE_S) -> bool:
    """Whether two bodies (ground truth dicts with x, y, theta, v) closing at their present velocities come within
    ``within_m`` (centre distance) in the next ``horizon_s``."""
    va = np.array([a["v"] * math.cos(a["theta"]), a["v"] * math.sin(a["theta"])])
    vb = np.array([b["v"] * math.cos(b["theta"]), b["v"] * math.sin(b["theta"])])
    dp = np.array([b["x"] - a["x"], b["y"] - a["y"]])
    dv = vb - va
    vv = float(dv @ dv)
    if vv < 1e-12 or float(dp @ dv) >= 0.0:  # not closing
        return False
    tc = min(horizon_s, -float(dp @ dv) / vv)
    return bool(np.linalg.norm(dp + dv * tc) < within_m)


def lead(a: dict, b: dict, moving: float = LEAD_MOVING, tie_s: float = LEAD_TIE_S,
         parallel_deg: float = LEAD_PARALLEL_DEG) -> str:
    """Which of two robots (ground truth dicts with x, y, theta, v; ``a`` is "me", ``b`` the peer) is ahead where their
    straight paths cross, as in ``forage crossings`` (the robot that reaches the crossing point first): "peer" when
    ``b`` gets there at least ``tie_s`` before ``a`` or has already passed it while ``a`` has not, "me" the other way
    round. On paths within ``parallel_deg`` of parallel, the one in front (by at least ``tie_s`` of travel) when both
    go the same way, and "neither" head-on. Also "neither" when either robot is slower than ``moving``, both are
    past the point, or they reach it within ``tie_s`` of each other. The direction of travel counts (a robot backing
    up goes the other way)."""
    if abs(a["v"]) < moving or abs(b["v"]) < moving:
        return "neither"
    ua = np.array([math.cos(a["theta"]), math.sin(a["theta"])]) * math.copysign(1.0, a["v"])
    ub = np.array([math.cos(b["theta"]), math.sin(b["theta"])]) * math.copysign(1.0, b["v"])
    dp = np.array([b["x"] - a["x"], b["y"] - a["y"]])
    cross = float(ua[0] * ub[1] - ua[1] * ub[0])
    if abs(cross) < math.sin(math.radians(parallel_deg)):
        if float(ua @ ub) < 0.0:
            return "neither"  # head-on: nobody is ahead
        mean = (ua + ub) / float(np.linalg.norm(ua + ub))  # their common heading: lead(b, a) mirrors lead(a, b)
        gap_s = float(dp @ mean) / max(abs(a["v"]), abs(b["v"]))  # how far the peer is in front, in travel time
        return "peer" if gap_s >= tie_s else "me" if gap_s <= -tie_s else "neither"
    s = float(dp[0] * ub[1] - dp[1] * ub[0]) / cross  # my distance to the crossing point (negative: passed it)
    r = float(ua[1] * dp[0] - ua[0] * dp[1]) / cross  # the peer's
    if s < 0.0 and r < 0.0:
        return "neither"
    if r < 0.0 or s < 0.0:
        return "peer" if r < 0.0 else "me"
    ta, tb = s / abs(a["v"]), r / abs(b["v"])
    return "peer" if tb + tie_s < ta else "me" if ta + tie_s < tb else "neither"


class EncounterLog:
    """The judge's record of the encounters of one headless trial (:class:`~socbots_tools.forage_run.TrialRecorder`
    feeds it). Ground truth and the controllers' counters only; the robots never see it.

    Onsets are not independent: both robots of an encounter record it (their pair progress is the same number), and
    the same two robots' onsets less than a window apart share time. Every record therefore carries a cluster: the
    onsets of one pair of robots, each within ``window_s`` of the one before, form one, and the summary's standard
    errors are clustered by it."""

    def __init__(self, world, ctrls: dict, window_s: float, within_m: float):
        if window_s < PAIR_S:
            raise ValueError(f"an encounter window must be at least {PAIR_S:g} s (the peer's choice is taken within "
                             f"{PAIR_S:g} s of the onset), got {window_s:g}")
        self.world, self.ctrls, self.window_s, self.within_m = world, ctrls, float(window_s), float(within_m)
        self.open: list[dict] = []
        self.records: list[list] = []
        self.clusters = 0
        self.last_onset: dict[tuple[int, int], tuple[float, int]] = {}  # robot pair -> (time, cluster) of its last onset

    def onset(self, t: float, rid: int, ev: dict) -> None:
        """A ``social_condition`` event of robot ``rid``."""
        peer = (ev.get("detail") or {}).get("peer")
        if ev["condition"] not in PEER_CONDITIONS or peer is None or ev["behaviour"] is None:
            return
        w, me, other = self.world, self.ctrls[rid], self.ctrls[peer]
        pair = (min(rid, peer), max(rid, peer))
        last = self.last_onset.get(pair)
        if last is not None and t - last[0] < self.window_s:
            cluster = last[1]
        else:
            cluster, self.clusters = self.clusters, self.clusters + 1
        self.last_onset[pair] = (t, cluster)
        ga, gb = w.ground_truth(rid), w.ground_truth(peer)
        self.open.append({"t": t, "me": rid, "peer": peer, "c": ev["condition"], "b": ev["behaviour"], "pb": None,
                          "cluster": cluster, "course": collision_course(ga, gb, self.within_m), "lead": lead(ga, gb),
                          "net_me": _net(me), "net_peer": _net(other), "int_me": _interference(me),
                          "int_peer": _interference(other), "coll": w.stats[rid]["robot_collisions"]})

    def tick(self, t: float) -> None:
        keep = []
        for e in self.open:
            if e["pb"] is None and t - e["t"] >= PAIR_S:
                e["pb"] = next((b for c, b, p, t0 in reversed(self.ctrls[e["peer"]].recent_eps)
                                if p == e["me"] and abs(t0 - e["t"]) <= PAIR_S), "none")
            if t - e["t"] >= self.window_s - 1e-9:
                self._close(e)
            else:
                keep.append(e)
        self.open = keep

    def _close(self, e: dict) -> None:
        me, other = self.ctrls[e["me"]], self.ctrls[e["peer"]]
        key = f"{e['c']}|{e['b']}|{e['pb'] or 'none'}|{int(e['course'])}|{e['lead']}"
        self.records.append([key, e["cluster"], _net(me) - e["net_me"], _net(other) - e["net_peer"],
                             self.world.stats[e["me"]]["robot_collisions"] - e["coll"],
                             round(_interference(me) - e["int_me"], 6), round(_interference(other) - e["int_peer"], 6)])

    def result(self) -> dict:
        """Onsets whose window had not ended when the trial did are left out."""
        return {"format": FORMAT, "window_s": self.window_s, "within_m": self.within_m, "fields": list(FIELDS),
                "records": self.records}
