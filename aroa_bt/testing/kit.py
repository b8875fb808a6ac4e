"""The testing kit in one piece: a manual clock, the mocks and a context, with helpers to load and
tick a packaged tree or to tick one behaviour alone with its ports on the blackboard.

    kit = make_kit(Params(turn_rest=0.0))
    kit.load("aroa", route=[(0, 2)])
    kit.tick()                       # one tick 1/30 s later, with fresh telemetry and an empty scan
    b = node(kit, sensing.UpdateMap)  # one leaf, every port at the blackboard key of its name
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import py_trees

from aroa_bt.app.tree import load_tree
from aroa_bt.behaviours import safety, sensing
from aroa_bt.behaviours.acting import Actuate
from aroa_bt.behaviours.context import Context
from aroa_bt.core.params import Params
from aroa_bt.core.route import Route
from aroa_bt.drivers.rover import Pose
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.testing import (
    ManualClock,
    MockRover,
    ScriptedObstacles,
    blackboard_get,
    blackboard_set,
    make_context,
    seed_route,
)
from aroa_bt.testing.maps import centred_map

S = py_trees.common.Status


@dataclass
class Kit:
    clock: ManualClock
    rover: MockRover
    obstacles: ScriptedObstacles
    ctx: Context
    root: py_trees.behaviour.Behaviour | None = None
    judge: py_trees.behaviour.Behaviour | None = None

    def load(self, tree: str = "thesis", route=((0.0, 2.0),)) -> py_trees.behaviour.Behaviour:
        """Load a packaged tree (or an XML file) on this kit's context, the route on the blackboard."""
        self.root = load_tree(tree, self.ctx)
        seed_route(list(route))
        return self.root

    @property
    def route(self) -> Route:
        return blackboard_get("/route")

    def tick(self, dt: float = 1 / 30, clear: bool = True, report: bool = True) -> py_trees.common.Status:
        """Advance, refresh telemetry (and an empty scan unless told not to), tick the tree once."""
        self.clock.advance(dt)
        if report:
            self.rover.report()
        if clear:
            self.obstacles.clear()
        self.root.tick_once()
        return self.root.status

    def events(self, kind: str | None = None) -> list[str]:
        return [e.text for e in self.ctx.record.events if kind is None or e.kind == kind]

    def map_at(self, pose: Pose = Pose(0.0, 0.0, 0.0)) -> LocalMap:
        """An empty local map centred on ``pose``, on the blackboard at ``/local_map``."""
        m = centred_map(self.ctx.params, pose, self.clock.now())
        blackboard_set("/local_map", m)
        return m


def make_kit(params: Params | None = None) -> Kit:
    """A kit on a clean blackboard."""
    py_trees.blackboard.Blackboard.clear()
    clock = ManualClock()
    params = params or Params()
    rover, obstacles = MockRover(clock), ScriptedObstacles(clock, params)
    return Kit(clock, rover, obstacles, make_context(clock, rover, obstacles, params))


def node(kit: Kit, cls, **extra) -> py_trees.behaviour.Behaviour:
    """A behaviour with every port wired to the blackboard key of the same name."""
    b = cls(name=cls.__name__, context=kit.ctx, **extra)
    ports = list(cls.input_ports()) + list(cls.output_ports())
    b.setup_ports({p: f"/{p}" for p in ports})
    return b


def run(b: py_trees.behaviour.Behaviour) -> py_trees.common.Status:
    b.tick_once()
    return b.status


def acting(kit: Kit, cls, **extra) -> Actuate:
    """The behaviour under ``Actuate``, so what it requests is sent as in a tree."""
    act = Actuate(name="Act", child=node(kit, cls, **extra), context=kit.ctx)
    act.setup_ports({"command": "/command"})
    return act


def sense(kit: Kit) -> None:
    """The snapshot the sense nodes put on the blackboard at the top of a tick, judged (one guard
    per kit, as in a tree: its blind verdict has hysteresis)."""
    run(node(kit, sensing.SenseRover))
    run(node(kit, sensing.SenseObstacles))
    if kit.judge is None:
        kit.judge = node(kit, safety.JudgeSafety)
    run(kit.judge)


def watch(kit: Kit, b: py_trees.behaviour.Behaviour, frames: int, dt: float = 0.1,
          move: Callable[[int], None] | None = None, new_scans: bool = True) -> list[py_trees.common.Status]:
    """Tick ``b`` up to ``frames`` times ``dt`` apart, after the sense nodes, with fresh telemetry
    and a new scan each time (unless told not to); ``move(i)`` may change the map before tick i.
    Stops at the first tick that is not RUNNING; returns the statuses."""
    statuses = []
    for i in range(frames):
        kit.clock.advance(dt)
        if move is not None:
            move(i)
        if new_scans:
            kit.obstacles.clear()
        kit.rover.report()
        sense(kit)
        statuses.append(run(b))
        if statuses[-1] != S.RUNNING:
            break
    return statuses


def get(key: str):
    return blackboard_get(key)


def written(key: str) -> bool:
    return key in py_trees.blackboard.Blackboard.storage
