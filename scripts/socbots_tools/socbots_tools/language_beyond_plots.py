"""Pictures for the experiments beyond the paper (matplotlib, Agg), from the JSON of
``socbots language bootstrap`` and ``socbots language compose --scale``.

* ``plot_compose_scaling``: iterations to convergence (every run, mean marked) and learned table
  entries against the number of actions D*S, compositional beside flat (log scales).
* ``plot_bootstrap``: iterations to convergence per language size, from scratch beside each
  bootstrapping schedule and the replacement of a follower or the leader (every run, mean marked).
"""
from __future__ import annotations

import os


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _runs(ax, x, its, color, label, cap=None):
    """Every converged run as a dot, the mean as a bar; runs at the cap as x at ``cap``."""
    import numpy as np
    vals = [v for v in its if v is not None]
    rng = np.random.default_rng(0)  # jitter only
    ax.scatter(x + rng.uniform(-0.12, 0.12, len(vals)), vals, s=5, alpha=0.35, color=color, label=label)
    if vals:
        ax.hlines(float(np.mean(vals)), x - 0.2, x + 0.2, color=color, lw=2.5)
    nc = len(its) - len(vals)
    if nc and cap:
        ax.scatter([x] * nc, [cap] * nc, marker="x", s=30, color=color)


def plot_compose_scaling(obj: dict, path: str) -> str:
    plt = _plt()
    rows = sorted(obj["scaling"].values(), key=lambda r: (r["actions"], r["directions"]))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.6))
    cap = obj["config"]["cap"]
    for i, r in enumerate(rows):
        for name, color, dx in (("compositional", "C0", -0.22), ("flat", "C3", 0.22)):
            _runs(a1, i + dx, r[name]["iterations"], color, name if i == 0 else None, cap)
    a1.set_xticks(range(len(rows)), [f"{r['directions']}x{r['speeds']}\n({r['actions']})" for r in rows])
    a1.set_yscale("log")
    a1.set_xlabel("directions x speeds (actions)")
    a1.set_ylabel("iterations to convergence (log)")
    a1.set_title(f"{obj['members']} members, {obj['runs']} runs each; bar = mean, x = not converged", fontsize=9)
    a1.legend(fontsize=8, loc="upper left")
    a1.grid(True, which="both", axis="y", alpha=0.3)
    xs = [r["actions"] for r in rows]
    for name, color in (("compositional", "C0"), ("flat", "C3")):
        a2.plot(xs, [r[name]["table_entries"]["total"] for r in rows], "o-", color=color, label=name)
    a2.set_xscale("log")
    a2.set_yscale("log")
    a2.set_xlabel("actions D*S (log)")
    a2.set_ylabel("learned table entries, whole troupe (log)")
    a2.set_title("leader sum k^3 + followers sum k^2 per component", fontsize=9)
    a2.legend(fontsize=8)
    a2.grid(True, which="both", alpha=0.3)
    fig.suptitle("Compositional (one word per component) against flat (one signal per action) language")
    fig.tight_layout()
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_bootstrap(obj: dict, path: str) -> str:
    plt = _plt()
    cases = ["scratch", *obj["schedules"], "replace_follower", "replace_leader"]
    sizes = sorted(obj["sizes"], key=int)
    fig, ax = plt.subplots(figsize=(10, 5))
    w = 0.8 / len(cases)
    cap = obj["config"]["cap"]
    for i, k in enumerate(sizes):
        for j, case in enumerate(cases):
            _runs(ax, i - 0.4 + w * (j + 0.5), obj["sizes"][k][case]["iterations"], f"C{j}",
                  case if i == 0 else None, cap)
    ax.set_xticks(range(len(sizes)), sizes)
    ax.set_yscale("log")
    ax.set_xlabel("language size k")
    ax.set_ylabel("iterations to convergence (log)")
    ax.set_title(f"{obj['members']} members, {obj['pairs_first']} learn first; {obj['runs']} runs per case; "
                 "bar = mean", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(True, which="both", axis="y", alpha=0.3)
    fig.tight_layout()
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
