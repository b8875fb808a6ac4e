"""One simulated mission per way the thesis's navigation fails in real rooms, end to end: the
aroa tree gets through, and where the thesis's tree ("thesis") fails the same world with the same
seed, that is asserted too, so each test shows the mechanism at work."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from aroa_bt.core.frames import wrap_deg
from aroa_bt.app.mission import load_mission
from aroa_bt.core.record import DYNAMIC, RECOVERY
from aroa_bt.app.rig import build_rig
from aroa_bt.app.runner import Result, Run
from aroa_bt.testing import worlds

pytestmark = pytest.mark.slow

HALF_WIDTH = worlds.ROVER_HALF_WIDTH


def fly(folder: Path, tree: str, world: dict | worlds.WorldCase, waypoints=None, seed: int = 1,
        time_limit: float = 60.0, params: dict | None = None, watch=None) -> tuple[Result, Run]:
    """One mission on the simulator (fast); ``watch(run)`` is called after every tick."""
    params = {"time_limit": time_limit, **(params or {})}
    if isinstance(world, worlds.WorldCase):
        path = world.write(folder, tree, seed, params)
    else:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "world.yaml").write_text(yaml.safe_dump(world))
        path = folder / f"{tree}.yaml"
        path.write_text(yaml.safe_dump({"name": tree, "tree": tree, "waypoints": [list(w) for w in waypoints],
                                        "start": {"x": 0.0, "y": 0.0, "heading": 0.0}, "world": "world.yaml",
                                        "params": params}))
    mission = load_mission(path)
    run = Run(mission, build_rig(mission, fast=True, seed=seed))
    if watch is not None:
        tick = run.tick

        def watched(*args, **kwargs):
            status = tick(*args, **kwargs)
            watch(run)
            return status

        run.tick = watched
    result = run.execute()
    assert result.last_command == "STOP"  # however it ends
    return result, run


def succeeded(result: Result) -> bool:
    return result.arrived and result.collisions == 0


def clear_of_obstacles(obstacles: list[dict], x: float, y: float, clearance: float) -> bool:
    """(x, y) is farther than ``clearance`` from every (still) obstacle."""
    return not worlds._occupancy(obstacles, x - 0.005, y - 0.005, 1, 1, 0.01, clearance)[0, 0]


def arrived_truly(run: Run, waypoint, within: float = 0.35) -> bool:
    """The simulated rover really is near the last waypoint (not only its estimate)."""
    t = run.sim.rover.true_pose
    return math.hypot(t.x - waypoint[0], t.y - waypoint[1]) <= within


# 1 ------------------------------------------------------------------------------------------
def test_inserted_waypoints_are_checked_and_replace_each_other(tmp_path):
    """A detour that lands in a second box: every inserted waypoint keeps the rover clear of
    both boxes, and a new plan replaces the old detour (the route never holds two)."""
    case = worlds.make("detour_into_box", 1)
    stacked: list[tuple] = []

    def watch(run):
        route = run.route
        front = [w for w in route.points if w.inserted]
        if len(front) >= 2 and tuple(front) != tuple(route.inserted[-len(front):]):
            stacked.append(tuple(front))  # not the newest plan's corners, in order: a stack

    result, run = fly(tmp_path / "aroa", "aroa", case, watch=watch)
    assert succeeded(result), result.reason
    assert arrived_truly(run, case.route[-1])
    assert result.inserted_waypoints
    for x, y in result.inserted_waypoints:
        assert clear_of_obstacles(case.obstacles, x, y, HALF_WIDTH), (x, y)
    assert not stacked

    thesis, trun = fly(tmp_path / "thesis", "thesis", case, time_limit=60.0)
    assert not succeeded(thesis)
    assert any(not clear_of_obstacles(case.obstacles, x, y, HALF_WIDTH) for x, y in thesis.inserted_waypoints) \
        or thesis.reason.startswith("time limit")


# 2 ------------------------------------------------------------------------------------------
MIN_RANGE_WALL = {"obstacles": [{"type": "box", "center": [0.5, 1.0], "size": [0.1, 0.9], "height": 0.6, "yaw": 0.0}]}


def test_obstacle_at_the_cameras_minimum_range_is_not_driven_into(tmp_path):
    """At the first waypoint the rover turns to face a wall 0.45 m away, at the camera's
    minimum range: the thesis confirms it there and finds the way "clear" after one step,
    since nothing nearer can be measured."""
    route = [(0.0, 1.0), (1.5, 1.0)]
    result, run = fly(tmp_path / "aroa", "aroa", MIN_RANGE_WALL, route)
    assert succeeded(result), result.reason
    assert arrived_truly(run, route[-1])
    assert result.min_clearance_m > 0.0
    thesis, trun = fly(tmp_path / "thesis", "thesis", MIN_RANGE_WALL, route)
    assert not succeeded(thesis)
    confirmed = [float(e.text.split()[3]) for e in trun.record.events if e.text.startswith("static obstacle at")]
    # Confirmed at the camera's minimum range (0.45 m), within the 2 cm the pose it is measured
    # from may be off.
    assert confirmed and min(confirmed) <= 0.47


# 3 ------------------------------------------------------------------------------------------
def test_a_corridor_with_a_box_is_passed(tmp_path):
    case = worlds.make("corridor_box", 2)
    result, run = fly(tmp_path / "aroa", "aroa", case, seed=2)
    assert succeeded(result), result.reason
    assert arrived_truly(run, case.route[-1])
    thesis, _ = fly(tmp_path / "thesis", "thesis", case, seed=2)
    assert not succeeded(thesis)


# 4 ------------------------------------------------------------------------------------------
BLIND = {"obstacles": [], "faults": {"camera_blind": {"start": 2.0}}}


def test_blind_camera_stops_and_never_drives_blind(tmp_path):
    """The camera goes blind for good 2 s into the run (a covered lens): the rover stops at once
    and never drives forward blind; the thesis's tree holds STOP until the time limit."""
    ys: list[float] = []

    def watch(run):
        if run.clock.now() > 2.5:
            ys.append(run.sim.rover.true_pose.y)

    result, run = fly(tmp_path / "aroa", "aroa", BLIND, [(0.0, 3.0)], time_limit=30.0, watch=watch)
    assert result.collisions == 0 and not result.arrived
    assert max(ys) - ys[0] < 0.1  # the stop itself, no more
    thesis, _ = fly(tmp_path / "thesis", "thesis", BLIND, [(0.0, 3.0)], time_limit=30.0)
    assert thesis.reason.startswith("time limit")  # the thesis's blind hold never ends


