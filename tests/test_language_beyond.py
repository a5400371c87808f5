"""Beyond the paper (issue 15): bootstrapped troupes and a compositional language, headless.

Plain reference loops against the numba kernels run for run, the CLI's JSON shapes, and what the
experiments must show on small cases."""
import json

import pytest

from learner_nodes import language_bootstrap as lb
from learner_nodes.language import Config, run_plain

BOOT_CFGS = [Config(), Config(leader="separate", ties="last", inputs="bag", cap=3000),
             Config(prior="untried", criterion="counts", count_verification=True, cap=400)]


@pytest.mark.parametrize("cfg", BOOT_CFGS, ids=["default", "separate-last-bag", "untried-counts-vc-capped"])
@pytest.mark.parametrize("k,members,pairs_first", [(2, 3, 2), (3, 4, 2), (3, 4, 3), (4, 5, 2)])
def test_bootstrap_kernel_equals_plain(cfg, k, members, pairs_first):
    for sch in lb.SCHEDULES:
        a = lb.bootstrap_cell(k, members, 6, 7, cfg, pairs_first, sch, "plain")
        b = lb.bootstrap_cell(k, members, 6, 7, cfg, pairs_first, sch, "numba")
        assert a == b, f"{sch}: plain {a} numba kernel {b}"


@pytest.mark.parametrize("cfg", BOOT_CFGS[:2], ids=["default", "separate-last-bag"])
@pytest.mark.parametrize("k,members", [(2, 3), (3, 3), (3, 4)])
def test_scratch_and_replacement_kernel_equals_plain_and_scratch_is_the_table(cfg, k, members):
    a = lb.scratch_cell(k, members, 6, 5, cfg, "plain")
    b = lb.scratch_cell(k, members, 6, 5, cfg, "numba")
    assert a == b, f"plain {a} numba kernel {b}"
    table = run_plain(k, members, 6, 5, cfg)
    assert [r.scratch for r in a] == table, "scratch runs must be the `language table` runs"
    assert all(r.replace_follower is not None for r in a if r.scratch.converged), "a replacement did not reconverge"


def test_bootstrap_phases_add_up_and_schedules_agree_with_one_newcomer():
    cfg = Config()
    one = lb.bootstrap_cell(3, 3, 10, 0, cfg, 2, "one-at-a-time", "plain")
    allr = lb.bootstrap_cell(3, 3, 10, 0, cfg, 2, "all-at-once", "plain")
    assert one == allr, "with a single newcomer both schedules are the same run"
    for r in lb.bootstrap_cell(2, 5, 10, 0, cfg, 2, "one-at-a-time", "plain"):
        assert r.converged and len(r.phases) == 4
        # each phase's tracker excludes its k = 2 final verification iterations; all but the last are counted
        assert r.iterations == sum(r.phases) + 2 * (len(r.phases) - 1) and r.executed == r.iterations + 2


def test_bootstrap_rejects_nobody_joining():
    with pytest.raises(ValueError, match="pairs_first"):
        lb.bootstrap_cell(2, 3, 1, 0, Config(), pairs_first=3)
    with pytest.raises(ValueError, match="schedule"):
        lb.join_groups(4, 2, "sometimes")


def test_speedup_interval_brackets_ratio():
    s = lb.speedup([100, 120, 80, 110], [10, 12, 9, None])
    assert s["ratio_of_means"] == pytest.approx(102.5 / (31 / 3))
    assert s["ci95"][0] <= s["ratio_of_means"] <= s["ci95"][1]
    assert lb.speedup([None], [1]) is None


def _cli(capsys, *args):
    from socbots_tools.cli import main
    rc = main(["language", *args])
    out = capsys.readouterr().out
    assert rc == 0, f"socbots language {' '.join(args)} exited {rc}"
    return json.loads(out)


def test_bootstrap_cli_json_shape_and_speedup(capsys):
    obj = _cli(capsys, "bootstrap", "--members", "4", "--sizes", "2,3", "--runs", "20", "--json", "--quiet")
    assert set(obj["sizes"]) == {"2", "3"}
    for k, cell in obj["sizes"].items():
        for case in ("scratch", "one-at-a-time", "all-at-once", "replace_follower", "replace_leader"):
            assert {"mean", "min", "max", "not_converged"} <= set(cell[case]), f"size {k} {case}: keys {set(cell[case])}"
            assert cell[case]["not_converged"] == 0, f"size {k} {case}: runs did not converge"
        assert cell["one-at-a-time"]["speedup"]["ratio_of_means"] > 1, f"size {k}: bootstrapping was not faster"
    assert obj["sizes"]["3"]["one-at-a-time"]["phases"].keys() == {"pair", "join_1", "join_2"}
    plain = _cli(capsys, "bootstrap", "--members", "4", "--sizes", "3", "--runs", "20", "--json", "--quiet",
                 "--impl", "plain", "--schedule", "all-at-once")
    assert plain["sizes"]["3"]["all-at-once"]["iterations"] == obj["sizes"]["3"]["all-at-once"]["iterations"]
    assert "one-at-a-time" not in plain["sizes"]["3"]


# ---------------------------------------------------------------- compositional language
from learner_nodes import language_compose as lc  # noqa: E402

COMPOSE_CFGS = [Config(), Config(ties="last", inputs="bag", prior="half", cap=3000),
                Config(prior="untried", criterion="counts", count_verification=True, z=0.5, cap=500)]


