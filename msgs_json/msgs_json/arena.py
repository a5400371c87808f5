"""The arena config: its defaults, loader and checks, shared by the simulator, the robots and the tools.

``config/arena_default.json`` holds the defaults; an arena config is validated against the
``arena_config`` JSON Schema, then for what the schema cannot say (geometry, ratios). Every error is a
:class:`ConfigError` whose message names the offending key.
"""
from __future__ import annotations

import copy
import json
import math
from importlib import resources
from pathlib import Path

from msgs_json import codec
from msgs_json.radio import MAX_SENDER

__all__ = ["ConfigError", "default_config", "merge", "load_config", "home_cell", "home_capacity",
           "graph_robot_count_problem", "scaled_config", "MAX_ROBOTS"]

MAX_ROBOTS = MAX_SENDER  # in a graph: ids 1..15, the radio header's low nibble names the sender


class ConfigError(ValueError):
    """An arena config that is malformed or physically impossible; the message names the key."""


def default_config() -> dict:
    """A fresh copy of ``msgs_json/config/arena_default.json``."""
    text = (resources.files("msgs_json") / "config" / "arena_default.json").read_text(encoding="utf-8")
    return json.loads(text)


def merge(base: dict, over: dict) -> dict:
    """``over`` merged into ``base`` (in place, recursively for dicts; ``over``'s values copied); returns ``base``."""
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            merge(base[k], v)
        else:
            base[k] = copy.deepcopy(v)
    return base


def load_config(config: None | dict | str | Path = None, n_robots: int | None = None) -> dict:
    """Load, merge over the defaults, and validate an arena config.

    ``config``: None (defaults), a dict (merged over the defaults), or a path to a JSON file
    (ditto). With ``n_robots`` also checks that the home region can park that many robots.
    Raises :class:`ConfigError` naming the offending key.
    """
    cfg = default_config()
    source = "config"
    if config is not None:
        if isinstance(config, (str, Path)):
            source = str(config)
            try:
                user = json.loads(Path(config).read_text(encoding="utf-8"))
            except OSError as exc:
                raise ConfigError(f"cannot read arena config {config}: {exc}") from None
            except ValueError as exc:
                raise ConfigError(f"arena config {config} is not valid JSON: {exc}") from None
        elif isinstance(config, dict):
            user = config
        else:
            raise ConfigError(f"arena config must be None, a dict or a path, got {type(config).__name__}")
        if not isinstance(user, dict):
            raise ConfigError(f"{source}: the top level must be a JSON object")
        cfg = merge(cfg, user)
    try:
        codec.validate("arena_config", cfg)
    except codec.PayloadError as exc:
        raise ConfigError(f"{source}: invalid arena config at '{exc.field}': {exc.problem}") from None
    _check_semantics(cfg, source, n_robots)
    return cfg


