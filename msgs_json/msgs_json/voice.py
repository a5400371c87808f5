"""One voice per robot: the simulator takes a robot's commands from one process at a time. No ROS.

The first process to send a robot cmd_vel, gripper or radio becomes its voice (for the simulator; the
instructor holds the leader's radio to the same rule); what any other sends for
that robot is refused (counted, never a lockstep answer) until the voice has been silent for
``handover_s`` simulated seconds (a robot sends cmd_vel every tick, so only a robot that stopped or died
falls silent), when the next process to speak takes over (a restarted robot).

Senders are told apart by the publisher's participant (:mod:`msgs_json.publisher_gid`); a message whose
sender is unknown (``None``) is taken as is.
"""
from __future__ import annotations

HANDOVER_S = 1.0


class OneVoice:
    def __init__(self, handover_s: float = HANDOVER_S):
        self.handover_s = float(handover_s)
        self.owner: dict[int, bytes] = {}
        self.heard: dict[int, float] = {}

    def admit(self, robot: int, sender: bytes | None, t: float) -> str:
        """'unknown', 'first', 'owner', 'takeover' (all taken) or 'foreign' (refused)."""
        if sender is None:
            return "unknown"
        owner = self.owner.get(robot)
        if owner == sender:
            verdict = "owner"
        elif owner is None:
            verdict = "first"
        elif t - self.heard.get(robot, t) > self.handover_s:
            verdict = "takeover"
        else:
            return "foreign"
        self.owner[robot] = sender
        self.heard[robot] = t
        return verdict