def test_a_covered_lens_ends_the_mission_safely_with_a_clear_reason(tmp_path):
    """Every pixel invalid is a camera fault: the guard holds STOP, and a hold that does not clear
    within hold_timeout ends the mission safely, saying why, instead of waiting for the time limit."""
    result, run = fly(tmp_path / "aroa", "aroa", BLIND, [(0.0, 3.0)], time_limit=45.0)
    assert not result.arrived and result.last_command == "STOP"
    assert result.reason.startswith("failed safely: held stopped for 10 s: camera:"), result.reason
    assert result.sim_time_s < 20


# 5 ------------------------------------------------------------------------------------------
EDGE_ON = {"obstacles": [{"type": "box", "center": [0.0, 1.3], "size": [0.35, 0.35], "height": 0.4, "yaw": 45.0}]}


def test_an_edge_on_box_is_static_not_dynamic(tmp_path):
    """A box turned 45 deg, its edge to the rover: its near side in a single frame wanders
    (speckles, flying pixels, noise), which the thesis takes for motion."""
    result, run = fly(tmp_path / "aroa", "aroa", EDGE_ON, [(0.0, 2.5)])
    assert succeeded(result), result.reason
    assert not [e.text for e in run.record.events if e.kind == DYNAMIC]

    def enough(run):  # the thesis's tree, stopped once it has called the box dynamic three times
        if len([e for e in run.record.events if e.kind == DYNAMIC]) >= 3:
            run.operator.stop("three dynamic verdicts")

    thesis, trun = fly(tmp_path / "thesis", "thesis", EDGE_ON, [(0.0, 2.5)], watch=enough)
    assert len([e for e in trun.record.events if e.kind == DYNAMIC]) >= 3


# 6 ------------------------------------------------------------------------------------------
def _heading_errors(folder: Path, seed: int, params: dict | None = None) -> tuple[list[float], list[float]]:
    """Eight turns of 180 deg in place (wheel slip in every one), back and forth on an empty floor:
    the heading error after every tick and at every waypoint, deg."""
    route = [(0.0, 0.4), (0.0, 0.0)] * 4
    errors, errors_at_waypoints = [], []

    def watch(run):
        r = run.sim.rover
        errors.append(abs(wrap_deg(r.true_pose.heading - r.estimated_pose.heading)))
        if len(run.route.reached) > len(errors_at_waypoints):
            errors_at_waypoints.append(errors[-1])

    result, run = fly(folder, "aroa", {"obstacles": []}, route, seed=seed, time_limit=120.0, watch=watch,
                      params=params)
    assert succeeded(result), result.reason
    assert result.commands.get("TURN_LEFT", 0) + result.commands.get("TURN_RIGHT", 0) >= 8
    return errors, errors_at_waypoints


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_heading_error_does_not_grow_with_turns(tmp_path, seed):
    """The fused heading stays within a few degrees of the truth; gyro-only-in-turns drifted 23 deg
    in 15-39 turns. Three things hold it: the gyro is integrated all the time; the rover stands
    still for ``turn_rest`` before each turn, so the firmware follows the bias's drift; and a half
    turn goes the way that unwinds, so the gyro's scale error cancels instead of adding up."""
    errors, reached = _heading_errors(tmp_path, seed)
    assert errors[-1] <= 3.0 and max(errors) <= 4.0, (errors[-1], max(errors))
    assert reached[-1] <= reached[1] + 1.0, reached  # no more after eight turns than after one


