"""Pictures for the language experiment (matplotlib, Agg): from the JSON of ``table``/``trace``.

* ``iterations_by_size.png``: per table file and size, every run's iterations to convergence
  (log scale), with the mean marked, beside the paper's Table 2 (mean and range, two members). Runs that did not
  converge are drawn at the cap with an x.
* ``dialects.png``: dialect frequencies for sizes 2 and 3 of each table file.
* ``trace.png``: one run, iteration by iteration (input, leader action/signal, follower action,
  reinforcement).
"""
from __future__ import annotations

import json
import os

# The paper's Table 2 (two-member troupe, 100 runs per size), as printed in ../shared/seeds/.
PAPER_TABLE2 = {2: (15.34, 10, 24), 3: (110.30, 33, 501), 4: (340.38, 53, 990), 5: (906.62, 255, 2472),
                10: (15011.61, 2868, 51031), 20: (232267.82, 44196, 1241767)}


class PlotInputError(ValueError):
    """An input file that cannot be plotted; the message names the file and what is wrong with it."""


def _read(path: str, command: str, option: str) -> dict:
    """The JSON object that ``socbots language <command> --out`` wrote to ``path``."""
    try:
        with open(path, encoding="utf-8") as fh:
            obj = json.load(fh)
    except OSError as exc:
        raise PlotInputError(f"{option} {path}: cannot read it ({exc.strerror or exc})") from None
    except ValueError as exc:  # JSONDecodeError, or bytes that are not UTF-8
        raise PlotInputError(f"{option} {path}: not valid JSON ({exc})") from None
    got = obj.get("command") if isinstance(obj, dict) else None
    if got != command:
        what = f"the JSON of `language {got}`" if isinstance(got, str) else "not the JSON of a language command"
        raise PlotInputError(f"{option} {path}: {what}, not of `language {command}` (its --out file)")
    return obj


def _load(spec: str):
    label, _, path = spec.rpartition("=")
    obj = _read(path, "table", "--tables")
    return (label or os.path.splitext(os.path.basename(path))[0]), obj


def plot_all(tables: list[str], trace: str | None, outdir: str) -> list[str]:
    """Write the pictures into ``outdir``; :class:`PlotInputError` (before anything is written) for an input
    file that is missing, not JSON, or not the output of ``language table`` (``tables``) / ``trace``."""
    loaded = [_load(t) for t in tables]
    tr = _read(trace, "trace", "--trace") if trace else None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    os.makedirs(outdir, exist_ok=True)
    files = []

    fig, ax = plt.subplots(figsize=(9, 5.5))
    n = len(loaded)
    width = 0.8 / max(n, 1)
    all_sizes = sorted({int(k) for _, o in loaded for k in o["sizes"]})
    pos = {k: i for i, k in enumerate(all_sizes)}
    rng = np.random.default_rng(0)  # jitter only
    for j, (label, obj) in enumerate(loaded):
        cap = obj["config"]["cap"]
        for ks, s in obj["sizes"].items():
            x0 = pos[int(ks)] - 0.4 + width * (j + 0.5)
            its = [v for v in s["iterations"] if v is not None]
            xs = x0 + rng.uniform(-width / 3, width / 3, len(its))
            ax.scatter(xs, its, s=6, alpha=0.45, color=f"C{j}", label=label if ks == min(obj["sizes"], key=int) else None)
            if s["mean"] is not None:
                ax.hlines(s["mean"], x0 - width / 2.2, x0 + width / 2.2, color=f"C{j}", lw=2.5)
            if s["not_converged"]:
                ax.scatter([x0] * s["not_converged"], [cap] * s["not_converged"], marker="x", color=f"C{j}", s=30)
    shown = [k for k in all_sizes if k in PAPER_TABLE2]
    if shown:
        means = [PAPER_TABLE2[k][0] for k in shown]
        ax.errorbar([pos[k] + 0.45 for k in shown], means,
                    yerr=[[m - PAPER_TABLE2[k][1] for k, m in zip(shown, means)],
                          [PAPER_TABLE2[k][2] - m for k, m in zip(shown, means)]],
                    fmt="D", color="k", capsize=4, label="paper, Table 2 (two members): mean, min-max")
    ax.set_yscale("log")
    ax.set_xticks(range(len(all_sizes)), [str(k) for k in all_sizes])
    ax.set_xlabel("language size k (inputs = signals = actions)")
    ax.set_ylabel("iterations to convergence (log)")
    ax.set_title("Iterations to convergence per run; bar = mean, x = not converged (drawn at cap)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(True, which="both", axis="y", alpha=0.3)
    f = os.path.join(outdir, "iterations_by_size.png")
    fig.tight_layout()
    fig.savefig(f, dpi=110)
    plt.close(fig)
    files.append(f)

    panels = [(label, ks, s) for label, o in loaded for ks, s in o["sizes"].items() if int(ks) <= 3]
    if panels:
        ncol = 2
        nrow = (len(panels) + ncol - 1) // ncol
        fig, axes = plt.subplots(nrow, ncol, figsize=(10, 2.8 * nrow), squeeze=False)
        for ax in axes.flat[len(panels):]:
            ax.axis("off")
        for ax, (label, ks, s) in zip(axes.flat, panels):
            names = list(s["dialects"])
            ax.barh(range(len(names)), [s["dialects"][nm] for nm in names], color="C0")
            ax.set_yticks(range(len(names)), names, fontsize=7)
            ax.set_xlabel("runs")
            ax.set_title(f"{label}: k={ks} ({s['distinct_dialects']} dialects)", fontsize=9)
        fig.suptitle("Learned dialects (signal = action) over converged runs")
        fig.tight_layout()
        f = os.path.join(outdir, "dialects.png")
        fig.savefig(f, dpi=110)
        plt.close(fig)
        files.append(f)

    if tr is not None:
        rows = tr["trace"]
        fig, ax = plt.subplots(figsize=(max(6, 0.35 * len(rows)), 3.2))
        it = [r["iteration"] for r in rows]
        ax.step(it, [r["input"] + 0.0 for r in rows], where="mid", label="input (appropriate action)", color="k")
        ax.plot(it, [r["leader_action"] + 0.1 for r in rows], "s", label="leader action", color="C0")
        ax.plot(it, [r["signal"] - 0.1 for r in rows], "^", label="signal", color="C2")
        ax.plot(it, [r["follower_actions"][0] + 0.2 for r in rows], "o", label="follower action", color="C1")
        for r in rows:
            ax.axvspan(r["iteration"] - 0.5, r["iteration"] + 0.5, color="g" if r["reward"] else "r", alpha=0.12, lw=0)
            if r["phase"] == "verify":
                ax.text(r["iteration"], 1.3, "v", ha="center", fontsize=8)
        k = tr["size"]
        if k == 2:
            ax.set_yticks([0, 1], ["spin / low / ○○", "straight / high / ↑↑"])
        ax.set_xlabel("iteration (green = +, red = -, v = verification)")
        ax.set_title(f"Trace k={k} seed={tr['seed']}: converged after {tr['iterations']} iterations; "
                     f"{tr['dialect_name']}", fontsize=9)
        ax.legend(fontsize=7, loc="lower right", ncol=2)
        fig.tight_layout()
        f = os.path.join(outdir, "trace.png")
        fig.savefig(f, dpi=110)
        plt.close(fig)
        files.append(f)
    return files
