"""The AROA tree on the testing kit's mocks, with helpers to tick it (shared by the executive tests)."""

from __future__ import annotations

from dataclasses import dataclass

import py_trees

from aroa_bt.context import Context
from aroa_bt.params import Params
from aroa_bt.testing import ManualClock, MockRover, ScriptedObstacles, make_context, seed_route
from aroa_bt.tree import load_tree
from aroa_bt.route import Route
from aroa_bt.testing import blackboard_get


@dataclass
class Kit:
    clock: ManualClock
    rover: MockRover
    obstacles: ScriptedObstacles
    ctx: Context
    root: py_trees.behaviour.Behaviour | None = None

    def load(self, tree: str = "thesis", route=((0.0, 2.0),)) -> py_trees.behaviour.Behaviour:
        self.root = load_tree(tree, self.ctx)
        seed_route(list(route))
        return self.root

    @property
    def route(self) -> Route:
        return blackboard_get("/route")

    def tick(self, dt: float = 1 / 30, clear: bool = True, report: bool = True) -> py_trees.common.Status:
        """Advance, refresh telemetry (and an empty scan unless told not to), tick once."""
        self.clock.advance(dt)
        if report:
            self.rover.report()
        if clear:
            self.obstacles.clear()
        self.root.tick_once()
        return self.root.status

    def events(self) -> list[str]:
        return [e.text for e in self.ctx.record.events]


def make_kit(params: Params | None = None) -> Kit:
    py_trees.blackboard.Blackboard.clear()
    clock = ManualClock()
    params = params or Params()
    rover, obstacles = MockRover(clock), ScriptedObstacles(clock, params)
    return Kit(clock, rover, obstacles, make_context(clock, rover, obstacles, params))
