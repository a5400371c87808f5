"""A robot's answer to a lockstep tick: its cmd_vel, a ``geometry_msgs/TwistStamped`` stamped with the tick.

A lockstep simulator steps once every robot has answered the tick's sensor bundle, and its start-up handshake
repeats the first tick's bundle until every robot has answered. The answer's ``header.stamp`` is the bundle's
``stamp``, so the simulator takes an answer only for the tick it is waiting on: a second answer to one bundle
(a handshake repeat answered again) is a duplicate, and an answer that comes after the simulator went on is
stale; both are counted and dropped, never taken for the next tick's. A repeat is therefore always answered
again: had the first answer gone out before the simulator's subscription matched (a recorder's or a viewer's
may have matched first), it was lost, and the simulator is waiting for it. Every robot kind answers through this
class.
"""
from __future__ import annotations

from geometry_msgs.msg import Twist, TwistStamped
from std_msgs.msg import UInt32

from msgs_json import qos, topics
from msgs_json.conversions import base_frame, stamp as to_stamp


class LockstepAnswer:
    """Publishes a robot's cmd_vel answers on ``publisher``, each stamped with the tick it answers."""

    def __init__(self, publisher, robot_id: int):
        self.publisher = publisher
        self.last = TwistStamped()
        self.last.header.frame_id = base_frame(robot_id)
        self.unstampable = 0  # bundle stamps a builtin_interfaces/Time cannot hold (answered with the last stamp)
        self.last_tick: tuple[int, float] | None = None  # the (seq, stamp) of the last bundle seen by is_repeat
        self.epoch: int | None = None  # the simulator's /sim/epoch id, once watch_epoch has heard it

    def is_repeat(self, seq: int, stamp: float) -> bool:
        """Whether a bundle is the last one again (the handshake's repeat); otherwise it becomes the last one."""
        tick = (int(seq), float(stamp))
        if tick == self.last_tick:
            return True
        self.last_tick = tick
        return False

    def forget(self) -> None:
        """A new simulator: its first bundle is new, even if it looks like the last one of the old simulator."""
        self.last_tick = None

    def watch_epoch(self, node) -> None:
        """Forget the last bundle whenever ``/sim/epoch`` changes (a restarted simulator)."""
        node.create_subscription(UInt32, topics.SIM_EPOCH, self._on_epoch, qos.LATCHED)

    def _on_epoch(self, msg: UInt32) -> None:
        if self.epoch is not None and int(msg.data) != self.epoch:
            self.forget()
        self.epoch = int(msg.data)

    def send(self, tw: Twist, stamp: float | None = None) -> None:
        """Answer the bundle stamped ``stamp`` (None: the last one again, e.g. after a bundle that did not decode,
        which the simulator then drops as a duplicate or stale answer)."""
        m = TwistStamped()
        m.header.frame_id = self.last.header.frame_id
        m.header.stamp = self.last.header.stamp
        if stamp is not None:
            try:
                t = to_stamp(float(stamp))
            except (OverflowError, ValueError):  # NaN, infinity
                t = None
            if t is not None and -2**31 <= t.sec < 2**31:
                m.header.stamp = t
            else:  # a schema-valid stamp like 1e308: no simulator sends it
                self.unstampable += 1
        m.twist = tw
        self.last = m
        self.publisher.publish(m)

    def repeat(self) -> None:
        """Answer a repeat of the last bundle again (the simulator drops it if the first answer came)."""
        self.publisher.publish(self.last)
