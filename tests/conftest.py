"""Test session set-up: DDS on loopback, and a ROS_DOMAIN_ID of this session's own.

The domain id is taken from 101..199 by holding an exclusive lock file, so two
sessions (or pytest-xdist workers) on one machine never share a domain.
SOCBOTS_TEST_DOMAIN_ID overrides the choice.
"""
from __future__ import annotations

import fcntl
import os
import tempfile

import pytest

from msgs_json.rosenv import clean_stale_fastdds_shm, ensure_local_dds

ensure_local_dds()
_LOCK = None


def _claim_domain() -> int:
    global _LOCK
    if os.environ.get("SOCBOTS_TEST_DOMAIN_ID"):
        return int(os.environ["SOCBOTS_TEST_DOMAIN_ID"])
    start = 101 + os.getpid() % 99
    for k in range(99):
        dom = 101 + (start - 101 + k) % 99
        f = open(os.path.join(tempfile.gettempdir(), f"socbots-ros-domain-{dom}.lock"), "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _LOCK = f  # held until the session ends
        return dom
    raise RuntimeError("no free ROS_DOMAIN_ID in 101..199 for this test session")


os.environ["ROS_DOMAIN_ID"] = str(_claim_domain())
clean_stale_fastdds_shm()  # what killed test graphs left in /dev/shm (only segments no live process holds)


@pytest.fixture
def context():
    """An rclpy Context of the test's own, for nodes built in process (they pass context= on to Node)."""
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def ros():
    """A RosHarness on its own Context, closed in order after the test."""
    from graph import RosHarness
    h = RosHarness()
    yield h
    h.close()


@pytest.fixture
def procs():
    """Start child processes with procs.start(argv); all are stopped after the test."""
    from graph import Proc
    started: list[Proc] = []

    class Starter(list):
        def start(self, argv, name=None, env=None):
            p = Proc(argv, name=name, env=env)
            started.append(p)
            self.append(p)
            return p
    s = Starter()
    yield s
    for p in reversed(started):
        p.stop()