def test_turning_on_the_move_and_always_the_short_way_the_heading_error_grows(tmp_path):
    """The same mission with neither the rest before a turn nor the unwinding: the bias the
    firmware learnt before the start and the scale error of every half turn add up."""
    # The thesis's waypoint radius: within 0.04 m the rover stopped to aim again near each waypoint
    # (before it drove the last of the way straight, abreast), and the firmware learnt the bias in
    # those stops as in the rests. The error grows by more than twice what the test above allows
    # (2.9 deg after eight turns here, against 1.0 deg).
    errors, reached = _heading_errors(tmp_path, 1, {"turn_rest": 0.0, "unwind_turn": 180.0, "waypoint_radius": 0.10})
    assert reached[-1] > reached[1] + 2.5, reached


# 7 ------------------------------------------------------------------------------------------
POLE = {"obstacles": [{"type": "cylinder", "center": [0.25, 1.0], "radius": 0.04, "height": 0.8}]}


def test_the_footprint_swept_by_a_turn_is_checked(tmp_path):
    """A pole just right of the first waypoint, clear of the rover driving there and of its
    footprint facing either way, but in the way of its corner turning left in place: the rover
    makes room (backs up) rather than turning into it."""
    result, run = fly(tmp_path / "aroa", "aroa", POLE, [(0.0, 1.0), (-1.5, 1.0)])
    assert result.collisions == 0 and result.min_clearance_m > 0.0
    # It makes room: backs up, or drives on straight to where the footprint can turn.
    assert any(e.kind == RECOVERY or "no room to turn" in e.text for e in run.record.events), \
        [e.text for e in run.record.events]


NEAR_POLE = {"obstacles": [{"type": "cylinder", "center": [0.22, 1.0], "radius": 0.04, "height": 0.8}]}


def test_a_turn_in_place_beside_a_pole_does_not_hit_it(tmp_path):
    """The pole 0.18 m right of the first waypoint's line, outside the detection envelope (no
    envelope margin, for both trees): the thesis turns in place there and its corner hits it;
    the aroa tree keeps its footprint, swept or not, off it and gets to the last waypoint."""
    route = [(0.0, 1.0), (-1.5, 1.0)]
    params = {"envelope_margin": 0.0}
    result, run = fly(tmp_path / "aroa", "aroa", NEAR_POLE, route, time_limit=40.0, params=params)
    assert result.collisions == 0 and arrived_truly(run, route[-1])
    thesis, _ = fly(tmp_path / "thesis", "thesis", NEAR_POLE, route, time_limit=40.0, params=params)
    assert thesis.collisions >= 1 and "turn" in thesis.reason


def test_after_making_room_to_turn_the_rover_goes_on_to_the_waypoint(tmp_path):
    route = [(0.0, 1.0), (-1.5, 1.0)]
    result, run = fly(tmp_path / "aroa", "aroa", POLE, route)
    assert succeeded(result) and arrived_truly(run, route[-1])


# Seen in the navigation bench, each one mission. The first two fail on the tree before the map kept
# unknown cells as solid only behind a surface and a way found took back an old "no way"; the last
# two failed on the way there, and stay as missions of what the tree must not do.
@pytest.mark.parametrize("kind, seed, mechanism", [
    ("narrow_corridor", 1, "unknown cells in front of a wall taken for its depth made a 0.60 m corridor "
                           "look shut: the rover went round outside it and clipped the wall's end"),
    ("person_head_on", 5, "a person who blocked the way for a moment left a 'no way' behind that made the "
                          "goal unreachable seconds later"),
    ("wall_door", 7, "a door jamb the camera could not see was called dynamic again and again: the rover "
                     "crept on into it a tick at a time"),
    ("slalom", 4, "a detour corner 0.15 m away behind the IR rangers' stop: three back-ups, then a safe failure"),
])
def test_bench_worlds_that_failed(tmp_path, kind, seed, mechanism):
    case = worlds.make(kind, seed)
    result, run = fly(tmp_path, "aroa", case, seed=seed, time_limit=120.0)
    assert succeeded(result), f"{mechanism}: {result.reason}, {result.collisions} collisions"
    assert arrived_truly(run, case.route[-1])


@pytest.mark.parametrize("seed, mechanism", [
    (1, "it turned in place at the box, then backed straight up into the corridor's wall behind it"),
    (13, "the wall behind had been seen 45 s before and had faded from the map (map_decay 0.05/s)"),
])
def test_backing_up_after_a_turn_keeps_off_the_wall_behind(tmp_path, seed, mechanism):
    """A box in a corridor leaving too little room on either side for a 0.34 m rover. Now it backs
    up only as far as the map shows room, and gives up safely, or goes round the outside of the
    corridor, without touching anything. The time limit is the bench's (10 t_opt + 30 s): the way
    round is three times the way through."""
    case = worlds.make("corridor_box", seed)
    result, run = fly(tmp_path, "aroa", case, seed=seed, time_limit=10 * worlds.shortest_path(case) / 0.1 + 30)
    assert result.collisions == 0 and run.sim.min_clearance > 0.0, mechanism
    assert result.arrived or result.reason.startswith("failed safely"), result.reason
