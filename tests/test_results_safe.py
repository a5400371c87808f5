"""Language commands never overwrite committed results: without --out they write nothing, plot writes
to a new runs/ folder unless --outdir is given, and run_all.sh names every output path explicitly."""
import hashlib
import re
import subprocess

from graph import REPO, SOCBOTS

LANG = REPO / "results" / "language"


def digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def test_language_plot_without_outdir_writes_under_runs_and_leaves_results_alone(spawns, tmp_path):
    before = digest(LANG)
    out = subprocess.run([SOCBOTS, "language", "plot", "--tables", f"m2={LANG / 'table_m2.json'}",
                          "--trace", str(LANG / "trace_k2.json"), "--json"], capture_output=True, text=True,
                         timeout=120, cwd=str(tmp_path))
    assert out.returncode == 0, out.stderr
    import json
    files = json.loads(out.stdout)["files"]
    assert files and all(f.startswith("runs/language-plot-") for f in files), files
    assert all((tmp_path / f).is_file() for f in files)
    assert digest(LANG) == before, "socbots language plot changed results/language"


def test_language_trace_without_out_writes_nothing(spawns, tmp_path):
    out = subprocess.run([SOCBOTS, "language", "trace", "--size", "2", "--seed", "0", "--max-lines", "3"],
                         capture_output=True, text=True, timeout=120, cwd=str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert list(tmp_path.iterdir()) == [], f"wrote {list(tmp_path.iterdir())}"


def test_run_all_gives_every_language_command_an_explicit_output():
    script = (LANG / "run_all.sh").read_text()
    commands = [c for c in re.split(r"(?<!\\)\n", script) if c.startswith("socbots language")]
    assert commands, "results/language/run_all.sh runs no language command"
    for c in commands:
        assert "--out $out/" in c or "--outdir $out" in c or "> $out/" in c, f"no explicit output: {c}"
    written = {m for c in commands for m in re.findall(r"\$out/([\w.]+)", c)} | {"dialects.png", "trace.png",
                                                                                   "iterations_by_size.png"}
    committed = {p.name for p in LANG.iterdir() if p.suffix in (".json", ".txt", ".png")}
    assert committed <= written, f"committed but not produced by run_all.sh: {committed - written}"
