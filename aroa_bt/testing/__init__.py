"""A testing kit for AROA trees: a manual clock, mock drivers and helpers to tick a tree.

    clock = ManualClock()
    rover, obstacles = MockRover(clock), ScriptedObstacles(clock)
    ctx = make_context(clock, rover, obstacles)
    root = load_tree("aroa", ctx)
    seed_route(root, [(0, 2)])
"""

from __future__ import annotations

import py_trees

from aroa_bt.clock import ManualClock
from aroa_bt.context import Context
from aroa_bt.link import RoverLink
from aroa_bt.params import Params
from aroa_bt.record import MissionRecord
from aroa_bt.testing.mocks import MockRover, ScriptedObstacles
from aroa_bt.testing.ticking import tick, tick_until
from aroa_bt.waypoints import Waypoint, WaypointQueue


def make_context(clock: ManualClock, rover, obstacles, params: Params | None = None) -> Context:
    return Context(clock=clock, params=params or Params(), rover=RoverLink(rover, clock),
                   obstacles=obstacles, record=MissionRecord(clock))


def seed_route(points: list[tuple[float, float]]) -> WaypointQueue:
    """Put a route on the blackboard at ``/waypoints`` (where the packaged trees read it)."""
    queue = WaypointQueue([Waypoint(float(x), float(y)) for x, y in points])
    blackboard_set("/waypoints", queue)
    return queue


def blackboard_set(key: str, value) -> None:
    client = py_trees.blackboard.Client(name="aroa-testing")
    client.register_key(key=key, access=py_trees.common.Access.WRITE)
    client.set(key, value)


def blackboard_get(key: str):
    return py_trees.blackboard.Blackboard.get(key)


__all__ = ["ManualClock", "MockRover", "ScriptedObstacles", "make_context", "seed_route", "tick", "tick_until",
           "blackboard_set", "blackboard_get"]