def _check_semantics(cfg: dict, source: str, n_robots: int | None) -> None:
    def fail(key, msg):
        raise ConfigError(f"{source}: invalid arena config at '{key}': {msg}")

    ph, ar, pk, rb, gr = cfg["physics"], cfg["arena"], cfg["pucks"], cfg["robot"], cfg["gripper"]
    ratio = ph["control_dt"] / ph["dt"]
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        fail("physics.control_dt", f"must be a whole multiple of physics.dt ({ph['control_dt']} / {ph['dt']} = {ratio:g})")
    W, H = ar["width"], ar["height"]
    x0, y0, x1, y1 = ar["home"]
    if not (0 <= x0 < x1 <= W and 0 <= y0 < y1 <= H):
        fail("arena.home", f"{ar['home']} must be x0<x1, y0<y1 inside the {W} x {H} m arena")
    for i, (a, b, c, d) in enumerate(ar["obstacles"]):
        if not (a < c and b < d):
            fail(f"arena.obstacles.{i}", "must be x0 < x1 and y0 < y1")
    cx, cy = pk["cluster_center"]
    if not (0 < cx < W and 0 < cy < H):
        fail("pucks.cluster_center", f"({cx}, {cy}) is outside the arena")
    if x0 <= cx <= x1 and y0 <= cy <= y1:
        fail("pucks.cluster_center", "the puck cluster must be away from home (it lies inside the home region)")
    if gr["open_gap"] <= 2 * pk["radius"]:
        fail("gripper.open_gap", f"{gr['open_gap']} m must exceed the puck diameter {2 * pk['radius']} m")
    if not gr["inner_beam"] < gr["outer_beam"] <= gr["finger_length"]:
        fail("gripper.outer_beam", "need inner_beam < outer_beam <= finger_length")
    if rb["wheel_base"] > 2 * rb["radius"]:
        fail("robot.wheel_base", "the wheels must fit inside the base (wheel_base <= 2 * radius)")
    if cfg["battery"]["empty_voltage"] >= cfg["battery"]["full_voltage"]:
        fail("battery.empty_voltage", "must be below full_voltage")
    s1, s2 = cfg["positioning"]["stations"]
    if math.dist(s1, s2) < 1e-3:
        fail("positioning.stations", "the two base stations must be apart")
    if n_robots is not None:
        if cfg["robots"]["start"] == "home":
            cap = home_capacity(cfg)
            if cap < n_robots:
                fail("arena.home", f"home region parks only {cap} robots of radius {rb['radius']} m; {n_robots} requested")
        elif len(cfg["robots"]["poses"]) < n_robots:
            fail("robots.poses", f"{len(cfg['robots']['poses'])} poses given for {n_robots} robots")
    R = rb["radius"]
    for i, (x, y, _th) in enumerate(cfg["robots"]["poses"]):
        if not (R <= x <= W - R and R <= y <= H - R):
            fail(f"robots.poses.{i}", f"({x}, {y}) puts the robot outside the {W} x {H} m arena")


def home_cell(cfg: dict) -> float:
    return 2 * cfg["robot"]["radius"] + 0.06


def home_capacity(cfg: dict) -> int:
    x0, y0, x1, y1 = cfg["arena"]["home"]
    c = home_cell(cfg)
    return int((x1 - x0) // c) * int((y1 - y0) // c)


def graph_robot_count_problem(n_robots: int, config: None | dict | str | Path = None) -> str | None:
    """One line saying why a graph (simulator + robot processes) of ``n_robots`` cannot run, or None.

    The simulator and ``socbots robot`` both hold to :data:`MAX_ROBOTS` (a headless World has no such limit:
    its robots need no radio ids), and the arena's home region must park every robot."""
    if not isinstance(n_robots, int) or not 1 <= n_robots <= MAX_ROBOTS:
        return (f"--robots must be 1..{MAX_ROBOTS}, got {n_robots}: the radio header's sender field holds 4 bits, "
                f"so robot ids stop at {MAX_ROBOTS}")
    try:
        load_config(config, n_robots)
    except ConfigError as exc:
        return (f"{exc}; use --config with an arena whose home region (arena.home) parks {n_robots} robots, "
                "or fewer robots")
    return None


def scaled_config(n_robots: int, base: None | dict | str | Path = None) -> dict:
    """A config whose arena, home and puck count are scaled with sqrt(n/4) and n/4.

    For benchmarks with many robots: keeps the default density of robots and pucks.
    """
    cfg = load_config(base)
    s = max(1.0, math.sqrt(n_robots / 4.0))
    ar = cfg["arena"]
    ar["width"] *= s
    ar["height"] *= s
    ar["home"] = [v * s for v in ar["home"]]
    ar["obstacles"] = [[v * s for v in o] for o in ar["obstacles"]]
    pk = cfg["pucks"]
    pk["cluster_center"] = [v * s for v in pk["cluster_center"]]
    pk["cluster_radius"] *= s
    pk["count"] = int(math.ceil(pk["count"] * max(1.0, n_robots / 4.0)))
    cfg["positioning"]["stations"] = [[v * s for v in st] for st in cfg["positioning"]["stations"]]
    while home_capacity(cfg) < n_robots:
        ar["home"][2] = min(ar["width"], ar["home"][2] * 1.1)
        ar["home"][3] = min(ar["height"], ar["home"][3] * 1.1)
    return load_config(cfg, n_robots)
