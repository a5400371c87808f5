"""A robot's answer to a lockstep tick: its cmd_vel, sent once per sensor bundle.

A lockstep simulator steps once every robot has answered the tick's bundle, and its start-up handshake repeats the
first tick's bundle until every robot has answered. A cmd_vel carries no tick, so a second answer to one bundle
would count, in the simulator, as the answer to the next tick: the simulator would step without the robot's real
answer, the robot would run a tick behind, and the graph run would leave the headless run with the same seed. An
answer published while the simulator's cmd_vel subscription was matched is delivered (reliable QoS), so only an
answer that went out unmatched is sent again. Every robot kind answers through this class.
"""
from __future__ import annotations

from geometry_msgs.msg import Twist
from std_msgs.msg import UInt32

from msgs_json import qos, topics


class LockstepAnswer:
    """Publishes a robot's cmd_vel answers on ``publisher`` and re-sends one only if it may have been lost."""

    def __init__(self, publisher):
        self.publisher = publisher
        self.last = Twist()
        self.matched = False  # whether a subscription was matched when the last answer went out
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

    def send(self, tw: Twist) -> None:
        """Answer a new bundle."""
        self.last = tw
        self.matched = self.publisher.get_subscription_count() > 0
        self.publisher.publish(tw)

    def repeat(self) -> None:
        """Answer a repeat of the last bundle: again only if the last answer went out unmatched."""
        if not self.matched:
            self.send(self.last)
