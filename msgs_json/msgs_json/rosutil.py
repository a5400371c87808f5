"""Small rclpy helpers shared by every node and tool (the only ROS code in msgs_json besides qos).

- :class:`RosSession` and :func:`spin_node`: the ``main()`` shape of ros2/demos (init, build, spin, clean shutdown),
  the one lifecycle of every executable and tool.
- :func:`message_class`: a message class from its type name, e.g. ``std_msgs/msg/String``.
- :func:`message_to_dict`: a message as plain Python data (rosidl_runtime_py is not installable here).
- :func:`qos_for_subscribing`: a QoS compatible with a topic's current publishers, as ``ros2 topic echo`` picks it.
"""
from __future__ import annotations

import array
import importlib
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any


import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


def message_class(type_name: str):
    """``pkg/msg/Name`` (or ``pkg/Name``) -> the Python message class."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"not a message type name: {type_name!r}")
    pkg, kind, name = parts
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise ValueError(f"message type {type_name} is not installed here") from None


def message_to_dict(msg: Any) -> Any:
    """Recursively convert a message to dicts, lists and scalars (field order kept)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: message_to_dict(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (bytes, bytearray)):
        return list(msg)
    if isinstance(msg, array.array):
        return msg.tolist()
    if hasattr(msg, "tolist"):  # numpy arrays
        return msg.tolist()
    if isinstance(msg, (list, tuple)):
        return [message_to_dict(m) for m in msg]
    return msg


def qos_for_subscribing(node, topic: str, depth: int = 10) -> QoSProfile:
    """RELIABLE unless some publisher is BEST_EFFORT; TRANSIENT_LOCAL if every publisher is."""
    infos = node.get_publishers_info_by_topic(topic)
    reliability = ReliabilityPolicy.RELIABLE
    durability = DurabilityPolicy.VOLATILE
    if infos:
        if any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
            reliability = ReliabilityPolicy.BEST_EFFORT
        if all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
            durability = DurabilityPolicy.TRANSIENT_LOCAL
    return QoSProfile(depth=depth, reliability=reliability, durability=durability)


def quiet_events():
    """(publisher, subscription) event callbacks without rclpy's default QoS-event handlers.

    Each default handler is one more entity in every wait set; a node with dozens of
    endpoints that spins thousands of times a second (the simulator) pays for them on
    every spin. Incompatible QoS is then not logged for those endpoints.
    """
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
    return (PublisherEventCallbacks(use_default_callbacks=False),
            SubscriptionEventCallbacks(use_default_callbacks=False))


def ros_args_with_defaults(args: Sequence[str] | None, defaults: dict | None = None) -> list[str]:
    """``--ros-args -p k:=v ...`` for ``defaults``, then the user's ``args``: rcl applies ``-p`` and
    ``--params-file`` in command-line order, so whatever the user gives wins over these defaults."""
    out: list[str] = []
    if defaults:
        out.append("--ros-args")
        for k, v in defaults.items():
            out += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
    return out + list(args or [])


