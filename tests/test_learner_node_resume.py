"""A foraging learner node that is restarted resumes from its checkpoint where it stopped.

The nodes take **kwargs for Node.__init__, so this test gives them a Context of its own.
"""
import json

import numpy as np
from rclpy.parameter import Parameter

from learner_nodes.social_learner_node import ForageLearnerNode


def test_restarted_learner_node_resumes_from_its_checkpoint(context, tmp_path):
    ckpt = tmp_path / "learner_3.json"
    node = ForageLearnerNode(3, "A_dov", rng=np.random.default_rng(7), checkpoint=str(ckpt), context=context,
                             parameter_overrides=[Parameter("alpha", value=0.6), Parameter("beta", value=0.25),
                                                  Parameter("gamma", value=0.15)])
    lrn = node.learner
    assert lrn.params.alpha == 0.6, "a ROS parameter did not reach the learner"
    for i in range(40):  # some experience
        b = lrn.choose("too_near_moving", float(i))
        lrn.reinforce("too_near_moving", b, "direct", 1 if b == "yield" else -1, float(i))
    node.publish_state()
    before = np.array(lrn.matrix)
    node.destroy_node()  # a learner shutting down writes its last state too
    saved = json.loads(ckpt.read_text())
    assert saved["matrix"] == before.tolist()

    again = ForageLearnerNode(3, "A_dov", rng=np.random.default_rng(7), checkpoint=str(ckpt), context=context,
                              parameter_overrides=[Parameter("alpha", value=0.6), Parameter("beta", value=0.25),
                                                   Parameter("gamma", value=0.15)])
    try:
        assert np.array_equal(np.array(again.learner.matrix), before), "the restarted learner lost its matrix"
        # and it goes on with the same random stream it stopped with
        assert again.learner.rng.bit_generator.state == lrn.rng.bit_generator.state
    finally:
        again.destroy_node()


def test_unreadable_checkpoint_starts_fresh_with_an_error(context, tmp_path):
    ckpt = tmp_path / "bad.json"
    ckpt.write_text('{"robot": 1, "matrix": "torn')
    node = ForageLearnerNode(1, "A_d", checkpoint=str(ckpt), context=context)
    try:
        assert not np.any(np.array(node.learner.matrix)), "a torn checkpoint must not be half-loaded"
        assert (tmp_path / "bad.json.unreadable").read_text() == '{"robot": 1, "matrix": "torn', \
            "the unreadable checkpoint was not kept"
    finally:
        node.destroy_node()
