"""`--help` everywhere: every module that runs as a program (`python -m ...`, what `ros2 run` and the scripts in
results/*/run_all.sh call) answers --help with its usage and exit 0, without doing its job."""
from __future__ import annotations

import subprocess
import sys

from graph import REPO

PACKAGES = ["scripts/socbots_tools/socbots_tools", "sim_bridge/sim_bridge", "robot_nodes/robot_nodes",
            "learner_nodes/learner_nodes", "msgs_json/msgs_json"]


def program_modules() -> list[str]:
    mods = []
    for pkg in PACKAGES:
        for f in sorted((REPO / pkg).glob("*.py")):
            if 'if __name__ == "__main__":' in f.read_text():
                mods.append(f"{f.parent.name}.{f.stem}")
    return mods


def test_every_program_module_answers_help_with_its_usage(spawns):
    mods = program_modules()
    assert len(mods) >= 5, f"found only {mods}: has the layout changed?"
    running = {m: subprocess.Popen([sys.executable, "-m", m, "--help"], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True, cwd=str(REPO)) for m in mods}
    bad = {}
    for m, p in running.items():
        try:
            out, err = p.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            p.kill()
            out, err = p.communicate()
            bad[m] = "did not exit within 120 s"
            continue
        if p.returncode != 0 or "usage:" not in out:
            bad[m] = f"exit {p.returncode}; stdout: {out[:300]!r}; stderr: {err[-300:]!r}"
    assert not bad, "these do not answer --help with a usage:\n" + "\n".join(f"{m}: {w}" for m, w in bad.items())
