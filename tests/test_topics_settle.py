"""``socbots topics`` lists the graph once discovery has settled (graph_tools.settle). No ROS."""
from __future__ import annotations

from socbots_tools.graph_tools import settle


class _Graph:
    """A graph that a fake clock drives: ``changes`` maps a time to what a look sees from then on."""

    def __init__(self, changes: dict[float, str]):
        self.t, self.changes = 0.0, changes

    def look(self) -> str:
        return [v for k, v in sorted(self.changes.items()) if k <= self.t][-1]

    def spin(self) -> None:
        self.t = round(self.t + 0.05, 6)


def test_topics_are_listed_once_nothing_has_changed_for_the_quiet_time():
    g = _Graph({0.0: "sim only", 0.5: "sim + 1 robot", 1.2: "sim + 2 robots"})
    seen, settled = settle(g.look, g.spin, 1.0, 10.0, clock=lambda: g.t)
    assert (seen, settled) == ("sim + 2 robots", True), "listed before the last robot was discovered"
    assert 2.2 <= g.t < 2.3, f"waited until {g.t} s: the graph was quiet from 1.2 s"


def test_a_graph_that_keeps_changing_is_listed_at_the_limit_and_said_to_be_unsettled():
    g = _Graph({k / 2: f"look {k}" for k in range(100)})
    seen, settled = settle(g.look, g.spin, 1.0, 3.0, clock=lambda: g.t)
    assert not settled and seen == "look 6" and g.t == 3.0, (seen, settled, g.t)


def test_no_quiet_time_takes_the_first_look():
    g = _Graph({0.0: "first", 0.1: "second"})
    assert settle(g.look, g.spin, 0.0, 10.0, clock=lambda: g.t) == ("first", True) and g.t == 0.0
