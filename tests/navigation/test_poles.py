"""Issue 19, defect 4: fields of thin poles (BARN-style, ``aroa_bt.testing.worlds.poles``).

Leaf by leaf, ticked against the mocks and a manual clock: a pole nearer than the camera
measures is not called gone; a turn in place stops when the map shows its sweep blocked part
way; a detour being driven is kept unless a new plan beats it by ``plan_switch_margin``. Then a
few seeds of the pole field as missions (--fast).
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import pytest

from aroa_bt.behaviours import detours, path
from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.core.params import Params
from aroa_bt.core.record import DYNAMIC, STATIC
from aroa_bt.core.route import Route
from aroa_bt.testing import blackboard_set
from aroa_bt.testing.kit import S, acting, get, node, run, sense, watch, written
from aroa_bt.testing.maps import clear, free_box, occupy, occupy_box
from aroa_bt.core.waypoints import Waypoint

P = Params()


def at(kit, pose=Pose(0.0, 0.0, 0.0), route=((0.0, 2.0),)):
    """The rover at ``pose``, the route, a map with the floor seen all round."""
    kit.rover.report(pose)
    kit.obstacles.clear()
    sense(kit)
    blackboard_set("/route", route if isinstance(route, Route) else Route.of(route))
    m = kit.map_at(pose)
    free_box(m, pose.x - 3.0, pose.y - 3.0, pose.x + 3.0, pose.y + 3.0)
    return m


def pole(m, x, y, r=0.06):
    """The cells of a pole of radius r at (x, y)."""
    pts = [(x + dx * 0.04, y + dy * 0.04) for dx in range(-2, 3) for dy in range(-2, 3)
           if math.hypot(dx * 0.04, dy * 0.04) <= r + 1e-9]
    occupy(m, pts)


# ---------------------------------------------------------------------------------- TrackStatic
def test_a_pole_nearer_than_the_camera_measures_is_not_called_gone(kit):
    """A pole 0.37 m ahead, under the camera's minimum range: the map held it, then lost it (what
    an IR ranger alone saw, its free beam may clear). Nothing shows it leaving, so it is still
    there: static at 0.37 m (and the tree backs away to see it), not "dynamic (it left the way)",
    which resumed the route into the pole."""
    m = at(kit)
    pole(m, 0.0, 0.37 + 0.06)
    b = acting(kit, detours.TrackStatic)
    blackboard_set("/confirm_wait", 1.0)

    def lost(i):
        if i == 2:
            clear(m)
            free_box(m, -3.0, -3.0, 3.0, 3.0)

    statuses = watch(kit, b, 30, move=lost)
    assert not kit.events(DYNAMIC)
    assert statuses[-1] == S.SUCCESS and kit.events(STATIC)
    assert get("/confirmed_distance") == pytest.approx(0.37, abs=0.03)
    assert set(kit.rover.commands) == {Command.STOP}


def test_an_obstacle_the_camera_can_see_leaving_is_still_called_dynamic(kit):
    m = at(kit)
    pole(m, 0.0, 0.9)
    b = acting(kit, detours.TrackStatic)
    statuses = watch(kit, b, 30, move=lambda i: clear(m) if i == 2 else None)
    assert statuses[-1] == S.FAILURE
    assert kit.events(DYNAMIC) == ["obstacle dynamic (it left the way): resuming the route"]


# ---------------------------------------------------------------------------------- turns
def test_a_turn_in_place_stops_when_the_map_shows_a_pole_in_its_sweep_part_way(kit):
    """The sweep was clear when the turn began; a pole beside the rover (out of view) comes onto
    the map as it turns. The turn stops there (STOP, FAILURE) and leaves the mission to the
    recovery: it used to push on against the pole until "turn not done in 30 s" ended it."""
    pose = Pose(0.0, 0.0, 0.0)
    m = at(kit, pose)
    blackboard_set("/goal", Waypoint(-1.0, 0.0))  # a quarter turn left
    b = acting(kit, path.TurnToBearing)
    kit.rover.report()
    sense(kit)
    assert run(b) == S.RUNNING and kit.rover.last == (Command.TURN_LEFT, -90.0)
    kit.rover.report(Pose(0.0, 0.0, -20.0))  # turning
    sense(kit)
    assert run(b) == S.RUNNING and kit.rover.last[0] == Command.TURN_LEFT
    pole(m, -0.26, 0.10)  # left of the front corner: the footprint turning on sweeps it
    kit.rover.report(Pose(0.0, 0.0, -25.0))
    sense(kit)
    assert run(b) == S.FAILURE and kit.rover.last[0] == Command.STOP
    assert not written("/abort_reason")  # not the end of the mission: the recovery takes it
    assert "no room to turn on" in b.decorated.feedback_message


def test_a_turn_in_place_with_its_sweep_clear_goes_on(kit):
    pose = Pose(0.0, 0.0, 0.0)
    m = at(kit, pose)
    pole(m, 0.0, -0.45)  # behind, outside the disc the footprint sweeps
    blackboard_set("/goal", Waypoint(-1.0, 0.0))
    b = acting(kit, path.TurnToBearing)
    for heading in (0.0, -30.0, -60.0):
        kit.rover.report(Pose(0.0, 0.0, heading))
        sense(kit)
        assert run(b) == S.RUNNING and kit.rover.last[0] == Command.TURN_LEFT


# ---------------------------------------------------------------------------------- PlanDetour
def _detour_route(corners, goal=(0.0, 2.0)):
    route = Route.of([goal])
    return route.with_detour(corners)


def test_plan_detour_keeps_the_clear_detour_it_drives_against_a_hardly_shorter_one(kit):
    """A box a little more to the left: the plan's shortest way is round its right, the detour
    being driven goes round its left and is clear, a few centimetres longer. It is kept: the
    detour flipped between far left and far right at the edge of a pole field."""
    m = at(kit)
    occupy_box(m, -0.28, 0.9, 0.24, 1.0)
    left = [(-0.58, 0.95), (0.0, 2.0)]
    blackboard_set("/route", _detour_route(left[:1]))
    b = node(kit, detours.PlanDetour)
    assert run(b) == S.SUCCESS
    assert get("/detour") == tuple(left) and get("/turn_side") == "LEFT"
    # Without the detour, the plan goes right.
    blackboard_set("/route", Route.of([(0.0, 2.0)]))
    assert run(b) == S.SUCCESS and get("/turn_side") == "RIGHT"


def test_plan_detour_replaces_a_detour_a_new_plan_beats_by_the_margin(kit):
    m = at(kit)
    occupy_box(m, -0.28, 0.9, 0.24, 1.0)
    far_left = [(-1.4, 0.3), (-1.4, 1.6), (0.0, 2.0)]  # clear, but 1.5 m longer
    blackboard_set("/route", _detour_route(far_left[:2]))
    b = node(kit, detours.PlanDetour)
    assert run(b) == S.SUCCESS and get("/turn_side") == "RIGHT" and get("/detour") != tuple(far_left)


def test_plan_detour_replaces_a_detour_the_map_shows_blocked(kit):
    m = at(kit)
    occupy_box(m, -0.28, 0.9, 0.24, 1.0)
    occupy_box(m, -0.7, 0.5, -0.5, 1.4)  # the left way is walled off now
    blackboard_set("/route", _detour_route([(-0.58, 0.95)]))
    b = node(kit, detours.PlanDetour)
    assert run(b) == S.SUCCESS and get("/turn_side") == "RIGHT"


# ---------------------------------------------------------------------------------- missions
POLE_SEEDS = (3, 7)


@pytest.mark.slow
@pytest.mark.parametrize("seed", POLE_SEEDS)
def test_pole_fields_are_crossed_without_touching_a_pole(seed):
    from aroa_bt.app.mission import load_mission
    from aroa_bt.app.rig import build_rig
    from aroa_bt.app.runner import Run
    from aroa_bt.testing import worlds

    case = worlds.make("poles", seed)
    with tempfile.TemporaryDirectory() as folder:
        mission = load_mission(case.write(Path(folder), "aroa", seed, {"time_limit": 600.0}))
        result = Run(mission, build_rig(mission, fast=True, seed=seed)).execute()
    assert result.arrived and result.collisions == 0, result.reason
