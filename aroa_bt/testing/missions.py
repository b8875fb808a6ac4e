"""A generated world run as a simulated mission, headless and as fast as the machine goes: what
the benches that drive the rover through ``worlds`` and ``rooms`` share."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Iterable

from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.runner import Result, Run, View
from aroa_bt.testing.worlds import WorldCase


def run_case(case: WorldCase, tree: str, seed: int, folder: str | Path, params: dict | None = None,
             views: Iterable[View] = ()) -> tuple[Result, float]:
    """The case's mission written to ``folder`` (``params`` in it), run on the simulator seeded
    with ``seed`` (``--fast``); returns the result and the wall time the run took, s."""
    mission = load_mission(case.write(Path(folder), tree, seed, params))
    run = Run(mission, build_rig(mission, fast=True, seed=seed))
    wall = time.perf_counter()
    result = run.execute(list(views))
    return result, time.perf_counter() - wall
