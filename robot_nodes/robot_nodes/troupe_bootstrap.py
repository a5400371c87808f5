"""The embodied bootstrapped troupe's schedule (no ROS): who is in the troupe, and who joins when.

The same experiment as ``learner_nodes.language_bootstrap`` in the node graph: the first
``pairs_first`` robots (robot_1, the leader, and followers robot_2..) learn until the instructor's
convergence test passes; then the others join, one at a time or all at once, each phase with a
fresh convergence tracker, until the whole troupe is converged.  The instructor announces who is
present (``msgs_json.topics.INSTRUCTOR_MEMBERS``); a follower started with ``join_on_announcement`` stays still and
learns nothing until an announcement lists it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from learner_nodes.language_bootstrap import check_args, join_groups



@dataclass
class BootstrapPlan:
    """``present``: ids in the troupe now; ``join()`` adds the next group (returns it, [] when none is left);
    ``phases``: one record per phase (who was present, iterations counted by the phase's tracker)."""

    members: list[int]
    pairs_first: int = 2
    schedule: str = "one-at-a-time"
    present: list[int] = field(init=False)
    groups: list[int] = field(init=False)
    phases: list[dict] = field(default_factory=list)

    def __post_init__(self):
        check_args(2, len(self.members), self.pairs_first)
        self.groups = join_groups(len(self.members), self.pairs_first, self.schedule)
        self.present = list(self.members[:self.pairs_first])

    @property
    def done(self) -> bool:
        return len(self.present) == len(self.members)

    def join(self) -> list[int]:
        if self.done:
            return []
        g = self.groups[len(self.phases) - 1]  # end_phase of the phase just converged comes first
        new = self.members[len(self.present):len(self.present) + g]
        self.present += new
        return new

    def end_phase(self, iterations: int | None, executed: int, t: float) -> None:
        self.phases.append({"present": list(self.present), "iterations": iterations, "executed": executed,
                            "t_end": t})
