"""One trial API for every runner: the headless foraging runner, the node graph and the troupe.

:class:`TrialConfig` says what a trial is; each runner takes one:

- :func:`socbots_tools.forage_run.run_trial` (headless, in process; ``graph`` is None),
- :func:`socbots_tools.run_cli.graph_trial` (the simulator and one process per robot; ``graph`` holds the
  graph's own options),
- :func:`socbots_tools.troupe_graph.run_troupe` (the embodied troupe; ``troupe`` holds its options).

A trial's randomness comes from ``seed`` alone, through :mod:`msgs_json.seeding` in every runner, so the
headless runner and the graph give the world and every controller and learner the same streams.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

from msgs_json.codec import stable_hash


@dataclass
class GraphOptions:
    """How a trial runs as a node graph (``socbots run``, ``forage learn --ros``, ``socbots troupe``)."""

    rtf: str = "max"                       # real-time factor, or "max"
    lockstep: bool = True                  # advance only when every robot answered
    output: str = ""                       # output folder (default runs/<command>-<time>)
    record: str = ""                       # also record a rosbag2 (MCAP) here
    timeout_s: float = 0.0                 # wall-clock limit (0: the runner's default)
    view: int | None = None                # also run a Foxglove server on this port
    wait_for_subscriber: tuple[str, ...] = ()  # the simulator's first tick waits for these subscribers
    ros_args: tuple[str, ...] = ()         # --ros-args ... for every process
    command: str = "run"                   # names the output folder and the log lines
    quiet: bool = False                    # no progress bar
    hosts: str = ""                        # prefix of test hosts (socbots_tools.hosts): sim on h0, robots on h1..

    @classmethod
    def from_args(cls, args, command: str | None = None) -> "GraphOptions":
        """From the options :func:`socbots_tools.launcher.add_graph_options` adds."""
        return cls(rtf=str(args.rtf), lockstep=not args.free_running, output=args.output or "", record=args.record or "",
                   timeout_s=float(args.timeout or 0.0), view=getattr(args, "view", None),
                   wait_for_subscriber=tuple(getattr(args, "wait_for_subscriber", None) or ()),
                   ros_args=tuple(getattr(args, "ros_args", None) or ()), command=command or args.command,
                   quiet=bool(getattr(args, "quiet", False)))


@dataclass
class TroupeOptions:
    """The embodied troupe's own options (Yanco & Stein)."""

    size: int = 2                          # language size k
    max_iterations: int = 150
    bootstrap: bool = False                # the first pairs_first members learn first, the others join later
    pairs_first: int = 2
    schedule: str = "one-at-a-time"        # or "all-at-once"
    compose: str = ""                      # "D,S": the compositional language (default: flat, size)


@dataclass
class TrialConfig:
    """One trial. ``mode``: greedy | social (hand-written, Fig. 3) | fixed (``policy``) | A_d | A_do | A_dov."""

    mode: str
    seed: int
    minutes: float = 30.0                       # simulated duration, min
    n_robots: int = 4
    config: dict | str | None = None            # arena config (None: the default arena)
    config_overrides: dict = field(default_factory=dict)  # deep-merged into the config
    forage: dict = field(default_factory=dict)  # ForagingParams overrides
    learner: dict = field(default_factory=dict)  # SocialLearnerParams overrides
    record_every_s: float = 10.0                # curve sampling period, s
    stop_fraction: float | None = None          # stop once this fraction is home and has been delivered (control)
    snapshot_at_s: float | None = None          # keep world.snapshot() at this time
    checkpoint_dir: str | None = None           # write learner checkpoints at the end
    policy: dict | None = None                  # mode "fixed": condition -> behaviour (missing: greedy base)
    first_decisions: int = 0                    # keep each robot's first N social decisions (time, condition, choice)
    encounters_s: float = 0.0                   # > 0: the judge records each peer encounter over this window, s
    graph: GraphOptions | None = None           # None: headless
    troupe: TroupeOptions | None = None         # the embodied troupe

    @classmethod
    def from_dict(cls, d: dict) -> "TrialConfig":
        d = dict(d)
        if isinstance(d.get("graph"), dict):
            g = dict(d["graph"])
            for k in ("wait_for_subscriber", "ros_args"):
                g[k] = tuple(g.get(k) or ())
            d["graph"] = GraphOptions(**g)
        if isinstance(d.get("troupe"), dict):
            d["troupe"] = TroupeOptions(**d["troupe"])
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown trial field(s) {unknown}; known: {sorted(known)}")
        return cls(**d)

    def to_dict(self) -> dict:
        return asdict(self)

    def key(self) -> str:
        """A stable name for a headless trial: the hash of everything that defines it (resumable sweeps).

        Fields at their empty defaults that came after the trial caches (graph, troupe, first_decisions,
        encounters_s) are left out, so a headless trial's key is what it was before they existed and existing caches
        stay valid."""
        d = self.to_dict()
        for k in ("graph", "troupe", "first_decisions", "encounters_s"):
            if not d.get(k):
                d.pop(k)
        return f"{self.mode}_seed{self.seed}_{stable_hash(d)}"
