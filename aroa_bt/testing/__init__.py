"""A testing kit for AROA trees: a manual clock, mock drivers and helpers to tick a tree.

    clock = ManualClock()
    rover, obstacles = MockRover(clock), ScriptedObstacles(clock)
    ctx = make_context(clock, rover, obstacles)
    root = load_tree("aroa", ctx)
    seed_route([(0, 2)])
"""

from __future__ import annotations

import py_trees

from aroa_bt.behaviours.context import make_context
from aroa_bt.core.clock import ManualClock
from aroa_bt.core.route import Route
from aroa_bt.drivers.mock import MockRover, ScriptedObstacles
from aroa_bt.testing.ticking import tick, tick_until


def seed_route(points: list[tuple[float, float]]) -> Route:
    """Put a route on the blackboard at ``/route`` (where the runner puts it for the packaged trees)."""
    route = Route.of(points)
    blackboard_set("/route", route)
    return route


def route() -> Route:
    """The route on the blackboard now."""
    return blackboard_get("/route")


def blackboard_set(key: str, value) -> None:
    client = py_trees.blackboard.Client(name="aroa-testing")
    client.register_key(key=key, access=py_trees.common.Access.WRITE)
    client.set(key, value)


def blackboard_get(key: str):
    return py_trees.blackboard.Blackboard.get(key)


__all__ = ["ManualClock", "MockRover", "ScriptedObstacles", "make_context", "seed_route", "route", "tick", "tick_until",
           "blackboard_set", "blackboard_get"]
