"""Checkpoints that are refused when they are not this learner's, kept aside under new names, and saves that
never crash a learner node."""
import json

import numpy as np
from rclpy.parameter import Parameter

from learner_nodes import checkpoint
from learner_nodes.social_learner_node import ForageLearnerNode


def _learned_node(context, path, robot=1, kind="A_dov", **kw):
    node = ForageLearnerNode(robot, kind, rng=np.random.default_rng(1), checkpoint=str(path), context=context, **kw)
    for i in range(30):
        b = node.learner.choose("too_near_moving", float(i))
        node.learner.reinforce("too_near_moving", b, "direct", 1, float(i))
    return node


def test_checkpoint_carries_robot_algorithm_params_hash_and_schema_version(context, tmp_path):
    path = tmp_path / "r1.json"
    node = _learned_node(context, path)
    node.destroy_node()
    stamp = json.loads(path.read_text())["checkpoint"]
    assert stamp == {"schema_version": checkpoint.SCHEMA_VERSION, "robot": 1, "algorithm": "A_dov",
                     "params_hash": node.params_hash}, stamp


def test_another_robots_checkpoint_is_refused_and_kept_intact(context, tmp_path):
    path = tmp_path / "r.json"
    _learned_node(context, path, robot=1).destroy_node()
    original = path.read_text()
    node = ForageLearnerNode(3, "A_dov", checkpoint=str(path), context=context)
    try:
        assert not np.any(node.learner.matrix), "robot 3 took over robot 1's matrix"
        assert (tmp_path / "r.json.refused").read_text() == original, "robot 1's checkpoint was not kept intact"
    finally:
        node.destroy_node()
    assert json.loads(path.read_text())["checkpoint"]["robot"] == 3  # robot 3 now writes its own


def test_another_algorithms_checkpoint_is_refused(context, tmp_path):
    path = tmp_path / "r.json"
    _learned_node(context, path, kind="A_d").destroy_node()
    original = path.read_text()
    node = ForageLearnerNode(1, "A_dov", checkpoint=str(path), context=context)
    try:
        assert not np.any(node.learner.matrix), "an A_d checkpoint was resumed by an A_dov learner"
        assert (tmp_path / "r.json.refused").read_text() == original
    finally:
        node.destroy_node()


def test_a_second_unreadable_checkpoint_never_replaces_the_first_copy(context, tmp_path):
    path = tmp_path / "bad.json"
    for text in ('{"torn": ', '{"torn again": '):
        path.write_text(text)
        ForageLearnerNode(1, "A_d", checkpoint=str(path), context=context).destroy_node()
        path.unlink()
    assert (tmp_path / "bad.json.unreadable").read_text() == '{"torn": ', "the first unreadable copy was overwritten"
    assert (tmp_path / "bad.json.unreadable.1").read_text() == '{"torn again": ', "the second copy was not kept"


def test_force_fresh_starts_over_and_keeps_the_old_file(context, tmp_path):
    path = tmp_path / "r.json"
    _learned_node(context, path).destroy_node()
    original = path.read_text()
    node = ForageLearnerNode(1, "A_dov", checkpoint=str(path), force_fresh=True, context=context)
    try:
        assert not np.any(node.learner.matrix), "--force-fresh resumed the matrix"
        assert (tmp_path / "r.json.previous").read_text() == original
    finally:
        node.destroy_node()


def test_matching_checkpoint_with_other_parameters_resumes(context, tmp_path):
    path = tmp_path / "r.json"
    first = _learned_node(context, path)
    before = first.learner.matrix.copy()
    first.destroy_node()
    node = ForageLearnerNode(1, "A_dov", checkpoint=str(path), context=context,
                             parameter_overrides=[Parameter("m", value=12)])
    try:
        assert np.array_equal(node.learner.matrix, before), "a parameter change lost the matrix"
    finally:
        node.destroy_node()


class _Log:
    def __init__(self):
        self.errors, self.infos = [], []

    def error(self, m):
        self.errors.append(m)

    def info(self, m):
        self.infos.append(m)


def test_failed_saves_are_logged_once_retried_and_never_raise(tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the checkpoint folder should be")
    log = _Log()
    w = checkpoint.Writer(str(blocker / "r.json"), log)
    state = {"robot": 1, "stamp": 1.0, "algorithm": "x", "matrix": []}
    assert not w.save(state) and not w.save(state) and not w.save(state)
    assert len(log.errors) == 1 and "cannot write checkpoint" in log.errors[0], log.errors
    assert w.failures == 3
    blocker.unlink()  # the folder can be made now: the next save retries and succeeds
    assert w.save(state), "the save was not retried"
    assert json.loads((blocker / "r.json").read_text())["stamp"] == 1.0
    assert log.infos and "written again after 3" in log.infos[0], log.infos


def test_a_node_whose_checkpoint_folder_cannot_be_made_keeps_learning(context, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    node = _learned_node(context, blocker / "sub" / "r.json")
    try:
        node.publish_state()
        assert node.writer.failures >= 1 and np.any(node.learner.matrix)
    finally:
        node.destroy_node()  # the final save fails too, without raising


def test_a_troupe_leaders_checkpoint_is_refused_by_a_follower_and_kept(context, tmp_path):
    from learner_nodes.troupe_learner_node import TroupeLearnerNode
    path = tmp_path / "member.json"
    over = [Parameter("checkpoint", value=str(path))]
    leader = TroupeLearnerNode(1, "leader", context=context, parameter_overrides=over)
    leader.learner.reinforce(0, 1, 1, 1)
    leader.destroy_node()
    original = path.read_text()
    assert json.loads(original)["checkpoint"]["algorithm"] == "interval_estimation/leader"
    follower = TroupeLearnerNode(1, "follower", context=context, parameter_overrides=over)
    try:
        assert follower.updates == 0
        assert (tmp_path / "member.json.refused").read_text() == original, "the leader's tables were not kept aside"
    finally:
        follower.destroy_node()
