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

try:  # matplotlib builds its font cache on first use by running fc-list: do that here, not inside a fast-tier test
    import matplotlib.font_manager  # noqa: F401
except ImportError:
    pass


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


# --------------------------------------------------------------------------- tiers
#
# A test that starts processes asks for the `spawns` fixture (directly, or through `procs` or a fixture that
# builds on it) and is then marked `graph` at collection; `scripts/test -m "not graph"` is the fast loop. A test
# that starts a process without asking fails, naming the fixture, so the tiers cannot drift.
PROCESS_FIXTURES = {"spawns"}
def pytest_collection_modifyitems(config, items):
    for item in items:
        if PROCESS_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.graph)


@pytest.fixture(scope="session")
def spawns():
    """Declares that a test (or a fixture) starts processes: the test is marked `graph`."""
    return True


@pytest.fixture(autouse=True)
def _processes_only_where_declared(request, monkeypatch):
    """Outside the graph tier, starting a process fails (monkeypatch puts Popen back after the test)."""
    if PROCESS_FIXTURES & set(request.fixturenames):
        return
    import subprocess

    def refuse(self, args, *a, **kw):
        raise AssertionError(f"{request.node.nodeid} starts a process ({args!r}) but does not ask for the `spawns` "
                             "(or `procs`) fixture, so it would run in the fast tier (`-m \"not graph\"`)")
    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)


@pytest.fixture
def procs(spawns):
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
