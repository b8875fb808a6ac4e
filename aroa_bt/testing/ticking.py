"""Helpers to tick a tree on a manual clock until something holds."""

from __future__ import annotations

from typing import Callable

import py_trees

from aroa_bt.core.clock import ManualClock


def tick(tree: py_trees.behaviour.Behaviour, clock: ManualClock | None = None, dt: float = 0.0) -> py_trees.common.Status:
    """Advance the clock by ``dt`` (if given) and tick once; returns the root's status."""
    if clock is not None and dt:
        clock.advance(dt)
    tree.tick_once()
    return tree.status


def tick_until(tree: py_trees.behaviour.Behaviour, condition: Callable[[], bool], clock: ManualClock,
               dt: float = 1 / 30, max_ticks: int = 10_000,
               between: Callable[[], None] | None = None) -> int:
    """Tick every ``dt`` s until ``condition()`` holds; returns the number of ticks.

    ``between`` runs before each tick (to script telemetry and scans). Raises AssertionError
    when the condition does not hold within ``max_ticks``.
    """
    for n in range(1, max_ticks + 1):
        clock.advance(dt)
        if between is not None:
            between()
        tree.tick_once()
        if condition():
            return n
    raise AssertionError(f"condition not met within {max_ticks} ticks ({max_ticks * dt:.1f} s)")
