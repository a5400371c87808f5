"""A deep copy of a World is its own world: it steps its own bodies, and copies of one state step identically
(what branching a trial at a decision point rests on)."""
import copy

from sim_bridge.world import World


def _driving_world():
    w = World(n_robots=4, seed=3)
    for r in w.robot_ids:
        w.set_cmd_vel(r, 0.2, 0.3)
    for _ in range(50):
        w.step()
    return w


def _poses(w):
    return {r: tuple(w.ground_truth(r)[k] for k in ("x", "y", "theta")) for r in w.robot_ids}


def test_stepping_a_copy_leaves_the_original_where_it_was():
    w = _driving_world()
    before, t0 = _poses(w), w.time
    c = copy.deepcopy(w)
    for _ in range(100):
        c.step()
    assert _poses(w) == before and w.time == t0, "stepping the copy moved the original's robots"
    assert _poses(c) != before and c.time > t0, "the copy did not move"


def test_two_copies_of_one_state_step_identically_with_identical_sensing():
    w = _driving_world()
    a, b = copy.deepcopy(w), copy.deepcopy(w)
    for i in range(300):
        ta, tb = a.step(), b.step()
        assert ta.sensors == tb.sensors, f"the copies' sensors differ at step {i}"
    assert _poses(a) == _poses(b), "the copies' robots ended in different places"
