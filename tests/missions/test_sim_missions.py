"""The thesis's tests as missions, end to end on the simulator with fixed seeds: the thesis tree
still gives the thesis's results, and the default tree still gets through every one of them."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from aroa_bt.cli import main
from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.runner import Result, Run
from aroa_bt.app.tree import resolve_tree

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
SEEDS = (1, 2)

pytestmark = pytest.mark.slow


def without_wall_times(result: Result) -> dict:
    """The result's JSON without what the host's speed sets (wall time, match times)."""
    out = result.to_json() | {"wall_time_s": 0}
    if out.get("localisation"):
        out["localisation"] = {k: v for k, v in out["localisation"].items() if not k.startswith("match_ms")}
    return out


def fly(name: str, seed: int, tree: str = "thesis") -> tuple[Result, Run]:
    mission = load_mission(MISSIONS / f"{name}.yaml")
    mission = dataclasses.replace(mission, tree=resolve_tree(tree))
    run = Run(mission, build_rig(mission, fast=True, seed=seed))
    return run.execute(), run


@pytest.mark.parametrize("name", ["u_circuit", "box_avoidance", "turn_criteria_left_box", "turn_criteria_right_box",
                                  "person_crossing", "nothing_in_front", "obstacle_appears", "table"])
@pytest.mark.parametrize("seed", SEEDS)
def test_the_default_tree_gets_through_every_thesis_mission(name, seed):
    result, run = fly(name, seed, "aroa")
    assert result.arrived and result.collisions == 0 and result.last_command == "STOP", result.reason


def test_the_default_tree_gives_up_on_the_closed_room_quickly():
    result, run = fly("impossible", 1, "aroa")
    assert not result.arrived and result.collisions == 0 and result.last_command == "STOP"
    assert result.reason.startswith("failed safely") and result.sim_time_s < 120, result.reason


@pytest.mark.parametrize("seed", SEEDS)
def test_u_circuit_arrives(seed):
    result, run = fly("u_circuit", seed)
    assert result.arrived and result.collisions == 0 and result.last_command == "STOP"
    assert result.final_error_est_m <= 0.10
    assert not result.inserted_waypoints
    # Localization drifts as on the real rover, but not wildly.
    assert result.final_error_true_m < 0.5


@pytest.mark.parametrize("seed", SEEDS)
def test_box_avoidance_arrives_clear_of_the_box(seed):
    result, run = fly("box_avoidance", seed)
    assert result.arrived and result.collisions == 0
    assert result.stops >= 1 and result.static_confirmations >= 1
    assert result.inserted_waypoints
    for x, y in result.inserted_waypoints:
        assert abs(x) > 0.35, (x, y)  # the thesis's criterion: beside the box, not through it


@pytest.mark.parametrize("name, side", [("turn_criteria_left_box", 1.0), ("turn_criteria_right_box", -1.0)])
def test_turn_criteria_choose_the_side_away_from_the_box(name, side):
    for seed in SEEDS:
        result, run = fly(name, seed)
        assert result.arrived and result.collisions == 0
        x, _ = result.inserted_waypoints[0]
        assert x * side > 0.35, result.inserted_waypoints
        turns = [e.text for e in run.record.events if e.text.startswith("static: avoiding")]
        assert turns and turns[0].startswith("static: avoiding " + ("right" if side > 0 else "left"))


@pytest.mark.parametrize("seed", SEEDS)
def test_person_crossing_stops_and_resumes_without_avoidance(seed):
    # The thesis's rule: one frame after the wait decides. When that frame still shows the person
    # (this simulator's flying pixels at its edges, seed 2), it calls them static and goes round:
    # the weakness the default tree's tracking removes (below).
    result, run = fly("person_crossing", seed)
    assert result.arrived and result.collisions == 0 and result.stops >= 1
    if seed == 1:
        assert result.static_confirmations == 0 and not result.inserted_waypoints
        assert any(e.text.startswith("obstacle gone: dynamic") for e in run.record.events)


@pytest.mark.parametrize("seed", SEEDS)
def test_the_default_tree_never_calls_the_crossing_person_static(seed):
    result, run = fly("person_crossing", seed, "aroa")
    assert result.arrived and result.collisions == 0 and result.static_confirmations == 0


@pytest.mark.parametrize("seed", SEEDS)
def test_nothing_in_front_causes_no_avoidance(seed):
    result, run = fly("nothing_in_front", seed)
    assert result.arrived and result.static_confirmations == 0 and not result.inserted_waypoints


def test_obstacle_appearing_is_stopped_for_without_collision():
    result, run = fly("obstacle_appears", 1)
    assert result.arrived and result.collisions == 0 and result.stops >= 1


def test_table_top_above_the_rover_is_not_an_obstacle():
    result, run = fly("table", 1)
    # Stops from the simulated false-positive speckles are allowed; an avoidance is not.
    assert result.arrived and result.collisions == 0
    assert result.static_confirmations == 0 and not result.inserted_waypoints


def test_impossible_mission_fails_safely(tmp_path):
    out = tmp_path / "r.json"
    code = main(["run", str(MISSIONS / "impossible.yaml"), "--fast", "--view", "quiet", "--seed", "1",
                 "--result", str(out), "--plot", str(tmp_path / "p.png")])
    result = json.loads(out.read_text())
    assert code == 1 and not result["arrived"] and result["collisions"] == 0
    # The default tree finds no way out of the room and gives the goal up, long before the time limit.
    assert result["reason"].startswith("failed safely") and result["sim_time_s"] < 60, result["reason"]
    assert result["skipped_waypoints"] == [[0.0, 3.0]]
    assert result["last_command"] == "STOP"
    assert (tmp_path / "p.png").stat().st_size > 1000


def test_impossible_mission_ends_at_the_thesis_scan_bound():
    # The time limit is no safe failure of its own: the scan's bound must end it, well before.
    result, run = fly("impossible", 1)
    assert not result.arrived and result.collisions == 0 and result.last_command == "STOP"
    assert result.reason.startswith("failed safely: no free direction within"), result.reason
    assert result.sim_time_s < 80


def test_stop_only_baseline_waits_at_the_box():
    result, run = fly("gauss_box", 1, "gauss")
    assert not result.arrived and result.reason.startswith("time limit") and result.collisions == 0
    # It waits: no avoidance (its turns are the path following's, keeping the heading on the waypoint).
    assert not result.inserted_waypoints and result.static_confirmations == 0


def test_same_seed_same_run():
    a, _ = fly("box_avoidance", 7)
    b, _ = fly("box_avoidance", 7)
    assert without_wall_times(a) == without_wall_times(b)


def test_result_file_has_every_field(tmp_path):
    out = tmp_path / "r.json"
    assert main(["run", str(MISSIONS / "u_circuit_file.yaml"), "--fast", "--view", "log", "--result", str(out)]) == 0
    result = json.loads(out.read_text())
    for key in ("arrived", "reason", "sim_time_s", "wall_time_s", "ticks", "path_length_m", "final_error_est_m",
                "final_error_true_m", "collisions", "min_clearance_m", "inserted_waypoints", "stops",
                "static_confirmations", "commands"):
        assert key in result
    assert result["arrived"] and result["ticks"] > 100 and result["path_length_m"] > 4.0