WAKE_PERIOD_S = 0.5  # wall seconds
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class SignalHold:
    """Takes note of SIGINT and SIGTERM from its making until ``release()``, and with ``stop_in_main_thread``
    after it as well: the process's own main thread then acts on them (:func:`spin_node`'s stop timer).

    A process's nodes are in the ROS graph as soon as each is made, so a supervisor can see a robot's learner
    and stop it while its factory is still building the rest. Had the stop come then, rclpy's handler had shut
    the context down under the build, or the KeyboardInterrupt had ended it, and the nodes built so far were
    never added to the session: never destroyed, so the learner never saved its checkpoint. Held, the stop
    comes once every node is in the session, whose close() destroys them. A signal mask cannot do this: threads
    made before it (numpy's) would take the signal, and Python raises the KeyboardInterrupt in the main thread
    anyway. Builds do not wait for anything (waits belong in the spin), so a stop is held for a moment only.

    After ``release()`` a stop goes one of two ways. With ``stop_in_main_thread`` the handlers stay Python's,
    which run in the main thread between two bytecodes and only take note; the session shuts its context down
    from a timer callback of its own executor, in that same thread, and then destroys its nodes. rclpy's
    handlers instead shut every context down from a thread of their own, at once, while the main thread goes on
    (it wakes, leaves the spin and destroys the nodes): a troupe leader stopped that way once died of a
    segmentation fault in another thread while its nodes were being destroyed, under a loaded machine. A handler
    that took the context's lock itself could deadlock the thread it interrupted (rclpy's Context.ok() holds
    that lock), so it only takes note. Outside the main thread, where Python cannot set signal handlers, it
    holds nothing, and rclpy's handlers are installed.
    """

    def __init__(self, signals=STOP_SIGNALS):
        self.noted: list[int] = []
        self._old: dict = {}
        self._released = False
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._note) for s in signals}

    def _note(self, signum, frame):
        self.noted.append(signum)

    def release(self, rclpy_handlers: bool = True, stop_in_main_thread: bool = False) -> None:
        """End the hold. ``stop_in_main_thread`` (main thread only): keep taking note, for the caller to act on
        ``noted``. Else put the handlers back, install rclpy's (``rclpy_handlers``), and deliver the first signal
        noted through them, as if it had come just then. Only the first call does anything."""
        if self._released:
            return
        self._released = True
        if stop_in_main_thread and self._old:
            return  # the handlers stay _note
        self.restore()
        if rclpy_handlers:
            from rclpy.signals import SignalHandlerOptions, install_signal_handlers
            install_signal_handlers(SignalHandlerOptions.ALL)  # what rclpy.init installs, as it installs it
        if self.noted:
            signal.raise_signal(self.noted[0])

    def restore(self) -> None:
        """The handlers the process had before the hold, back (by release(), or after a session that stopped in
        its main thread). Only the first call does anything."""
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old = {}


def acknowledged(pub, timeout_s: float, logger) -> bool:
    """Whether every reliable subscriber of ``pub`` (the simulator) has acknowledged what it published, within
    ``timeout_s`` of wall time; warns, throttled, if not. DDS orders no messages across topics: what goes out
    with a lockstep answer must have arrived before the answer does."""
    from rclpy.duration import Duration
    if pub.wait_for_all_acked(Duration(seconds=timeout_s)):
        return True
    logger.warn(f"{pub.topic_name}: not acknowledged within {timeout_s:g} s", throttle_duration_sec=1.0)
    return False


def stopped_by_signal(context=None) -> bool:
    """Whether a RuntimeError out of an executor means only that the process was stopped: a context shut down
    from another thread (rclpy's signal handlers, where a process uses them; any other thread) while an executor
    makes its wait set makes it raise RCLError (a RuntimeError) instead of ExternalShutdownException
    (ros2/rclpy#398, ros2/ros2cli#854). Then the context is no longer ok. A wait set made just *before* that
    shutdown waits forever (the wake-up came earlier), so spin_node also runs a wall-clock timer every
    WAKE_PERIOD_S: the executor then finds the context shut down and stops. spin_node's own stop (SignalHold)
    shuts the context down from that timer, in the executor's thread."""
    return not rclpy.ok(context=context)


