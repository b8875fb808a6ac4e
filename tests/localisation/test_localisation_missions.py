"""The localisation in whole missions on the simulator (short ones, fixed seeds): a symmetric
corridor does not snap along itself, a kidnapped rover notices, stops and finds itself again or
ends safely, a map saved by one mission localises the next from an uncertain start the rover is
not truly at, and on an open floor the rover says it has only odometry and still arrives."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import py_trees
import pytest
import yaml

from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.runner import Result, Run
from aroa_bt.cli import main
from aroa_bt.core import keys
from aroa_bt.core.errors import InputError
from aroa_bt.core.localisation import DEGRADED, LOST, TRACKING
from aroa_bt.drivers.sim.world import World
from aroa_bt.testing import rooms
from aroa_bt.testing.worlds import box, wall

pytestmark = pytest.mark.slow


class Timeline:
    """Per tick: sim time, the localisation's state, the estimate's error against the truth
    (x, y, m) and the true distance driven so far."""

    needs_snapshot = False

    def __init__(self) -> None:
        self.rows: list[tuple[float, str, float, float, float]] = []

    def start(self, run: Run) -> None:
        pass

    def update(self, run: Run) -> None:
        storage = py_trees.blackboard.Blackboard.storage
        loc, pose = storage.get(keys.LOCALISATION), storage.get(keys.POSE)
        if loc is None or pose is None:
            return
        t = run.sim.true_pose
        self.rows.append((run.clock.now(), loc.state, pose.x - t.x, pose.y - t.y, run.sim.path_length))

    def stop(self, run: Run, result: Result) -> None:
        pass

    def states(self) -> list[str]:
        return [r[1] for r in self.rows]


def write_mission(folder: Path, name: str, obstacles: list[dict], route, start, params: dict | None = None,
                  world_extra: dict | None = None, mission_extra: dict | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    extra = dict(mission_extra or {})
    start_extra = extra.pop("start", {})
    world = folder / f"{name}_world.yaml"
    world.write_text(yaml.safe_dump(plain({"obstacles": obstacles, **(world_extra or {})})))
    x, y, h = start
    mission = folder / f"{name}.yaml"
    mission.write_text(yaml.safe_dump(plain({
        "name": name, "tree": "aroa", "waypoints": [[float(a), float(b)] for a, b in route],
        "start": {"x": float(x), "y": float(y), "heading": float(h), **start_extra},
        "world": world.name, "params": params or {}, **extra})))
    return mission


def plain(v):
    """Numpy numbers as Python's, for YAML."""
    return json.loads(json.dumps(v, default=lambda x: x.item()))


def fly(mission: Path, seed: int) -> tuple[Result, Timeline]:
    m = load_mission(mission)
    timeline = Timeline()
    result = Run(m, build_rig(m, fast=True, seed=seed)).execute([timeline])
    return result, timeline


def one_lap(seed: int) -> rooms.WorldCase:
    """A living room of the bench, once round its table (some 8-10 m)."""
    case = rooms.make("table_laps", seed)
    return dataclasses.replace(case, route=case.route[:4])


