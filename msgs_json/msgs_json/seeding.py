"""One master seed -> every random stream of a foraging trial (headless runner and node graph alike).

Child j of ``SeedSequence(seed)`` is ``SeedSequence(seed, spawn_key=(j,))``: child 0 seeds the
world, children 2i-1 and 2i the controller and the learner of robot i. A robot process can so
derive its own streams from the master seed and its id alone, without knowing the team size.
"""
from __future__ import annotations

import argparse

import numpy as np


def master_seed(text: str) -> int:
    """argparse type of a ``--seed``: SeedSequence takes non-negative integers only (one-line refusal otherwise)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v}")
    return v


def world_seed(seed: int) -> int:
    return int(np.random.SeedSequence(seed, spawn_key=(0,)).generate_state(1)[0])


def robot_seed_sequences(seed: int, robot_id: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """(controller, learner) seed sequences of robot ``robot_id`` (1-based)."""
    return (np.random.SeedSequence(seed, spawn_key=(2 * robot_id - 1,)),
            np.random.SeedSequence(seed, spawn_key=(2 * robot_id,)))