@pytest.mark.parametrize("cfg", COMPOSE_CFGS, ids=["default", "last-bag-half", "untried-counts-vc-capped"])
@pytest.mark.parametrize("comps,members", [((2, 2), 2), ((4, 3), 2), ((3, 2), 3), ((5, 4), 2), ((2, 3, 2), 2)])
def test_compose_kernel_equals_plain(cfg, comps, members):
    held = [lc.flat_index(c, comps) for c in lc.diagonal_holdout(comps, 2)]
    for ho in ([], held):
        a = lc.compose_cell(comps, members, 6, 3, cfg, ho, "plain")
        b = lc.compose_cell(comps, members, 6, 3, cfg, ho, "numba")
        assert a == b, f"held out {ho}: plain {a} numba kernel {b}"


@pytest.mark.parametrize("cfg", COMPOSE_CFGS[:2], ids=["default", "last-bag-half"])
@pytest.mark.parametrize("k,members", [(3, 2), (4, 3), (18, 2)])
def test_one_component_is_the_flat_language_of_language_py(cfg, k, members):
    cfg = Config(**{**cfg.as_dict(), "cap": 3000})
    ref = run_plain(k, members, 5, 9, cfg)
    for impl in ("plain", "numba"):
        got = lc.compose_cell((k,), members, 5, 9, cfg, impl=impl)
        assert [(r.converged, r.iterations, r.executed) for r in got] == \
               [(r.converged, r.iterations, r.executed) for r in ref], f"{impl}: differs from language.run_plain"


def test_holdout_choice_and_table_entries():
    assert lc.diagonal_holdout((4, 3), 4) == [(0, 0), (1, 1), (2, 2), (3, 0)]
    with pytest.raises(ValueError, match="unheard"):
        lc.diagonal_holdout((2, 2), 3)  # (0,0),(1,1) and (0,1): direction 0 is never heard
    assert lc.table_entries((4, 3), 2) == {"leader": 64 + 27, "per_follower": 16 + 9, "total": 116}
    assert lc.table_entries((12,), 3)["total"] == 12 ** 3 + 2 * 12 ** 2
    with pytest.raises(ValueError, match="separate"):
        lc.compose_cell((2, 2), 2, 1, 0, Config(leader="separate"))


def test_compose_cli_json_shape_and_generalisation(capsys):
    obj = _cli(capsys, "compose", "--directions", "3", "--speeds", "2", "--runs", "12", "--json", "--quiet")
    for name in ("compositional", "flat"):
        assert {"mean", "not_converged", "table_entries"} <= set(obj[name]), f"{name}: keys {set(obj[name])}"
        assert obj[name]["not_converged"] == 0, f"{name}: runs did not converge"
    assert obj["compositional"]["mean"] < obj["flat"]["mean"], "per-word learning was not faster than the flat language"
    assert obj["compositional"]["table_entries"]["total"] < obj["flat"]["table_entries"]["total"]
    assert obj["holdout"]["combinations"] == [[0, 0], [1, 1], [2, 0]]
    assert obj["unseen_understood_fraction"] > obj["holdout"]["flat"]["unseen_understood_fraction"], \
        "the compositional troupe must understand unseen utterances more often than the flat one"
    plain = _cli(capsys, "compose", "--directions", "3", "--speeds", "2", "--runs", "12", "--json", "--quiet",
                 "--impl", "plain", "--holdout", "0", "--scale", "2x2")
    assert plain["compositional"]["iterations"] == obj["compositional"]["iterations"]
    assert plain["unseen_understood_fraction"] is None and "holdout" not in plain
    assert plain["scaling"]["2x2"]["actions"] == 4 and plain["scaling"]["2x2"]["flat"]["not_converged"] == 0


def test_words_layout_carries_an_utterance_in_one_packet():
    from msgs_json import radio
    data = radio.pack("words", 3, direction=3, speed=2, iteration=300 % 256)
    assert len(data) == radio.PACKET_BYTES
    assert radio.unpack(data) == ("words", 3, {"direction": 3, "speed": 2, "iteration": 44})
    assert "| words (type 6) | 0 | header |" in radio.layouts_table()
    with pytest.raises(radio.RadioPacketError):
        radio.pack("words", 3, direction=256, speed=0, iteration=0)


@pytest.mark.parametrize("cue", [0, 1], ids=["direction", "speed"])
@pytest.mark.parametrize("comps", [(3, 2), (6,)], ids=["compositional", "flat"])
def test_follower_cue_kernel_equals_plain(comps, cue):
    cues = [c[cue] for c in lc.combinations((3, 2))]
    held = [lc.flat_index(c, (3, 2)) for c in lc.diagonal_holdout((3, 2), 3)]
    cfg = Config(cap=1500)
    for ho in ([], held):
        a = lc.compose_cell(comps, 2, 6, 3, cfg, ho, "plain", cues=cues)
        b = lc.compose_cell(comps, 2, 6, 3, cfg, ho, "numba", cues=cues)
        assert a == b, f"held out {ho}: plain {a} numba kernel {b}"
        if ho:
            assert any(r.probes is not None for r in a), "no run converged, so the held-out probes went untested"
    assert lc.table_entries(comps, 2, 2 if cue else 3)["per_follower"] == sum(k * k for k in comps) * (2 if cue else 3)


def test_a_single_valued_cue_changes_nothing():
    a = lc.compose_cell((3, 2), 2, 6, 1, Config(), impl="numba")
    b = lc.compose_cell((3, 2), 2, 6, 1, Config(), impl="numba", cues=[0] * 6)
    assert a == b
    with pytest.raises(ValueError, match="cue"):
        lc.compose_cell((3, 2), 2, 1, 1, Config(), cues=[0, 1])
