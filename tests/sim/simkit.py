"""Helpers for the simulator's tests: a world from plain data, a simulation on a manual clock."""

from __future__ import annotations

from typing import Callable

import pytest

from aroa_bt.core.clock import ManualClock
from aroa_bt.drivers.rover import Pose
from aroa_bt.drivers.sim.simulation import Simulation
from aroa_bt.drivers.sim.world import World
from aroa_bt.core.params import Params


def make_sim(obstacles=(), faults=None, seed: int = 0, start: Pose = Pose(0.0, 0.0, 0.0),
             params: Params | None = None, **sections) -> tuple[Simulation, ManualClock]:
    """``sections``: more of the world file, e.g. ``platform={"contact": "pass"}``."""
    data = {"obstacles": list(obstacles), **sections}
    if faults is not None:
        data["faults"] = faults
    clock = ManualClock()
    sim = Simulation(World.from_mapping(data, "test-world.yaml"), clock, params or Params(), seed=seed, start=start)
    return sim, clock


def run_until(clock: ManualClock, cond: Callable[[], bool], timeout: float, dt: float = 0.01) -> float:
    """Advance in steps of ``dt`` until ``cond()``; returns the time it took. Fails on timeout."""
    t0 = clock.now()
    while not cond():
        if clock.now() - t0 > timeout:
            pytest.fail(f"condition not met within {timeout} s")
        clock.advance(dt)
    return clock.now() - t0


def run_for(clock: ManualClock, seconds: float, dt: float = 0.01, each: Callable[[], None] | None = None) -> None:
    n = int(round(seconds / dt))
    for _ in range(n):
        clock.advance(dt)
        if each is not None:
            each()