class RosSession:
    """The one lifecycle of everything here that talks ROS (the ros2/demos ``main()`` shape, as an object).

    ``open()``: ``rclpy.init`` on the default context, or on a context of its own (``own_context``: a
    process that holds ROS beside other work, such as ``socbots run``'s monitor); ``add()`` nodes to its
    executor; ``close()``: shut the executor down, destroy the nodes, ``try_shutdown`` the context. Used as a
    ``with`` block it closes on every exit and swallows what only means "stopped": Ctrl-C, an external
    shutdown, and the RuntimeError a signal can raise inside the executor (see :func:`stopped_by_signal`).
    ``signals=False`` installs no rclpy signal handler (Ctrl-C stays the caller's KeyboardInterrupt).
    """

    def __init__(self, args: Sequence[str] | None = None, defaults: dict | None = None, own_context: bool = False,
                 signals: bool = True, executor: Callable[..., Any] | None = None):
        self.args = [sys.argv[0], *ros_args_with_defaults(args, defaults)]
        self.own_context = own_context
        self.signals = signals
        self._make_executor = executor or SingleThreadedExecutor
        self.context = None
        self.executor = None
        self.nodes: list = []

    def open(self) -> "RosSession":
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions
        ctx = Context() if self.own_context else None
        kw = {} if self.signals else {"signal_handler_options": SignalHandlerOptions.NO}
        rclpy.init(args=self.args, context=ctx, **kw)
        self.context = ctx or rclpy.get_default_context()
        self.executor = self._make_executor(context=self.context)
        return self

    def add(self, built):
        """Add a node or a list of nodes; returns what it was given."""
        for n in (list(built) if isinstance(built, (list, tuple)) else [built]):
            self.nodes.append(n)
            self.executor.add_node(n)
        return built

    def ok(self) -> bool:
        return self.context is not None and self.context.ok()

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown()
        for n in self.nodes:  # in the order added: a robot's behaviour node goes before the learner node it calls
            n.destroy_node()
        self.nodes = []
        if self.context is not None:
            rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> "RosSession":
        return self.open()

    def __exit__(self, kind, exc, tb) -> bool:
        # decided before close(): afterwards the context is never ok
        stopped = kind is not None and (issubclass(kind, (KeyboardInterrupt, ExternalShutdownException)) or (
            issubclass(kind, RuntimeError) and not self.ok()))
        self.close()
        return stopped


def spin_node(factory: Callable[..., Any], args: Sequence[str] | None = None, defaults: dict | None = None,
              prog: str | None = None, executor: Callable[..., Any] | None = None,
              spin: Callable[[RosSession], None] | None = None, errors: tuple = ()) -> int:
    """A process's ``main()``: init; build the node(s); spin; stop on Ctrl-C or external shutdown; destroy;
    try_shutdown (a :class:`RosSession`).

    ``factory`` returns one node or a list of nodes (a robot process holds several).
    ``args`` are the ``--ros-args ...`` arguments, passed to rclpy as ``ros2 run`` passes them;
    ``defaults`` are parameter defaults for every node of the process (e.g. use_sim_time) that the
    command line and params files override. ``spin`` replaces ``executor.spin()`` (the simulator's own
    loop); a node that is done shuts its context down and the spin returns. A bad parameter value, or one of
    ``errors``, ends the process with a one-line message and exit status 2.
    """
    from msgs_json.params import ParameterError
    held = SignalHold()  # a stop while rclpy starts and the nodes are built comes once they are in the session
    try:
        with RosSession(args, defaults, executor=executor, signals=False) as session:  # no rclpy handlers: see below
            try:
                session.add(factory())
            except (ParameterError, *errors) as exc:
                print(f"{prog or sys.argv[0]}: {exc}", file=sys.stderr)
                return 2
            finally:
                held.release(stop_in_main_thread=True)
            if session.nodes:
                # a stop (SIGINT, SIGTERM) is acted on here, in the main thread (SignalHold): this wall-clock timer
                # shuts the context down from the executor, and the spin returns. Held in the build, it is
                # acted on at once. The timer also wakes a wait set made just before the context went down
                # (stopped_by_signal).
                from rclpy.clock import Clock, ClockType
                stop = _stop_on_signal(held, session)
                session.nodes[0].create_timer(WAKE_PERIOD_S, stop, clock=Clock(clock_type=ClockType.STEADY_TIME))
                stop()
            if spin is not None:
                spin(session)
            else:
                session.executor.spin()
    finally:
        held.release(rclpy_handlers=False)  # rclpy.init failed: the process's own handlers back (else a no-op)
        held.restore()
    return 0


def _stop_on_signal(held: SignalHold, session: RosSession) -> Callable[[], None]:
    """A timer callback that shuts ``session``'s context down once ``held`` has noted a stop signal."""
    def stop() -> None:
        if held.noted and session.ok():
            rclpy.try_shutdown(context=session.context)
    return stop
