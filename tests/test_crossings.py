"""``socbots forage crossings``: two robots whose paths cross, both going on against one yielding. No ROS."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from msgs_json.arena import load_config
from socbots_tools.cli import main
from socbots_tools.forage_crossings import (FORMAT, PAIRINGS, check_geometry, format_table, jobs, path_ends,
                                            run_crossing, summarize)
from socbots_tools.forage_run import preset


def _to_line(start, heading, y_line):
    """Distance from ``start`` along ``heading`` to the line y = y_line."""
    return (y_line - start[1]) / math.sin(heading)


@pytest.mark.parametrize("angle", [150.0, 90.0, 30.0])
def test_with_a_positive_offset_robot_1_reaches_the_crossing_point_first(angle):
    (s1, g1, h1), (s2, g2, h2) = path_ends((4.5, 3.6), angle, 0.3, 1.2)
    assert h1 == 0.0 and math.hypot(g1[0] - s1[0], g1[1] - s1[1]) == pytest.approx(2.4)
    assert math.hypot(g2[0] - s2[0], g2[1] - s2[1]) == pytest.approx(2.4)
    assert s2[1] > 1.8, "robot 2 comes from above (away from the home corner)"
    d2 = _to_line(s2, h2, 1.8)                        # robot 2's distance to robot 1's line
    x = s2[0] + d2 * math.cos(h2)                     # where it crosses it
    d1 = x - s1[0]
    assert d1 < d2, f"angle {angle}: robot 1 is {d1:.2f} m from the crossing, robot 2 {d2:.2f} m"
    (_, _, _), (t2, _, k2) = path_ends((4.5, 3.6), angle, -0.3, 1.2)
    e2 = _to_line(t2, k2, 1.8)
    assert t2[0] + e2 * math.cos(k2) - s1[0] > e2, "a negative offset lets robot 2 reach it first"


def test_head_on_paths_are_antiparallel_and_the_offset_is_sideways():
    (s1, g1, h1), (s2, g2, h2) = path_ends((4.5, 3.6), 180.0, 0.2, 1.2)
    assert math.cos(h2) == pytest.approx(-1.0)
    assert s2[1] == pytest.approx(g2[1]) and abs(s2[1] - s1[1]) == pytest.approx(0.2)


def test_paths_that_leave_the_arena_are_refused():
    cfg = load_config(None)
    check_geometry(cfg, (-0.4, 0.4), 1.2, (180.0, 150.0, 90.0, 30.0))
    with pytest.raises(ValueError, match="too near the walls"):
        check_geometry(cfg, (0.0,), 2.2, (180.0,))
    with pytest.raises(ValueError, match="too near the walls"):
        check_geometry(cfg, (0.0,), 1.6, (90.0,))


def _fake(job_list, times, spread=(0.0, 1.0, 3.0)):
    """Results giving each pairing its pair time from ``times``, plus ``spread[seed]`` for both going on only (so
    that the margin varies by seed); the robots alone take 10 s each."""
    out = []
    for j in job_list:
        if j["pairing"] in ("alone1", "alone2"):
            out.append({"format": FORMAT, "arrive_s": [10.0, 10.0], "jammed": 0, "collisions": 0})
        else:
            tot = times[j["pairing"]] + (spread[j["seed"]] if j["pairing"] == "both_go_on" else 0.0)
            out.append({"format": FORMAT, "arrive_s": [tot / 2, tot / 2], "jammed": int(tot >= 60), "collisions": 1})
    return out


def test_summary_margin_is_both_going_on_minus_one_yielding_paired_by_seed():
    js = jobs({}, {}, (180.0, 90.0), (0.0,), (0, 1, 2), 1.2, 60.0)
    times = {"both_go_on": 50.0, "one_yields": 30.0, "both_yield": 40.0, "base": 35.0}
    res = summarize(js, _fake(js, times))
    assert res["summary"]["cells"] == 2 and res["summary"]["yield_pays_in"] == 2
    c = res["cells"][0]
    assert (c["angle"], c["offset"], c["seeds"]) == (180.0, 0.0, 3)
    # margins 20, 21 and 23 s by seed: mean 21.33, SE = sd / sqrt(3)
    assert c["yield_margin_s"] == pytest.approx(64 / 3)
    assert c["yield_margin_se"] == pytest.approx(np.std([20.0, 21.0, 23.0], ddof=1) / math.sqrt(3))
    assert c["alone_s"] == pytest.approx(20.0)
    assert c["pairings"]["both_go_on"]["delay_s"] == pytest.approx(50 + 4 / 3 - 20)
    assert c["pairings"]["one_yields"]["jammed_runs"] == 0
    costs = summarize(js, _fake(js, dict(times, one_yields=55.0)))  # margins -5, -4, -2
    assert costs["summary"]["yield_costs_in"] == 2 and costs["summary"]["yield_pays_in"] == 0
    tie = summarize(js, _fake(js, dict(times, one_yields=51.0), spread=(-4.0, 0.0, 6.0)))  # margins -5, -1, +5
    assert tie["summary"]["yield_pays_in"] == tie["summary"]["yield_costs_in"] == 0
    assert "| 180 | +0.00 |" in format_table(res) and set(c["pairings"]) == set(PAIRINGS)


def test_a_result_of_another_format_is_refused():
    js = jobs({}, {}, (90.0,), (0.0,), (0, 1), 1.2, 60.0)
    old = [dict(r, format=FORMAT - 1) for r in _fake(js, {p: 30.0 for p in PAIRINGS})]
    with pytest.raises(ValueError, match="another format"):
        summarize(js, old)


def test_a_run_is_the_same_for_the_same_seed_and_the_robots_alone_arrive_without_delay():
    cfg = load_config(None)
    job = {"cfg": cfg, "forage": {}, "angle": 90.0, "offset": 0.2, "leg": 1.2, "limit_s": 60.0, "seed": 3,
           "pairing": "one_yields"}
    a, b = run_crossing(job), run_crossing(dict(job))
    assert a == b, "the same job gave two different runs"
    alone = run_crossing(dict(job, pairing="alone1"))
    assert alone["arrive_s"][1] is None and alone["jammed"] == 0
    assert alone["arrive_s"][0] < 2.4 / 0.22 + 3.0, f"alone, robot 1 took {alone['arrive_s'][0]} s for 2.4 m"


QUIET = ["--set", "config.ir.noise_sd=0", "--set", "config.robot.wheel_speed_noise=0",
         "--set", "config.gripper.force_noise=0"]


def test_head_on_no_pairing_freezes_a_robot_and_passing_side_by_side_costs_little(capsys):
    """The harness's regression test: before stop 24's fix, a robot that read the other robot's fingers as a puck
    froze in an approach the harness cut short every tick, and head-on runs 'jammed' until the limit. Head-on
    with the interference mechanisms, every pairing now arrives; 0.4 m apart the robots pass with little delay."""
    assert main(["forage", "crossings", "--preset", "interference", *QUIET, "--angles", "180", "--offsets", "0,0.4",
                 "--seeds", "2", "--workers", "1", "--quiet", "--json", "--out", ""]) == 0
    res = json.loads(capsys.readouterr().out)
    head_on, side = res["cells"]
    for p, x in head_on["pairings"].items():
        assert x["jammed_runs"] == 0 and x["delay_s"] < 40.0, f"head-on, {p}: {x}"
    assert side["pairings"]["both_go_on"]["delay_s"] < 5.0, side["pairings"]["both_go_on"]
    assert side["verdict"] == "costs" and side["yield_margin_s"] < 0, "0.4 m apart a yield can only cost its stop"
    assert res["params"]["forage"] == preset("interference")["forage"] and res["experiment"] == "crossings"


def test_an_arrived_robot_leaves_the_other_robots_path():
    """At 30 degrees, offset -0.4, robot 2 arrives first and stops 0.08 m from robot 1's path: it is parked in a
    corner, so robot 1 gets through."""
    cfg = load_config(None)
    job = {"cfg": cfg, "forage": {}, "angle": 30.0, "offset": -0.4, "leg": 1.2, "limit_s": 60.0, "seed": 0,
           "pairing": "both_go_on"}
    r = run_crossing(job)
    assert r["jammed"] == 0, f"a robot never arrived: {r}"


def test_a_parked_robot_is_forgotten_by_the_other(monkeypatch):
    """Head-on, robot 2 arrives first; robot 1 must not fire a condition about it afterwards (its last beacon, still
    kept or in flight, would put a ghost where robot 2 stopped)."""
    from robot_nodes.foraging import ForagingController
    fired = []
    fire = ForagingController._fire

    def record(self, t, condition, peer):
        fired.append((self.id, t, condition, peer))
        return fire(self, t, condition, peer)
    monkeypatch.setattr(ForagingController, "_fire", record)
    cfg = load_config(None)
    r = run_crossing({"cfg": cfg, "forage": {}, "angle": 180.0, "offset": 0.0, "leg": 1.2, "limit_s": 60.0, "seed": 0,
                      "pairing": "one_yields"})
    (t1, t2), first = r["arrive_s"], 2 if r["arrive_s"][1] < r["arrive_s"][0] else 1
    gone = t2 if first == 2 else t1
    late = [f for f in fired if f[3] == first and f[1] > gone]
    assert r["jammed"] == 0 and not late, f"conditions about robot {first} after it parked at {gone} s: {late}"


def test_a_robot_parked_on_the_path_beacons_as_stopped_and_only_robot_1_drives(monkeypatch):
    """``parked2``: robot 2 stands at the crossing point with its controller beaconing; robot 1 meets it as a
    stopped agent (never a moving one), gets round it and arrives; robot 2 has no arrival time."""
    from robot_nodes.foraging import ForagingController
    fired = []
    fire = ForagingController._fire

    def record(self, t, condition, peer):
        fired.append((self.id, condition, peer))
        return fire(self, t, condition, peer)
    monkeypatch.setattr(ForagingController, "_fire", record)
    r = run_crossing({"cfg": load_config(None), "forage": preset("interference")["forage"], "angle": 180.0,
                      "offset": 0.0, "leg": 1.2, "limit_s": 60.0, "seed": 0, "pairing": "parked2"})
    about_2 = {c for rid, c, peer in fired if rid == 1 and peer == 2}
    assert r["jammed"] == 0 and r["arrive_s"][1] is None, r
    assert about_2 & {"near_stopped", "too_near_stopped"} and not about_2 & {"near_moving", "too_near_moving"}, \
        f"robot 1's conditions about the parked robot: {sorted(about_2)}"


def test_the_report_shows_the_crossing_table_and_its_heat_map(tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["forage", "crossings", "--angles", "90", "--offsets", "0,0.2", "--seeds", "2", "--workers", "1",
                 "--quiet", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| 90 | +0.20 |" in printed and "crossings.json and crossings.png" in printed
    assert (out / "crossings.png").stat().st_size > 0 and (out / "trials").is_dir(), "the heat map and the run cache"
    assert main(["forage", "report", "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "## The physical premise in two-robot crossings" in report and "![crossings, default](crossings.png)" in report
    assert "| 90 | +0.00 |" in report


def test_a_sweep_of_crossings_gives_one_row_per_variant_and_reports_refused_ones():
    from socbots_tools.forage_crossings import sweep
    from socbots_tools.forage_sweep import format_table, refusal, region, variant_overrides
    grid = {"variants": [{"name": "default"}, {"name": "m half", "set": {"learner.m": 5}},
                         {"name": "latency", "set": {"forage.ir_latency_s": 0.3}},
                         {"name": "too far", "set": {"forage.sigma_interfere": 2.0}}]}
    prepared = [(v, *(variant_overrides(v)[::2] if refusal(v) is None else ({}, {})), refusal(v))
                for v in grid["variants"]]
    out = sweep(prepared, seeds=(0, 1), angles=(180.0,), offsets=(0.0, 0.3), workers=1, progress=False)
    rows = {r["variant"]: r for r in out["rows"]}
    assert set(rows) == {"default", "m half", "latency"} and "too far" in out["invalid"]
    assert rows["m half"]["margins"] == rows["default"]["margins"], "a learner value changed a crossing"
    assert rows["latency"]["margins"] != rows["default"]["margins"], "the IR latency changed no crossing"
    assert all(r["cells"] == 2 and len(r["margins"]) == 2 for r in rows.values())
    out["measure"] = "crossings"
    assert "| latency |" in format_table(out)
    reg = region(out)
    assert sorted(reg["holds"] + reg["fails"]) == ["default", "latency", "m half"]
    assert all((v in reg["holds"]) == (rows[v]["yield_pays_in"] > rows[v]["yield_costs_in"]) for v in rows)


def test_a_config_file_with_pucks_runs_and_says_its_pucks_are_not_used(tmp_path, capsys):
    run = ["forage", "crossings", "--angles", "90", "--offsets", "0", "--seeds", "2", "--workers", "1", "--quiet",
           "--json", "--out", ""]
    plain, pucks = tmp_path / "arena.json", tmp_path / "arena_pucks.json"
    plain.write_text(json.dumps({"arena": {"width": 4.5}}))
    pucks.write_text(json.dumps({"pucks": {"count": 12}}))
    assert main(run + ["--config", str(plain)]) == 0
    assert "not used" not in capsys.readouterr().err, "a file without pucks drew the note"
    assert main(run + ["--config", str(pucks)]) == 0
    err = capsys.readouterr().err
    assert f"the pucks section of {pucks} is not used" in err, err
