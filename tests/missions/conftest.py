"""Fixtures for the mission features' tests: the testing kit, and missions written to a folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.runner import Run
from aroa_bt.core.params import Params
from aroa_bt.testing.kit import Kit, make_kit


@pytest.fixture
def kit() -> Kit:
    return make_kit(Params(turn_rest=0.0))


class Missions:
    """Writes a mission (and its world) to a folder and runs it on the simulator."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def write(self, body: str, world: str = "obstacles: []\n", name: str = "m") -> Path:
        (self.folder / "w.yaml").write_text(world)
        path = self.folder / f"{name}.yaml"
        path.write_text(("world: w.yaml\n" if "world:" not in body else "") + body)
        return path

    def run(self, body: str, world: str = "obstacles: []\n", seed: int = 1, every_tick=None):
        """The result and the run; ``every_tick(run)`` after every tick (a view's update)."""
        mission = load_mission(self.write(body, world))
        run = Run(mission, build_rig(mission, fast=True, seed=seed), snapshot_dir=self.folder / "snaps")
        views = []
        if every_tick is not None:
            class Watch:
                needs_snapshot = False

                def start(self, run):
                    pass

                def update(self, run):
                    every_tick(run)

                def stop(self, run, result):
                    pass
            views.append(Watch())
        return run.execute(views), run


@pytest.fixture
def missions(tmp_path: Path) -> Missions:
    return Missions(tmp_path)