def test_a_long_symmetric_corridor_is_not_snapped_along(tmp_path):
    # 1.6 m wide, plain walls 16 m long: from anywhere on the route its ends are beyond the
    # camera's reach, so every view along it looks the same.
    obs = [wall(-0.8, -6.0, -0.8, 10.0), wall(0.8, -6.0, 0.8, 10.0)]
    mission = write_mission(tmp_path, "corridor", obs, [(0.0, 4.0), (0.0, 0.5)], (0.0, 0.0, 0.0))
    result, tl = fly(mission, seed=3)
    assert result.arrived and result.collisions == 0, result.reason
    assert LOST not in tl.states()
    along = [r[3] for r in tl.rows]  # y: along the corridor
    across = [r[2] for r in tl.rows]
    # Along it the pose is the odometry's: it drifts smoothly, a few percent of the way, and
    # never jumps to a look-alike place a match would snap it to (anywhere in the window, 0.12 m
    # and more; a heading fix moves it a little along, through what the heading has done to the
    # way driven since).
    assert max(abs(b - a) for a, b in zip(along, along[1:])) < 0.04
    assert max(map(abs, along)) < 0.03 * tl.rows[-1][4] + 0.05
    # Across it the walls fix it.
    assert max(map(abs, across[len(across) // 4:])) < 0.05


def test_a_kidnap_is_noticed_the_rover_stops_and_finds_itself_or_ends_safely(tmp_path):
    case = one_lap(2)
    at = 25.0
    mission = write_mission(tmp_path, "kidnap", case.obstacles, case.route, case.start,
                            # 0.5 m on the diagonal: a view of one wall sees at least half of it
                            # (put down along the wall it faces, a kidnap is not in the view at all)
                            world_extra={"faults": {"kidnap": {"at": at, "dx": 0.354, "dy": 0.354}}})
    result, tl = fly(mission, seed=2)
    assert result.collisions == 0
    lost = [r for r in tl.rows if r[1] == LOST]
    assert lost, "the kidnap was not noticed"
    first = lost[0][0]
    assert at <= first <= at + 5.0  # noticed within a few scans
    # Lost holds the rover: it does not drive on while it does not know where it is (it may
    # roll to a stop for a moment once the hold begins).
    driven_while_lost = max(r[4] for r in lost) - min(r[4] for r in lost)
    assert driven_while_lost < 0.05
    if result.arrived:
        after = [r for r in tl.rows if r[0] > lost[-1][0]]
        assert after and after[0][1] == TRACKING
        assert result.final_error_true_m < 0.15
    else:
        assert result.reason.startswith("failed safely") and result.last_command == "STOP", result.reason


def test_a_saved_map_localises_an_uncertain_start_the_rover_is_not_at(tmp_path):
    case = one_lap(4)
    # The first mission only makes the map: at the rover's top speed where the way is clear.
    first = write_mission(tmp_path / "first", "first", case.obstacles, case.route, case.start,
                          {"cruise_speed": 0.3})
    saved = tmp_path / "office.yaml"
    out = tmp_path / "first.json"
    assert main(["run", str(first), "--fast", "--view", "quiet", "--seed", "4", "--save-map", str(saved),
                 "--result", str(out)]) == 0
    assert json.loads(out.read_text())["arrived"]
    assert saved.exists()
    # The second mission: the map loaded, the start only roughly known, and the rover truly put
    # down 0.3 m and 8 deg off where the mission says.
    second = write_mission(tmp_path / "second", "second", case.obstacles, case.route, case.start,
                           world_extra={"start_offset": {"dx": 0.25, "dy": -0.2, "dheading": 8.0}},
                           mission_extra={"map": str(saved), "start": {"uncertain": True}})
    result, tl = fly(second, seed=5)
    assert result.arrived and result.collisions == 0, result.reason
    states = tl.states()
    assert states[0] == LOST  # it searches before it moves
    found = next(r for r in tl.rows if r[1] != LOST)
    assert found[4] < 0.02, "the rover moved before it knew where it was"
    assert math.hypot(found[2], found[3]) < 0.08
    assert result.final_error_true_m < 0.15


def test_a_start_offset_that_cannot_be_used_names_its_key():
    with pytest.raises(InputError, match=r"w\.yaml.*start_offset\.dheading"):
        World.from_mapping({"start_offset": {"dheading": 400}}, "w.yaml")
    with pytest.raises(InputError, match=r"start_offset\.dz"):
        World.from_mapping({"start_offset": {"dz": 1}}, "w.yaml")
    with pytest.raises(InputError, match=r"start_offset\.dx"):
        World.from_mapping({"start_offset": {"dx": "far"}}, "w.yaml")
    assert World.from_mapping({"start_offset": {"dy": 0.3}}).start_offset == (0.0, 0.3, 0.0)


def test_an_open_floor_falls_back_to_odometry_says_so_and_arrives(tmp_path):
    # Nothing within the camera's reach: a box far off only so the floor is not the whole world.
    mission = write_mission(tmp_path, "open", [box(0.0, 30.0, 1.0, 1.0)], [(0.0, 2.0), (1.5, 2.0), (1.5, 0.5)],
                            (0.0, 0.0, 0.0))
    result, tl = fly(mission, seed=6)
    assert result.arrived and result.collisions == 0, result.reason
    states = tl.states()
    assert LOST not in states
    assert states.count(DEGRADED) > 0.8 * len(states)
    loc = result.localisation
    assert loc["seconds"].get(DEGRADED, 0.0) > 0.8 * result.sim_time_s
    assert loc["state"] == DEGRADED and loc["reason"]  # it says why
    assert result.final_error_true_m < 0.3  # odometry's few percent of the way
