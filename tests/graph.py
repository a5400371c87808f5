"""Helpers for multi-process tests over real DDS.

- :func:`wait_until`: poll a predicate with a deadline; the failure names what was missing.
- :class:`Proc`: a child process (a real project executable) with its output kept for failure messages.
- :class:`RosHarness`: an rclpy node on its own Context, spun in a background thread, that
  collects messages and waits for them with deadlines.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

from msgs_json.rosenv import child_env, supervised_child

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
SOCBOTS = str(VENV_BIN / "socbots")


def wait_until(predicate, timeout: float, what: str, interval: float = 0.05):
    """Poll ``predicate`` until it returns a truthy value; fail naming ``what`` at the deadline."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(interval)  # poll


def spin_until(ex, what: str, cond, timeout: float = 20.0) -> None:
    """Spin the executor ``ex`` (nodes built in this process) until ``cond()``; fail naming ``what`` at the
    deadline."""
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"no {what} within {timeout:g} s"
        ex.spin_once(timeout_sec=0.02)


def clock_s(m) -> float:
    """A rosgraph_msgs/Clock message's time, s."""
    return m.clock.sec + m.clock.nanosec * 1e-9


def diag_values(msgs, name):
    """The key/values of the last DiagnosticStatus called ``name`` in ``msgs`` (DiagnosticArrays), or None."""
    for m in reversed(msgs):
        for s in m.status:
            if s.name == name:
                return {kv.key: kv.value for kv in s.values}
    return None


class Proc:
    """A child process whose stdout+stderr go to a temp file, stopped with SIGINT then SIGKILL."""

    def __init__(self, argv: list[str], name: str | None = None, env: dict | None = None, cwd: str | None = None):
        self.name = name or Path(argv[0]).name
        self.log = tempfile.NamedTemporaryFile(prefix=f"socbots-{self.name}-", suffix=".log", delete=False)
        self.argv = argv
        self.popen = subprocess.Popen(argv, stdout=self.log, stderr=subprocess.STDOUT, env=child_env(env),
                                      cwd=cwd or str(REPO), start_new_session=True, preexec_fn=supervised_child())

    def output(self) -> str:
        self.log.flush()
        return Path(self.log.name).read_text(errors="replace")

    def alive(self) -> bool:
        return self.popen.poll() is None

    def describe(self) -> str:
        rc = self.popen.poll()
        state = "running" if rc is None else f"exited with {rc}"
        out = self.output()
        return f"[{self.name} {state}] {' '.join(self.argv)}\n--- output (last 3000 chars) ---\n{out[-3000:]}"

    def wait(self, timeout: float) -> int:
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{self.name} did not exit within {timeout:g} s\n{self.describe()}") from None

    def kill(self, sig=signal.SIGKILL):
        if self.alive():
            os.killpg(self.popen.pid, sig)

    def stop(self, timeout: float = 10.0) -> int | None:
        if self.alive():
            try:
                os.killpg(self.popen.pid, signal.SIGINT)
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(timeout=5)
            except ProcessLookupError:
                pass
        self.log.close()
        return self.popen.returncode


class RosHarness:
    """An rclpy node on its own Context, spinning in a background thread.

    ``subscribe(topic, cls, qos)`` collects every message; ``wait_for(topic, n, timeout)``
    waits for n of them and fails naming the topic and what arrived.
    """

    def __init__(self, name: str = "test_harness", use_sim_time: bool = False):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context,
                                      parameter_overrides=[Parameter("use_sim_time", value=use_sim_time)])
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.messages: dict[str, list] = defaultdict(list)
        self.stamps: dict[str, list[float]] = defaultdict(list)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # context shut down under us
                if self._stop.is_set():
                    return
                raise

    def subscribe(self, topic: str, cls, qos=None):
        from msgs_json import qos as Q

        def cb(msg, topic=topic):
            with self.lock:
                self.messages[topic].append(msg)
                self.stamps[topic].append(time.monotonic())
        return self.node.create_subscription(cls, topic, cb, qos or Q.EVENT)

    def publisher(self, topic: str, cls, qos=None):
        from msgs_json import qos as Q
        return self.node.create_publisher(cls, topic, qos or Q.COMMAND)

    def got(self, topic: str) -> list:
        with self.lock:
            return list(self.messages[topic])

    def wait_for(self, topic: str, n: int = 1, timeout: float = 20.0, procs: list[Proc] = ()):  # noqa: B006
        try:
            wait_until(lambda: len(self.got(topic)) >= n, timeout, f"{n} message(s) on {topic}")
        except AssertionError as exc:
            known = sorted(t for t, _ in self.node.get_topic_names_and_types())
            details = "\n".join(p.describe() for p in procs)
            raise AssertionError(f"{exc}; got {len(self.got(topic))}; topics seen: {known}\n{details}") from None
        return self.got(topic)

    def call(self, srv_type, name: str, request, timeout: float = 20.0, attempt_s: float = 5.0):
        """Call a service of another process (as `ros2 param` / `ros2 service call` do); fail naming it.

        The request is sent again every ``attempt_s`` without an answer (the calls here are idempotent): a server
        that has not yet matched the client's response reader drops its first response ("failed to send response
        (timeout)", Fast DDS), and the client would wait for it forever."""
        import time
        client = self.node.create_client(srv_type, name)
        try:
            wait_until(client.service_is_ready, timeout, f"service {name}")
            deadline, attempts = time.monotonic() + timeout, 0
            while True:
                attempts += 1
                fut = client.call_async(request)
                left = deadline - time.monotonic()
                try:
                    wait_until(fut.done, max(0.05, min(attempt_s, left)), f"an answer from {name}")
                    return fut.result()
                except AssertionError:
                    client.remove_pending_request(fut)
                    if time.monotonic() >= deadline:
                        raise AssertionError(f"no answer from {name} to {attempts} requests in {timeout:g} s") from None
        finally:
            self.node.destroy_client(client)

    def describe_parameters(self, node: str, names: list[str]) -> dict:
        from rcl_interfaces.srv import DescribeParameters
        res = self.call(DescribeParameters, f"{node}/describe_parameters", DescribeParameters.Request(names=names))
        return {d.name: d for d in res.descriptors}

    def get_parameters(self, node: str, names: list[str]) -> dict:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        res = self.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=names))
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}

    def set_parameter(self, node: str, name: str, value):
        """The SetParametersResult of setting ``name`` to ``value`` (typed as given: 5 is an integer)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return self.call(SetParameters, f"{node}/set_parameters", req).results[0]

    def wait_for_subscribers(self, topic: str, n: int = 1, timeout: float = 20.0):
        wait_until(lambda: self.node.count_subscribers(topic) >= n, timeout, f"{n} subscriber(s) on {topic}")

    def close(self):
        import rclpy
        self._stop.set()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
