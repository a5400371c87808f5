"""The benchmark commands' interfaces (socbots bench sim/floor/language): output shapes and files, never timings."""
from __future__ import annotations

import json

import pytest

from socbots_tools.cli import main


def _json(capsys, *argv):
    rc = main(list(argv))
    cap = capsys.readouterr()
    assert rc == 0, f"socbots {' '.join(argv)} exited {rc}: {cap.err[-500:]}"
    return json.loads(cap.out), cap.err


def test_bench_floor_reports_the_worlds_bodies_and_a_real_time_factor(capsys):
    out, _ = _json(capsys, "bench", "floor", "--robots", "3", "--seconds", "0.5", "--json")
    assert out["bench"] == "floor" and out["robots"] == 3 and out["pucks"] == 24, "the default arena's 24 pucks"
    assert out["sim_seconds"] == pytest.approx(0.5) and out["ticks"] == 5 and out["physics_dt"] == 0.01
    assert out["real_time_factor"] > 0 and out["cpu_real_time_factor"] > 0
    few, _ = _json(capsys, "bench", "floor", "--robots", "3", "--seconds", "0.2", "--pucks", "5", "--json")
    assert few["pucks"] == 5, "--pucks overrides the puck count"


def test_bench_sim_reports_its_ratio_to_the_floor_and_writes_a_profile(capsys, tmp_path):
    pytest.importorskip("pyinstrument")
    prof = tmp_path / "prof" / "sim.txt"
    # 20 simulated seconds (200 ticks of 0.1 s, tens of ms of stepping) so that the 0.5 ms sampler always lands in the
    # world's code: 0.3 s (3 ticks, about 1.5 ms) once gave 3 samples, none of them in sim_bridge.
    out, err = _json(capsys, "bench", "sim", "--robots", "2", "--seconds", "20", "--json", "--quiet",
                     "--profile", str(prof))
    assert out["robots"] == 2 and out["ticks"] == 200 and out["sensor_bundles"] == 400
    assert set(out["floor"]) == {"wall_seconds", "real_time_factor", "cpu_seconds", "cpu_real_time_factor"}
    assert out["vs_floor"] == pytest.approx(out["real_time_factor"] / out["floor"]["real_time_factor"])
    assert out["vs_floor_cpu"] == pytest.approx(out["cpu_real_time_factor"] / out["floor"]["cpu_real_time_factor"])
    text = prof.read_text()
    assert "Samples:" in text and "sim_bridge/" in text, "a pyinstrument profile of the world's stepping loop"
    assert str(prof) in err, "the command says where the profile went"
    bare, _ = _json(capsys, "bench", "sim", "--robots", "2", "--seconds", "0.2", "--json", "--quiet", "--no-floor")
    assert "vs_floor" not in bare and "floor" not in bare


def test_bench_sim_robot_list_gives_one_run_per_size_and_a_plot(capsys, tmp_path):
    png = tmp_path / "scaling.png"
    out, _ = _json(capsys, "bench", "sim", "--robots", "1,3", "--seconds", "0.2", "--json", "--quiet",
                   "--plot", str(png))
    assert out["mode"] == "headless" and out["sizes"] == [1, 3] and len(out["runs"]) == 2
    assert [r["robots"] for r in out["runs"]] == [1, 3]
    assert out["real_time_factor"] == [r["real_time_factor"] for r in out["runs"]]
    assert out["vs_floor"] == [r["vs_floor"] for r in out["runs"]]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", "--plot writes a PNG"


@pytest.mark.parametrize("bad", ["0", "4,x", ""])
def test_bench_sim_rejects_bad_robot_lists(capsys, bad):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "sim", "--robots", bad, "--seconds", "0.1"])
    assert exc.value.code == 2 and "--robots" in capsys.readouterr().err


def test_bench_language_profile_writes_a_file(capsys, tmp_path, monkeypatch):
    pytest.importorskip("pyinstrument")
    from learner_nodes import language_kernel

    monkeypatch.setattr(language_kernel, "numba", None)  # plain and batched only: no kernel compile in this test
    prof = tmp_path / "lang.txt"
    out, _ = _json(capsys, "bench", "language", "--sizes", "2", "--runs", "2", "--plain-runs", "1", "--json",
                   "--profile", str(prof))
    assert out["impls"] == ["plain", "batched"] and "2" in out["sizes"]
    text = prof.read_text()
    assert "Samples:" in text and "cmd_bench" in text, "a pyinstrument profile of the benchmark"


def test_bench_sim_ros_refuses_a_graph_size_beyond_the_radio_ids_before_starting(capsys):
    assert main(["bench", "sim", "--ros", "--robots", "4,16", "--seconds", "1"]) == 2
    assert "robot ids stop at 15" in capsys.readouterr().err
