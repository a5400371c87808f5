"""A stop signal is acted on in the process's main thread, between callbacks (msgs_json.rosutil.SignalHold and
spin_node's stop timer), never by a thread of rclpy's shutting the context down under a running callback."""
from __future__ import annotations

import signal
import sys
import textwrap

import pytest

from graph import wait_until
from msgs_json.rosutil import SignalHold

# a process whose one callback takes a second; it says when it starts, and at its end whether the context was
# still up
CHILD = textwrap.dedent("""
    import sys, time
    from rclpy.node import Node
    from msgs_json.rosutil import spin_node

    class Slow(Node):
        def __init__(self):
            super().__init__("slow_callback")
            self.timer = self.create_timer(0.2, self.work)

        def work(self):
            self.timer.cancel()
            print("callback started", flush=True)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:  # a second of work: Python runs signal handlers between its bytecodes
                sum(range(1000))
            print(f"callback ended, context ok: {self.context.ok()}", flush=True)

    sys.exit(spin_node(Slow, []))
""")


def test_signal_hold_keeps_taking_note_after_release_in_the_main_thread_and_restores_the_handler():
    before = signal.getsignal(signal.SIGTERM)
    held = SignalHold()
    try:
        held.release(stop_in_main_thread=True)
        signal.raise_signal(signal.SIGTERM)  # the process would end here with the default handler
        assert held.noted == [signal.SIGTERM], "a SIGTERM after the release was not noted for the main thread"
    finally:
        held.restore()
    assert signal.getsignal(signal.SIGTERM) is before, "restore() did not put the earlier handler back"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_during_a_callback_lets_it_finish_with_the_context_up_then_exits_cleanly(procs, sig):
    p = procs.start([sys.executable, "-c", CHILD], name="slow_callback")
    wait_until(lambda: "callback started" in p.output() or not p.alive(), 30, "the slow callback to start")
    assert p.alive(), p.describe()
    p.kill(sig)
    assert p.wait(15) == 0, f"the process did not exit 0 on {sig.name}\n{p.describe()}"
    assert "callback ended, context ok: True" in p.output(), (
        f"the context was shut down under the running callback (or it never ended)\n{p.describe()}")
