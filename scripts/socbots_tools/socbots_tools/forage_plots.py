"""Figures of the foraging experiments (matplotlib, Agg). No ROS.

The arena snapshot is drawn by the one renderer, :mod:`socbots_tools.render`.
"""
from __future__ import annotations

import numpy as np


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def learning_curves(results: dict[str, dict], path: str) -> None:
    """Fraction of the desired policy learned over time: mean over trials (and each trial thin)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    colors = {"A_d": "tab:red", "A_do": "tab:orange", "A_dov": "tab:blue"}
    for fn, res in results.items():
        trials = res["trials"]
        t = np.asarray(trials[0]["curve"]["t"]) / 60.0
        ys = np.array([tr["curve"]["policy_fraction"][: len(t)] for tr in trials])
        for y in ys:
            ax.plot(t, y, color=colors.get(fn), alpha=0.15, lw=0.8)
        ax.plot(t, ys.mean(axis=0), color=colors.get(fn), lw=2.2,
                label=f"{fn} (converged {res['summary']['converged_fraction']:.0%})")
    ax.set_xlabel("simulated time (min)")
    ax.set_ylabel("fraction of the desired policy learned\n(mean over the 4 robots)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    ax.set_title("Learning the social rules of Fig. 3 (thin: trials, thick: mean)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def rule_times(results: dict[str, dict], conditions: list[str], path: str) -> None:
    """When each rule was learned (by every robot), per trial, per reinforcement function."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8.5, 4.4))
    colors = {"A_d": "tab:red", "A_do": "tab:orange", "A_dov": "tab:blue"}
    offs = {"A_d": -0.22, "A_do": 0.0, "A_dov": 0.22}
    tmax = 0.0
    for fn, res in results.items():
        n_rob = 0
        hits = {c: 0 for c in conditions}
        for tr in res["trials"]:
            tmax = max(tmax, tr["sim_s"] / 60.0)
            for i, c in enumerate(conditions):
                for rob in tr["robots"].values():  # each robot's own learned time (small)
                    n_rob += i == 0
                    v = (rob.get("learned") or {}).get(c)
                    if v is not None:
                        hits[c] += 1
                        ax.plot(v / 60.0, i + offs.get(fn, 0), ".", color=colors.get(fn), ms=4, alpha=0.5)
                v = tr["rule_learned_s"].get(c)
                if v is not None:  # the group (all four robots)
                    ax.plot(v / 60.0, i + offs.get(fn, 0), "o", mfc="none", color=colors.get(fn), ms=8, mew=1.5)
        for i, c in enumerate(conditions):
            ax.text(tmax + 0.5 + 2.6 * list(results).index(fn), i + offs.get(fn, 0),
                    f"{hits[c] / max(1, n_rob):.0%}", fontsize=7, color=colors.get(fn), va="center")
        ax.plot([], [], ".", color=colors.get(fn), label=f"{fn}: one robot")
    ax.plot([], [], "o", mfc="none", color="k", label="all 4 robots")
    ax.set_yticks(range(len(conditions)))
    ax.set_yticklabels(conditions)
    ax.set_xlabel("simulated time the rule was learned (min); right: fraction of robot-trials with the rule learned")
    ax.set_xlim(0, tmax + 2.7 * len(results) + 0.5)
    ax.set_ylim(-0.6, len(conditions) - 0.4)
    ax.grid(alpha=0.3, axis="x")
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def pucks_over_time(control: dict, path: str, learn: dict[str, dict] | None = None) -> None:
    """Pucks at home over time: greedy vs social (control) and the learning runs."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    colors = {"greedy": "tab:gray", "social": "tab:green", "A_d": "tab:red", "A_do": "tab:orange", "A_dov": "tab:blue"}
    groups: dict[str, list] = {}
    for tr in (control or {}).get("trials", []):
        groups.setdefault(tr["mode"], []).append(tr)
    for fn, res in (learn or {}).items():
        groups[fn] = res["trials"]
    for mode, trs in groups.items():
        for i, tr in enumerate(trs):
            t = np.asarray(tr["curve"]["t"]) / 60.0
            ax.step(t, tr["curve"]["pucks_home"], where="post", color=colors.get(mode), alpha=0.35, lw=0.9,
                    label=mode if i == 0 else None)
    if control and control.get("trials"):
        n = control["trials"][0]["n_pucks"]
        ax.axhline(0.8 * n, color="k", ls=":", lw=1, label="80 % of the pucks")
    ax.set_xlabel("simulated time (min)")
    ax.set_ylabel("pucks at home")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def control_bars(control: dict, path: str) -> None:
    """Time to collect 80 % of the pucks per seed, greedy vs social."""
    plt = _plt()
    trs = control["trials"]
    seeds = sorted({t["seed"] for t in trs})
    lim = max(t["sim_s"] for t in trs)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for k, mode in enumerate(("greedy", "social")):
        ys = []
        for s in seeds:
            v = [t.get("t80_first_s", t["t80_s"]) for t in trs if t["seed"] == s and t["mode"] == mode]
            ys.append((v[0] if v and v[0] is not None else lim) / 60.0)
        ax.bar(np.arange(len(seeds)) + (k - 0.5) * 0.4, ys, 0.4, label=mode,
               color="tab:gray" if mode == "greedy" else "tab:green")
    ax.set_xticks(range(len(seeds)))
    ax.set_xticklabels([str(s) for s in seeds])
    ax.set_xlabel("seed")
    ax.set_ylabel("time until 80 % of the pucks\nwere delivered (min; at the limit:\nnot reached, censored)")
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def ablation_bars(ab: dict, path: str) -> None:
    """Per rule and alternative: deliveries/min, desired minus alternative, with 2 SE error bars."""
    plt = _plt()
    labels, diffs, ses, holds = [], [], [], []
    for c, r in ab["rules"].items():
        for b, a in r["alternatives"].items():
            labels.append(f"{c}\n{r['desired']} vs {b}")
            diffs.append(a["paired_diff_deliveries_per_min"])
            ses.append(2 * (a["paired_se"] if a["paired_se"] is not None else 0.0))
            holds.append(a["beats"])
    fig, ax = plt.subplots(figsize=(7.5, 0.32 * len(labels) + 1.2))
    y = np.arange(len(labels))[::-1]
    ax.barh(y, diffs, xerr=ses, color=["tab:green" if h else "tab:gray" for h in holds], capsize=2)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_yticks(y)
    ax.set_yticklabels(labels, fontsize=6.5)
    ax.set_xlabel("deliveries/min, desired - alternative (bars: 2 SE, paired by seed)\ngreen: the rule holds "
                  "(deliveries or interference time)")
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def part_differences(diff: dict, path: str) -> None:
    """One point per measured variant: the direct part of behaviour a's reinforcement per choice minus b's (x)
    against the vicarious part's difference (y); above the diagonal x + y = 0, a earns more on the two together."""
    plt = _plt()
    grids = sorted({r["variant"].split("/")[0] for r in diff["rows"]})
    fig, ax = plt.subplots(figsize=(6.5, 4.6))
    for g in grids:
        pts = [r for r in diff["rows"] if r["variant"].split("/")[0] == g]
        ax.scatter([r["direct"] for r in pts], [r["vicarious"] for r in pts], s=14, alpha=0.75, label=g)
    xs = [r["direct"] for r in diff["rows"]] + [r["vicarious"] for r in diff["rows"]]
    lo, hi = min(xs + [-0.5]) - 0.2, max(xs + [0.5]) + 0.2
    ax.plot([lo, hi], [-lo, -hi], color="k", lw=0.8)
    ax.fill_between([lo, hi], [-lo, -hi], [hi, hi], color="tab:green", alpha=0.08)
    ax.axhline(0, color="gray", lw=0.5)
    ax.axvline(0, color="gray", lw=0.5)
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel(f"direct part, {diff['a']} - {diff['b']} (weighted, per choice)")
    ax.set_ylabel(f"vicarious part, {diff['a']} - {diff['b']}")
    ax.set_title(f"{diff['condition']}: {diff['n']} variants; green: {diff['a']} earns more on D + V", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def premise_worlds(worlds: list[dict], never_first: dict[str, int], path: str) -> None:
    """Left: how many measured worlds allow the desired behaviour to earn the most in k conditions at once under
    the best magnitudes (stacked by the folder each was first found in; Fig. 4 needs k = 6). Right: per condition, in how
    many worlds no magnitudes let it earn the most there (``never_first``, ``forage_sweep.magnitude_counts``)."""
    plt = _plt()
    groups = sorted({w["group"] for w in worlds}, key=lambda g: (g != "default", g))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2), gridspec_kw={"width_ratios": [1.1, 1]})
    bottom = [0] * 7
    for g in groups:
        h = [sum(w["group"] == g and w["most_at_once"] == k for w in worlds) for k in range(7)]
        a1.bar(range(7), h, bottom=bottom, label=g)
        bottom = [b + x for b, x in zip(bottom, h)]
    a1.axvspan(5.5, 6.5, color="tab:green", alpha=0.12)
    a1.text(6, max(bottom) * 0.5 + 0.5, "Fig. 4\nneeds 6", ha="center", fontsize=8)
    a1.set_xticks(range(7))
    a1.set_xlabel("conditions at once in which the desired behaviour can earn the most (A_dov)")
    a1.set_ylabel("measured worlds")
    a1.set_title(f"{len(worlds)} worlds, each under its best magnitudes and weights", fontsize=9)
    a1.legend(fontsize=7, loc="upper left")
    conditions = list(never_first)
    a2.barh(range(len(conditions)), list(never_first.values()), color="tab:red", alpha=0.7)
    a2.set_yticks(range(len(conditions)))
    a2.set_yticklabels([c.replace("_", " ") for c in conditions], fontsize=8)
    a2.invert_yaxis()
    a2.set_xlim(0, len(worlds))
    a2.set_xlabel("worlds in which no magnitudes let it earn the most")
    a2.set_title("per condition", fontsize=9)
    for ax in (a1, a2):
        ax.grid(alpha=0.3, axis="y" if ax is a1 else "x")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def learning_premise(sg: dict, path: str) -> None:
    """The learning premise (``forage signals``), one panel per condition: what one choice of each behaviour adds
    to its cell, split into its direct, observational and vicarious parts (stacked, each part on its own side of
    zero), with the total's 2 SE; the desired behaviour's name is boxed."""
    plt = _plt()
    conds = list(sg["conditions"].items())
    cols = 3
    rows = -(-len(conds) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(10, 3.1 * rows), squeeze=False)
    parts = (("direct", "tab:blue", "D"), ("observational", "tab:orange", "O"), ("vicarious", "tab:purple", "V"))
    for ax, (c, r) in zip(axes.flat, conds):
        names = list(r["behaviours"])
        x = np.arange(len(names))
        up, down = np.zeros(len(names)), np.zeros(len(names))
        for key, colour, label in parts:
            v = np.array([r["behaviours"][b][key] or 0.0 for b in names])
            base = np.where(v >= 0, up, down)
            ax.bar(x, v, bottom=base, color=colour, width=0.6, label=label)
            up, down = up + np.maximum(v, 0), down + np.minimum(v, 0)
        tot = [r["behaviours"][b]["total"] for b in names]
        se = [2 * (r["behaviours"][b]["total_se"] or 0.0) for b in names]
        ok = [i for i, t in enumerate(tot) if t is not None]
        ax.errorbar([x[i] for i in ok], [tot[i] for i in ok], yerr=[se[i] for i in ok], fmt="o", color="k",
                    ms=3.5, capsize=3, label="total, 2 SE")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(x)
        ax.set_xticklabels(names, fontsize=8)
        for lab, b in zip(ax.get_xticklabels(), names):
            if b == r["desired"]:
                lab.set_fontweight("bold")
                lab.set_bbox({"facecolor": "none", "edgecolor": "tab:green", "pad": 1.5})
        best = "earns the most" if r["desired_is_best"] else "not the most"
        ax.set_title(f"{c.replace('_', ' ')}\ndesired: {r['desired']} ({best})", fontsize=8.5)
        ax.grid(alpha=0.3, axis="y")
    for ax in list(axes.flat)[len(conds):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, loc="best")
    fig.supylabel("weighted reinforcement added to A(c, b) per choice")
    fig.suptitle(f"The learning premise: every behaviour chosen at random ({sg['trials']} trials x {sg['minutes']:g} "
                 f"min, {sg['function']}); desired best in {sg['desired_best_in']}/{len(conds)}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
