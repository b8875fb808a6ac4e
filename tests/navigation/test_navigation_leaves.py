"""Each navigation leaf alone, ticked against the mocks and a manual clock: every outcome and
what it requested, sent and wrote."""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest

from aroa_bt.behaviours import detours, following, recovery, safety, sensing
from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.core.frames import bearing_deg
from aroa_bt.core.params import Params
from aroa_bt.perception.footprint import corridor_nearest, footprint_hits, swept_clear
from aroa_bt.perception.planner import Plan, Planner, inflation_radius
from aroa_bt.core.record import DYNAMIC, RECOVERY, SIDE_CHOSEN, STATIC, WAYPOINT_INSERTED, WAYPOINT_REACHED, WAYPOINT_SKIPPED
from aroa_bt.core.route import Route
from aroa_bt.testing import blackboard_set
from aroa_bt.testing.maps import free_box, clear, occupied_points, occupy, occupy_box, unseen_depth, wide_face, with_wide
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.testing.kit import S, acting, get, make_kit, node, run, sense, watch, written

STOP, FWD, BACK = Command.STOP, Command.FORWARD, Command.BACKWARD
P = Params()


def at(kit, pose=Pose(0.0, 0.0, 0.0), route=((0.0, 2.0),), seen=True):
    """The rover at ``pose`` (telemetry and the sense snapshot), the route, an empty map."""
    kit.rover.report(pose)
    kit.obstacles.clear()
    sense(kit)
    if route is not None:
        blackboard_set("/route", route if isinstance(route, Route) else Route.of(route))
    m = kit.map_at(pose)
    if seen:  # the floor seen all round: only what a test puts there is an obstacle
        free_box(m, pose.x - 3.0, pose.y - 3.0, pose.x + 3.0, pose.y + 3.0)
    return m


# ---------------------------------------------------------------------------------- UpdateMap
def test_update_map_needs_two_frames_and_remembers_the_blind_zone(kit):
    b = node(kit, sensing.UpdateMap)
    assert run(b) == S.SUCCESS and get("/local_map") is b.map  # no telemetry yet: published, untouched
    assert not b.map.occupied().any()
    pose = Pose(0.0, 0.0, 0.0)

    def frame(forward, at=pose):
        kit.clock.advance(0.1)
        kit.rover.report(at)  # no IR readings: the camera alone
        kit.obstacles.scan = with_wide(kit.obstacles.clear(), wide_face(P, 0.0, 0, forward, -0.15, 0.15))
        sense(kit)
        return run(b)

    assert frame(1.0) == S.SUCCESS
    assert not b.map.occupied().any()  # one frame never makes a cell occupied
    assert frame(1.0) == S.SUCCESS
    hit = corridor_nearest(b.map, pose, 0.2, 2.0, seen_only=True)
    assert hit is not None and hit[0] == pytest.approx(1.0, abs=0.05) and abs(hit[1]) <= 0.2
    assert b.feedback_message.endswith("cells occupied") and int(b.feedback_message.split()[0]) >= 3
    # The same scan again (same seq) adds nothing.
    before = b.map.logodds.copy()
    run(b)
    assert np.array_equal(before, b.map.logodds)
    # Driven to 0.3 m from it: under the camera's minimum range, frames that see nothing there do
    # not clear it (nearer than the camera measures is unknown, not free).
    near = Pose(0.0, 0.7, 0.0)
    for _ in range(10):
        assert frame(None, near) == S.SUCCESS
    hit = corridor_nearest(b.map, near, 0.2, 1.0, seen_only=True)
    assert hit is not None and hit[0] == pytest.approx(0.3, abs=0.05)


def test_update_map_folds_in_the_front_ir_rangers(kit):
    b = node(kit, sensing.UpdateMap)
    pose = Pose(0.0, 0.0, 0.0)
    for _ in range(2):
        kit.clock.advance(0.05)
        kit.rover.report(pose, ir_ranges=(0.25, math.nan, math.nan, math.nan))  # front-right sees 0.25 m
        sense(kit)
        assert run(b) == S.SUCCESS
    hit = corridor_nearest(b.map, pose, 0.3, 1.0, seen_only=True)
    # The right ranger sits at the front right corner: 0.15 m + 0.25 m ahead, right of centre.
    assert hit is not None and hit[0] == pytest.approx(P.robot_length / 2 + 0.25, abs=0.05) and hit[1] > 0


def test_update_map_ignores_an_invalid_pose(kit):
    b = node(kit, sensing.UpdateMap)
    for _ in range(3):
        kit.clock.advance(0.05)
        kit.rover.report(Pose(0.0, 0.0, 0.0), pose_valid=False, ir_ranges=(0.25, 0.25, math.nan, math.nan))
        sense(kit)
        assert run(b) == S.SUCCESS
    assert not b.map.occupied().any()


# ---------------------------------------------------------------------------------- PathBlocked
def test_path_blocked_on_the_map_ahead(kit):
    m = at(kit)
    occupy_box(m, -0.1, 0.8, 0.1, 0.9)
    b = node(kit, detours.PathBlocked)
    # Stopped, facing the waypoint: about to drive, so it looks.
    assert run(b) == S.SUCCESS
    assert get("/obstacle_distance") == pytest.approx(0.82, abs=0.03) and abs(get("/obstacle_offset")) <= 0.1 + 1e-9
    kit.ctx.link.send(FWD)
    sense(kit)
    assert run(b) == S.SUCCESS


@pytest.mark.parametrize("box, why", [((-0.1, 1.1, 0.1, 1.2), "clear for 1.00 m"),   # beyond detect_range
                                      ((0.25, 0.5, 0.4, 0.6), "clear for 1.00 m")])   # beside the corridor
def test_path_blocked_clear(kit, box, why):
    m = at(kit)
    occupy_box(m, *box)
    b = node(kit, detours.PathBlocked)
    assert run(b) == S.FAILURE and b.feedback_message == why and not written("/obstacle_distance")


def test_path_blocked_sees_the_corridor_to_its_edges(kit):
    # The corridor is as wide as the footprint plus half the plan's margin: 0.18 m each side.
    m = at(kit)
    occupy(m, [(0.16, 0.7)])
    b = node(kit, detours.PathBlocked)
    assert run(b) == S.SUCCESS and get("/obstacle_offset") == pytest.approx(0.16, abs=0.021)
    clear(m)
    occupy(m, [(-0.16, 0.7)])
    assert run(b) == S.SUCCESS and get("/obstacle_offset") == pytest.approx(-0.16, abs=0.021)


def test_path_blocked_ignores_what_lies_past_the_waypoint(kit):
    m = at(kit, route=[(0.0, 0.5)])
    occupy_box(m, -0.1, 0.8, 0.1, 0.9)  # 0.3 m past the waypoint, past the footprint's front there
    b = node(kit, detours.PathBlocked)
    assert run(b) == S.FAILURE and b.feedback_message.startswith("clear for 0.65")


def test_path_blocked_off_while_turning_or_not_facing(kit):
    m = at(kit)
    occupy_box(m, -0.1, 0.8, 0.1, 0.9)
    b = node(kit, detours.PathBlocked)
    kit.ctx.link.send(Command.TURN_RIGHT, 30.0)
    kit.rover.report()  # taken: turning
    sense(kit)
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    assert run(b) == S.FAILURE and b.feedback_message == "not driving"
    kit.ctx.link.send(STOP)
    kit.rover.report(Pose(0.0, 0.0, 30.0))
    sense(kit)
    assert run(b) == S.FAILURE and b.feedback_message == "not driving"  # faces 30 deg off the waypoint


# ---------------------------------------------------------------------------------- TrackStatic
def test_track_static_confirms_over_the_frames_of_the_wait(kit):
    m = at(kit)
    occupy_box(m, -0.1, 0.8, 0.1, 0.9)
    b = acting(kit, detours.TrackStatic)
    statuses = watch(kit, b, 30)
    # confirm_wait (2 s) from the first tick, at 10 frames a second.
    assert set(statuses[:-1]) == {S.RUNNING} and statuses[-1] == S.SUCCESS and len(statuses) in (21, 22)
    assert get("/confirmed_distance") == pytest.approx(0.82, abs=0.03)
    assert set(kit.rover.commands) == {STOP}  # held still while watching
    assert kit.events(STATIC) == [f"static obstacle at 0.82 m (tracked over {len(statuses)} frames)"]


def test_track_static_waits_for_enough_frames(kit):
    m = at(kit)
    occupy_box(m, -0.1, 0.8, 0.1, 0.9)
    b = acting(kit, detours.TrackStatic)
    assert run(b) == S.RUNNING  # the first frame
    # 3 s with no new frame: the wait is over but it has seen only one.
    assert watch(kit, b, 30, new_scans=False) == [S.RUNNING] * 30
    assert b.decorated.feedback_message == "watching: 1 frames"
    statuses = watch(kit, b, 10)
    assert statuses[-1] == S.SUCCESS and len(statuses) == 4  # four more frames make five


def test_track_static_calls_a_moving_obstacle_dynamic(kit):
    m = at(kit)
    occupy_box(m, -0.1, 0.8, 0.1, 0.9)

    def approach(i):
        if i == 5:
            clear(m)
            occupy_box(m, -0.1, 0.6, 0.1, 0.7)  # it came 0.2 m nearer

    b = acting(kit, detours.TrackStatic)
    statuses = watch(kit, b, 30, move=approach)
    assert statuses[-1] == S.FAILURE and len(statuses) == 6
    assert kit.events(DYNAMIC) == ["obstacle dynamic (it moved): resuming the route"]
    assert not written("/confirmed_distance")


def test_track_static_calls_an_obstacle_that_leaves_dynamic(kit):
    m = at(kit)
    occupy_box(m, -0.1, 0.8, 0.1, 0.9)

    def leave(i):
        if i == 4:
            clear(m)

    b = acting(kit, detours.TrackStatic)
    statuses = watch(kit, b, 30, move=leave)
    assert statuses[-1] == S.FAILURE and len(statuses) == 7  # three frames without it
    assert kit.events(DYNAMIC) == ["obstacle dynamic (it left the way): resuming the route"]


def test_track_static_follows_what_the_camera_cannot_see_as_the_map_remembers_it(kit):
    """The unseen depth behind a face, in the corridor: the camera cannot watch it, but it has
    not left the way. Calling it dynamic would let the rover creep on into it, a tick at a time."""
    m = at(kit)
    occupy(m, [(0.30, 0.30)])  # the face, beside the corridor
    unseen_depth(m, [(0.18, 0.30), (0.22, 0.30), (0.26, 0.30)])  # its depth, in the corridor
    b = acting(kit, detours.TrackStatic)
    statuses = watch(kit, b, 30)
    assert statuses[-1] == S.SUCCESS and get("/confirmed_distance") == pytest.approx(0.30, abs=0.03)
    assert not kit.events(DYNAMIC)


def test_track_static_an_edge_on_box_filling_in_is_static(kit):
    """An edge-on box: the map fills in its sides frame by frame, so the nearest point wanders
    sideways, but its near side stays where it is."""
    m = at(kit)
    occupy(m, [(0.02, 0.78)])  # the edge

    def fill(i):
        occupy(m, [(0.02 + 0.04 * (i + 1), 0.82 + 0.04 * (i + 1)), (0.02 - 0.04 * (i + 1), 0.82 + 0.04 * (i + 1))])

    b = acting(kit, detours.TrackStatic)
    statuses = watch(kit, b, 30, move=lambda i: fill(min(i, 3)))
    assert statuses[-1] == S.SUCCESS and get("/confirmed_distance") == pytest.approx(0.78, abs=0.03)


def test_track_static_confirm_wait_port(kit):
    m = at(kit)
    occupy_box(m, -0.1, 0.8, 0.1, 0.9)
    blackboard_set("/confirm_wait", 1.0)  # the XML's confirm_wait="1.0"
    b = acting(kit, detours.TrackStatic)
    statuses = watch(kit, b, 30)
    assert statuses[-1] == S.SUCCESS and len(statuses) in (11, 12)  # 1 s, not the parameter's 2 s


# ---------------------------------------------------------------------------------- PlanDetour
def test_plan_detour_goes_round_the_free_side(kit):
    m = at(kit)
    occupy_box(m, -0.5, 0.8, 0.1, 1.0)  # most of the box is left of the way
    b = node(kit, detours.PlanDetour)
    assert run(b) == S.SUCCESS
    detour = get("/detour")
    assert detour[-1] == pytest.approx((0.0, 2.0)) and len(detour) >= 2
    assert get("/turn_side") == "RIGHT" and 0.0 < get("/free_heading") < 90.0
    planner, r = Planner(m, P), inflation_radius(P)
    legs = [(0.0, 0.0)] + list(detour)
    assert all(planner.segment_clear(a, b_, r) for a, b_ in zip(legs, legs[1:]))
    assert len(kit.events(SIDE_CHOSEN)) == 1 and kit.events(SIDE_CHOSEN)[0].startswith("static: avoiding right along a")


def test_plan_detour_mirrored_goes_left(kit):
    m = at(kit)
    occupy_box(m, -0.1, 0.8, 0.5, 1.0)
    b = node(kit, detours.PlanDetour)
    assert run(b) == S.SUCCESS and get("/turn_side") == "LEFT" and -90.0 < get("/free_heading") < 0.0


def test_plan_detour_no_way_names_the_waypoint(kit):
    m = at(kit)
    for x0, y0, x1, y1 in ((-0.6, 1.4, 0.6, 1.5), (-0.6, 2.5, 0.6, 2.6), (-0.6, 1.4, -0.5, 2.6), (0.5, 1.4, 0.6, 2.6)):
        occupy_box(m, x0, y0, x1, y1)  # a closed room round the waypoint
    b = node(kit, detours.PlanDetour)
    assert run(b) == S.FAILURE and get("/no_way") == Waypoint(0.0, 2.0) and not written("/detour")
    assert b.feedback_message == "no way to (0.00, 2.00)"
    # The room opens (what closed it walked away): the way found takes back the "no way".
    free_box(m, -0.6, 1.4, 0.6, 1.5)
    assert run(b) == S.SUCCESS and not written("/no_way")


def test_plan_detour_never_chooses_again_the_way_it_stopped_on_with_the_obstacle_in_its_envelope(kit):
    """A pole 0.20 m right of the detour leg being driven: clear of the planner's inflation
    (0.1915 m) but in the obstacle envelope (0.2215 m). The rover stopped for it; keeping that
    way, it stopped again at once, for ever. The way chosen keeps the pole out of the envelope."""
    corner = Waypoint(0.0, 2.0, True)
    m = at(kit, route=Route(points=(corner, Waypoint(0.0, 3.0)), reached=(), inserted=(corner,), skipped=()))
    occupy(m, [(0.22, 0.9)])  # its cell's near side 0.20 m from the leg
    planner = Planner(m, P)
    assert planner.segment_clear((0.0, 0.0), (0.0, 2.0), inflation_radius(P))
    assert not planner.segment_clear((0.0, 0.0), (0.0, 2.0), P.envelope_half_width, beside_start=False)
    b = node(kit, detours.PlanDetour)
    assert run(b) == S.SUCCESS
    detour = get("/detour")
    assert detour[-1] == pytest.approx((0.0, 3.0))
    assert planner.segment_clear((0.0, 0.0), detour[0], P.envelope_half_width, beside_start=False)


def test_plan_detour_never_keeps_a_way_whose_first_corner_has_the_obstacle_before_its_front(kit):
    """A pole just past the corner of the detour being driven (which turns left there), its cell's near side 0.175 m
    beside the leg's line: clear of the leg and of the envelope round it, but in the corridor
    PathBlocked checks out to where the front stops past the corner. Kept as the way being
    driven (the new plan is hardly shorter), the rover stopped for it at once, confirmed it and
    kept it again, 132 times (slalom seed 4). The way chosen is one PathBlocked lets it drive."""
    pose, corner = Pose(-0.015, 0.0, 0.0), Waypoint(-0.015, 0.85, True)
    m = at(kit, pose=pose, route=Route(points=(corner, Waypoint(-0.6, 3.0)), reached=(), inserted=(corner,), skipped=()))
    occupy(m, [(0.18, 1.02)])
    planner = Planner(m, P)
    assert planner.segment_clear((pose.x, pose.y), (corner.x, corner.y), P.envelope_half_width, beside_start=False)
    assert detours.blocked_on_the_way(P, m, pose, following.reach(P, pose, corner)) is not None
    b = node(kit, detours.PlanDetour)
    assert run(b) == S.SUCCESS
    detour = get("/detour")
    assert detour[0] != pytest.approx((corner.x, corner.y)) and detour[-1] == pytest.approx((-0.6, 3.0))
    facing = Pose(pose.x, pose.y, bearing_deg(pose.x, pose.y, *detour[0]))
    length = min(following.reach(P, facing, Waypoint(*detour[0])), P.detect_range)
    assert detours.blocked_on_the_way(P, m, facing, length) is None


def test_plan_detour_without_a_goal_fails(kit):
    at(kit, route=Route())
    assert run(node(kit, detours.PlanDetour)) == S.FAILURE and not written("/detour")


# ---------------------------------------------------------------------------------- TurnToFree
def turn_setup(kit, heading, detour, side="RIGHT"):
    m = at(kit)
    blackboard_set("/free_heading", heading)
    blackboard_set("/turn_side", side)
    blackboard_set("/detour", tuple(detour))
    return m


def step(kit, b, report=True):
    kit.clock.advance(1 / 30)
    if report:
        kit.rover.report()
    sense(kit)
    return run(b)


def test_turn_to_free_turns_straight_there_and_looks_with_a_fresh_frame(kit):
    m = turn_setup(kit, 40.0, [(0.6, 0.7), (0.0, 2.0)])
    occupy_box(m, -0.2, 0.8, 0.2, 0.9)  # what it avoids, straight ahead
    b = acting(kit, detours.TurnToFree)
    assert run(b) == S.RUNNING and kit.rover.last == (Command.TURN_RIGHT, 40.0)  # straight to it, no 10 deg step
    assert step(kit, b) == S.RUNNING and kit.rover.commands == [Command.TURN_RIGHT]  # turning
    kit.clock.advance(1 / 30)
    kit.rover.finish_turn()
    sense(kit)
    # Done, but the newest frame is from before the turn: wait for one taken after it.
    assert run(b) == S.RUNNING and kit.rover.last[0] == STOP
    assert b.decorated.feedback_message == "waiting for a frame taken after the turn"
    kit.clock.advance(1 / 30)
    kit.obstacles.clear()
    sense(kit)
    assert run(b) == S.SUCCESS and b.decorated.feedback_message == "clear at 40.0 deg"
    assert kit.rover.commands == [Command.TURN_RIGHT, STOP]


def test_turn_to_free_already_facing_looks_at_once(kit):
    turn_setup(kit, 1.0, [(0.0, 2.0)])
    b = acting(kit, detours.TurnToFree)
    assert run(b) == S.SUCCESS and kit.rover.commands == [STOP]


def test_turn_to_free_steps_to_the_side_when_the_new_heading_is_blocked(kit):
    m = turn_setup(kit, -30.0, [(-0.6, 1.0), (0.0, 2.0)], side="LEFT")
    b = acting(kit, detours.TurnToFree)
    assert run(b) == S.RUNNING and kit.rover.last == (Command.TURN_LEFT, -30.0)
    occupy_box(m, -0.45, 0.55, -0.25, 0.7)  # seen after the turn: something along the first leg
    targets, status = [-30.0], S.RUNNING
    for _ in range(20):
        kit.clock.advance(0.1)
        kit.rover.finish_turn()
        sense(kit)
        assert run(b) == S.RUNNING and kit.rover.last[0] == STOP  # done: waits for a fresh frame
        kit.clock.advance(0.1)
        kit.obstacles.clear()
        sense(kit)
        status = run(b)
        if status != S.RUNNING:
            break
        assert kit.rover.last[0] == Command.TURN_LEFT
        targets.append(kit.rover.last[1])
    # Fallback steps of scan_step (10 deg) to the chosen side, until the first leg's corridor is clear.
    assert status == S.SUCCESS and len(targets) >= 2
    assert targets == pytest.approx([-30.0 - 10.0 * i for i in range(len(targets))])
    pose = kit.rover.pose
    assert pose.heading == pytest.approx(targets[-1])
    assert corridor_nearest(m, pose, following.detect_half_width(P), 1.0) is None
    before = Pose(0.0, 0.0, targets[-2])
    assert corridor_nearest(m, before, following.detect_half_width(P), 1.0) is not None


def test_turn_to_free_gives_up_past_scan_max_total(kit):
    m = turn_setup(kit, 40.0, [(0.6, 0.7), (0.0, 2.0)])
    blackboard_set("/scan_max_total", 5.0)  # not even one 10 deg step
    b = acting(kit, detours.TurnToFree)
    run(b)
    occupy_box(m, 0.25, 0.25, 0.45, 0.4)  # found along the new heading
    kit.clock.advance(0.1)
    kit.rover.finish_turn()
    sense(kit)
    run(b)
    kit.clock.advance(0.1)
    kit.obstacles.clear()
    sense(kit)
    assert run(b) == S.FAILURE and b.decorated.feedback_message == "still blocked: planning again"
    assert kit.rover.last[0] == STOP and not written("/abort_reason")  # the avoidance plans again


def test_turn_to_free_refuses_a_turn_whose_footprint_hits(kit):
    m = turn_setup(kit, 90.0, [(1.0, 0.0), (0.0, 2.0)])
    occupy(m, [(0.22, 0.02)])  # clear of the footprint now and at 90 deg, in the way of its corner
    hw, hl = P.robot_width / 2 + P.plan_margin / 2, P.robot_length / 2 + P.plan_margin / 2
    px, py = np.array([0.22]), np.array([0.02])
    assert not footprint_hits(px, py, 0.0, 0.0, 0.0, hw, hl).any()
    assert not footprint_hits(px, py, 0.0, 0.0, 90.0, hw, hl).any()
    b = acting(kit, detours.TurnToFree)
    assert run(b) == S.FAILURE and b.decorated.feedback_message == "no room to turn"
    assert kit.rover.commands == [STOP]


def test_turn_to_free_a_turn_the_pose_does_not_follow_aborts(kit):
    turn_setup(kit, 40.0, [(0.6, 0.7), (0.0, 2.0)])
    b = acting(kit, detours.TurnToFree)
    run(b)
    kit.clock.advance(0.1)
    kit.rover.report(state=STOP)  # took the turn, says done, heading still 0
    sense(kit)
    assert run(b) == S.FAILURE
    assert get("/abort_reason").startswith("scan pose not updated after a turn")
    assert kit.rover.last[0] == STOP


# ---------------------------------------------------------------------------------- InsertDetour
def test_insert_detour_replaces_the_old_detour(kit):
    old = Route.of([(0.0, 2.0), (1.0, 2.0)]).with_detour([(0.5, 0.5)])
    blackboard_set("/route", old)
    blackboard_set("/detour", ((0.4, 0.8), (0.4, 1.4), (0.0, 2.0)))
    b = node(kit, detours.InsertDetour)
    assert run(b) == S.SUCCESS
    new = get("/route_out")
    assert [(w.x, w.y, w.inserted) for w in new.points] == [(0.4, 0.8, True), (0.4, 1.4, True),
                                                            (0.0, 2.0, False), (1.0, 2.0, False)]
    assert kit.events(WAYPOINT_INSERTED) == ["new waypoints (0.40, 0.80), (0.40, 1.40)"]


def test_insert_detour_straight_to_the_goal_drops_the_old_detour(kit):
    blackboard_set("/route", Route.of([(0.0, 2.0)]).with_detour([(0.5, 0.5)]))
    blackboard_set("/detour", ((0.0, 2.0),))
    assert run(node(kit, detours.InsertDetour)) == S.SUCCESS
    assert get("/route_out").points == (Waypoint(0.0, 2.0),)
    assert kit.events(WAYPOINT_INSERTED) == ["new waypoints none (straight to the goal)"]


# ---------------------------------------------------------------------------------- ReplanIfBlocked
def test_replan_if_blocked_leaves_a_clear_leg(kit):
    at(kit)
    b = node(kit, detours.ReplanIfBlocked)
    assert run(b) == S.SUCCESS and b.feedback_message == "leg clear" and not written("/route_out")


def _watched_static(kit, b, seconds=P.replan_period, dt=1 / 30):
    """Tick ``b`` frame by frame for ``seconds`` (the map unchanged): what blocks the leg is
    watched, not planned around, until it has stayed that long."""
    assert run(b) == S.SUCCESS and b.feedback_message == "leg blocked by something not yet static: watching"
    for _ in range(round(seconds / dt) - 1):
        kit.clock.advance(dt)
        assert run(b) == S.SUCCESS and not written("/route_out")
    kit.clock.advance(dt + 1e-6)


def _frames(kit, b, seconds, dt=1 / 30):
    """Advance ``seconds`` ticking ``b`` every frame (the map unchanged): the statuses."""
    statuses = []
    for _ in range(round(seconds / dt)):
        kit.clock.advance(dt)
        statuses.append(run(b))
    return statuses


def test_replan_if_blocked_replans_then_waits_a_period(kit):
    m = at(kit, route=[(0.0, 2.5)])
    occupy_box(m, -0.2, 1.5, 0.1, 1.6)  # on the leg, beyond detect_range
    b = node(kit, detours.ReplanIfBlocked)
    _watched_static(kit, b)
    assert run(b) == S.RUNNING and b.feedback_message == "replanned"
    new = get("/route_out")
    assert new.front.inserted and new.goal == Waypoint(0.0, 2.5)
    assert all(w.inserted for w in new.points[:-1])
    assert Planner(m, P).segment_clear((0.0, 0.0), (new.front.x, new.front.y), inflation_radius(P))
    assert len(kit.events(WAYPOINT_INSERTED)) == 1
    # within replan_period: no new plan, the leg still blocked
    assert set(_frames(kit, b, 0.5)) == {S.SUCCESS} and b.feedback_message == "leg blocked: waiting to plan again"
    assert _frames(kit, b, 0.6).count(S.RUNNING) == 1 and len(kit.events(WAYPOINT_INSERTED)) == 2
    # The new route on the blackboard (route_out is wired to route in the tree): its leg is clear.
    blackboard_set("/route", get("/route_out"))
    assert run(b) == S.SUCCESS and b.feedback_message == "leg clear"


def test_replan_if_blocked_drives_on_when_the_best_way_is_the_one_being_driven(kit, monkeypatch):
    """The leg to the detour's corner counts as blocked, and the planner's best way is that same
    detour: the route is left as it is (writing it again every replan_period cut short, each time,
    the turn on to it, which waits turn_rest standing still: the rover never moved)."""
    corner = Waypoint(-0.6, 1.0, True)
    m = at(kit, route=Route(points=(corner, Waypoint(0.0, 2.5)), reached=(), inserted=(corner,), skipped=()))
    occupy_box(m, -0.34, 0.46, -0.26, 0.54)  # on the leg to the corner
    monkeypatch.setattr(detours.Planner, "plan",
                        lambda self, start, goal: Plan(((-0.6, 1.0), (0.0, 2.5)), 2.8, False))
    b = node(kit, detours.ReplanIfBlocked)
    _watched_static(kit, b)
    assert run(b) == S.SUCCESS and b.feedback_message == "leg blocked: the best way is this one"
    assert not written("/route_out") and not kit.events(WAYPOINT_INSERTED)


def test_replan_if_blocked_no_way_writes_the_waypoint(kit):
    m = at(kit)
    for box in ((-0.6, 1.4, 0.6, 1.5), (-0.6, 2.5, 0.6, 2.6), (-0.6, 1.4, -0.5, 2.6), (0.5, 1.4, 0.6, 2.6)):
        occupy_box(m, *box)
    b = node(kit, detours.ReplanIfBlocked)
    _watched_static(kit, b)
    assert run(b) == S.SUCCESS and b.feedback_message == "leg blocked, no way around"
    assert get("/no_way") == Waypoint(0.0, 2.0) and not written("/route_out")
    free_box(m, 0.5, 1.4, 0.6, 2.6)  # the room opens on the right
    assert set(_frames(kit, b, P.replan_period - 0.1)) == {S.SUCCESS}
    kit.clock.advance(0.1 + 1e-6)
    assert run(b) == S.RUNNING and b.feedback_message == "replanned" and not written("/no_way")
    blackboard_set("/no_way", Waypoint(0.0, 2.0))
    free_box(m, -0.6, 1.4, 0.6, 1.5)  # and in front: the leg is clear, the old "no way" goes
    assert run(b) == S.SUCCESS and b.feedback_message == "leg clear" and not written("/no_way")


def test_replan_if_blocked_waits_for_a_person_crossing_and_plans_round_one_who_stops(kit):
    """A person (0.4 m across) walks over the leg 1.8 m ahead at 0.6 m/s, frame by frame: each
    cell of them is solid for a fraction of a second, so the leg is watched, never planned round
    (the corners planned round them were driven after they had gone). The same person stopping
    on the leg is static once they have stood there ``replan_period``: then it plans."""
    m = at(kit, route=[(0.0, 3.5)])
    b = node(kit, detours.ReplanIfBlocked)
    dt, x, blocked = 1 / 30, -1.2, 0
    while x < 1.2:
        free_box(m, -3.0, 1.55, 3.0, 2.05)
        occupy_box(m, x - 0.2, 1.6, x + 0.2, 2.0)
        status = run(b)
        assert status == S.SUCCESS and not written("/route_out"), f"person at x={x:.2f}"
        blocked += b.feedback_message.startswith("leg blocked")
        kit.clock.advance(dt)
        x += 0.6 * dt
    assert blocked >= 30 and kit.events(WAYPOINT_INSERTED) == []
    # The trail gone, the leg is clear again.
    free_box(m, -3.0, 1.55, 3.0, 2.05)
    assert run(b) == S.SUCCESS and b.feedback_message == "leg clear"
    # A person who walks onto the leg and stops there.
    kit.clock.advance(dt)
    occupy_box(m, -0.2, 1.6, 0.2, 2.0)
    _watched_static(kit, b)
    assert run(b) == S.RUNNING and b.feedback_message == "replanned"
    assert len(kit.events(WAYPOINT_INSERTED)) == 1


def test_replan_if_blocked_without_a_route(kit):
    at(kit, route=Route())
    assert run(node(kit, detours.ReplanIfBlocked)) == S.SUCCESS


# ---------------------------------------------------------------------------------- SkipUnreachable
def test_skip_unreachable_keeps_a_reachable_waypoint(kit):
    at(kit)
    b = node(kit, detours.SkipUnreachable)
    assert run(b) == S.FAILURE and b.feedback_message == "next waypoint reachable" and not written("/route_out")


def test_skip_unreachable_skips_a_waypoint_inside_an_obstacle(kit):
    m = at(kit, route=Route.of([(0.0, 1.5), (1.0, 2.5)]).with_detour([(0.5, 0.5)]))
    occupy_box(m, -0.35, 1.15, 0.35, 1.85)
    b = node(kit, detours.SkipUnreachable)
    assert run(b) == S.SUCCESS
    new = get("/route_out")
    assert new.points == (Waypoint(1.0, 2.5),) and new.skipped == (Waypoint(0.0, 1.5),)
    assert kit.events(WAYPOINT_SKIPPED) == ["waypoint (0.00, 1.50) unreachable: inside an obstacle; skipped"]


def test_skip_unreachable_a_small_obstacle_on_the_waypoint_leaves_room(kit):
    m = at(kit, route=[(0.0, 1.5)])
    occupy_box(m, 0.2, 1.4, 0.3, 1.6)  # beside the waypoint: the rover still fits within its radius
    assert run(node(kit, detours.SkipUnreachable)) == S.FAILURE


def test_skip_unreachable_skips_a_waypoint_with_no_way(kit):
    at(kit)
    blackboard_set("/no_way", Waypoint(0.0, 2.0))
    b = node(kit, detours.SkipUnreachable)
    assert run(b) == S.SUCCESS and get("/route_out").skipped == (Waypoint(0.0, 2.0),)
    assert kit.events(WAYPOINT_SKIPPED) == ["waypoint (0.00, 2.00) unreachable: no way to it on the map; skipped"]


def test_skip_unreachable_waits_before_giving_a_waypoint_up():
    kit = make_kit()  # unreachable_confirm 3 s: a person passing the waypoint does not make it unreachable
    m = at(kit, route=[(0.0, 1.5)])
    occupy_box(m, -0.35, 1.15, 0.35, 1.85)
    b = node(kit, detours.SkipUnreachable)
    assert run(b) == S.FAILURE and b.feedback_message.endswith("watching")
    kit.clock.advance(Params().unreachable_confirm)
    assert run(b) == S.SUCCESS and get("/route_out").skipped == (Waypoint(0.0, 1.5),)


def test_skip_unreachable_fails_the_mission_when_told_to():
    kit = make_kit(Params(unreachable="fail", unreachable_confirm=0.0))
    m = at(kit, route=[(0.0, 1.5)])
    occupy_box(m, -0.35, 1.15, 0.35, 1.85)
    b = node(kit, detours.SkipUnreachable)
    assert run(b) == S.FAILURE
    assert get("/abort_reason") == "waypoint (0.00, 1.50) unreachable: inside an obstacle"
    assert not written("/route_out") and not kit.events(WAYPOINT_SKIPPED)


def test_skip_unreachable_goal_outside_the_map_is_not_judged(kit):
    at(kit, route=[(0.0, 4.0)])
    assert run(node(kit, detours.SkipUnreachable)) == S.FAILURE
    at(kit, route=Route())
    assert run(node(kit, detours.SkipUnreachable)) == S.FAILURE


# ---------------------------------------------------------------------------------- ForwardClear
def test_forward_clear_on_an_empty_map(kit):
    at(kit)
    b = node(kit, following.ForwardClear)
    assert run(b) == S.SUCCESS and b.feedback_message == "clear"


def test_forward_clear_not_without_a_frame(kit):
    kit.rover.report()
    sense(kit)  # no frame yet: nothing on /scan
    kit.map_at()
    blackboard_set("/route", Route.of([(0.0, 2.0)]))
    b = node(kit, following.ForwardClear)
    assert run(b) == S.FAILURE and b.feedback_message.startswith("not driving towards what the camera cannot see")


def test_forward_clear_blind_camera_has_hysteresis(kit):
    at(kit)
    b = node(kit, following.ForwardClear)
    kit.obstacles.set(valid_fraction=0.1)
    sense(kit)
    assert run(b) == S.FAILURE and b.feedback_message == (
        "not driving towards what the camera cannot see (camera blind: 10% of the envelope valid)")
    for _ in range(14):  # sees again: still waits blind_clear_time (0.5 s)
        kit.clock.advance(1 / 30)
        kit.rover.report()
        kit.obstacles.clear()
        sense(kit)
        assert run(b) == S.FAILURE and "seeing again for" in b.feedback_message
    kit.clock.advance(0.1)  # 0.5 s of sight since the first clear frame
    kit.rover.report()
    kit.obstacles.clear()
    sense(kit)
    assert run(b) == S.SUCCESS


def test_forward_clear_too_close(kit):
    m = at(kit)
    occupy_box(m, -0.1, 0.40, 0.1, 0.44)  # under the camera's minimum range
    b = node(kit, following.ForwardClear)
    assert run(b) == S.FAILURE and b.feedback_message == "too close: obstacle at 0.42 m"
    clear(m)
    occupy_box(m, -0.1, 0.58, 0.1, 0.62)  # beyond stop_distance: planned around, not stopped for here
    assert run(b) == S.SUCCESS


def test_forward_clear_is_as_wide_as_the_corridor_that_stops_the_rover(kit):
    """A cell just outside the footprint's width but inside PathBlocked's corridor: the rover
    stopped for it must not be let on by this check (it would creep on a tick at a time)."""
    m = at(kit)
    res = m.resolution
    lateral = following.detect_half_width(P) - 0.004  # a cell centre there: the cell reaches into the footprint
    cx = m.center_of(*m.cell_of(lateral, 0.30))[0]
    assert P.robot_width / 2 < cx <= following.detect_half_width(P) and cx - res / 2 < P.robot_width / 2
    occupy(m, [(cx, 0.30)])
    b = node(kit, following.ForwardClear)
    assert run(b) == S.FAILURE and b.feedback_message.startswith("too close")


def test_forward_clear_near_the_waypoint_ignores_what_lies_past_it(kit):
    m = at(kit, route=[(0.0, 0.2)])
    occupy_box(m, -0.1, 0.40, 0.1, 0.44)
    assert run(node(kit, following.ForwardClear)) == S.SUCCESS


# ---------------------------------------------------------------------------------- Stuck
def test_stuck_facing_the_waypoint_too_close_or_blind(kit):
    m = at(kit)
    b = node(kit, recovery.Stuck)
    assert run(b) == S.FAILURE
    occupy_box(m, -0.1, 0.40, 0.1, 0.44)
    assert run(b) == S.SUCCESS and b.feedback_message == "too close: obstacle at 0.42 m"
    clear(m)
    kit.obstacles.set(valid_fraction=0.1)
    sense(kit)
    assert run(b) == S.SUCCESS and b.feedback_message.startswith("not driving towards what the camera cannot see")


def test_stuck_no_room_to_turn(kit):
    m = at(kit, route=[(1.0, 0.0)])  # 90 deg right
    free_box(m, -1.0, -1.0, 1.0, 1.0)
    b = node(kit, recovery.Stuck)
    assert run(b) == S.FAILURE  # room
    occupy(m, [(0.22, 0.02)])
    assert run(b) == S.SUCCESS and b.feedback_message == "no room to turn to 90.0 deg"


def test_stuck_not_at_the_waypoint_or_without_one(kit):
    m = at(kit, route=[(0.0, 0.05)])
    occupy_box(m, -0.1, 0.40, 0.1, 0.44)
    assert run(node(kit, recovery.Stuck)) == S.FAILURE
    at(kit, route=Route())
    assert run(node(kit, recovery.Stuck)) == S.FAILURE


# ---------------------------------------------------------------------------------- SpeedLimit
def test_speed_limit(kit):
    m = at(kit, route=[(0.0, 3.0)], seen=False)
    b = node(kit, following.SpeedLimit)
    assert run(b) == S.SUCCESS and get("/speed") == P.forward_speed  # nothing seen ahead yet: not free
    free_box(m, -0.5, 0.0, 0.5, 2.0)
    assert run(b) == S.SUCCESS and get("/speed") == P.cruise_speed
    occupy_box(m, -0.1, 1.2, 0.1, 1.3)
    assert run(b) == S.SUCCESS and get("/speed") == P.forward_speed
    at(kit, route=[(0.0, 0.3)])  # near the waypoint: slow
    assert run(b) == S.SUCCESS and get("/speed") == P.forward_speed
    at(kit, route=Route())
    assert run(b) == S.SUCCESS and get("/speed") == P.forward_speed


# ---------------------------------------------------------------------------------- BackUp
def back_up(kit, b, moved=None, seconds=30.0, dt=0.1):
    """Tick until the back-up ends; ``moved(t)`` gives the rover's y at time t since the start."""
    t0, statuses = kit.clock.now(), []
    while kit.clock.now() - t0 < seconds:
        kit.clock.advance(dt)
        y = moved(kit.clock.now() - t0) if moved else kit.rover.pose.y
        kit.rover.report(Pose(kit.rover.pose.x, y, 0.0))
        sense(kit)
        statuses.append(run(b))
        if statuses[-1] != S.RUNNING:
            break
    return statuses


def test_back_up_waits_then_backs_up_along_the_way_it_came(kit):
    at(kit)
    b = acting(kit, recovery.BackUp)
    start = kit.rover.pose.y
    statuses = back_up(kit, b, moved=lambda t: start - max(0.0, t - P.recovery_wait - 0.1) * P.backup_speed)
    assert statuses[-1] == S.SUCCESS
    runs = [c for c, _ in itertools.groupby(kit.rover.commands)]
    assert runs == [STOP, BACK, STOP]  # each resent every resend period
    assert all(p == P.backup_speed for _, c, p in kit.rover.sent if c == BACK)
    # Waited recovery_wait before moving, then 0.30 m at 0.05 m/s (about 6 s).
    first_back = next(t for t, c, _ in kit.rover.sent if c == BACK)
    assert first_back - kit.rover.sent[0][0] == pytest.approx(P.recovery_wait, abs=0.15)
    assert start - kit.rover.pose.y == pytest.approx(P.backup_distance, abs=0.01)
    assert kit.events(RECOVERY) == ["recovery 1: backing up 0.3 m"]


def test_back_up_that_gets_nowhere_ends_in_time(kit):
    at(kit)
    b = acting(kit, recovery.BackUp)
    statuses = back_up(kit, b)  # the rover does not move
    assert statuses[-1] == S.SUCCESS
    assert len(statuses) * 0.1 == pytest.approx(P.recovery_wait + 3 * P.backup_distance / P.backup_speed, abs=0.2)
    assert kit.rover.last[0] == STOP


def test_back_up_gives_up_safely_after_max_recoveries(kit):
    at(kit)
    b = acting(kit, recovery.BackUp)
    for i in range(int(P.max_recoveries)):
        y0 = kit.rover.pose.y
        assert back_up(kit, b, moved=lambda t: y0 - max(0.0, t - 1.1) * 0.05)[-1] == S.SUCCESS
        kit.rover.report(Pose(0.0, y0, 0.0))  # it drove back to where it was stuck
    statuses = back_up(kit, b)
    assert statuses[-1] == S.FAILURE and len(statuses) == pytest.approx(P.recovery_wait / 0.1, abs=1)
    reason = get("/abort_reason")
    assert reason == "cannot go on: still blocked after 3 recoveries (backing up 0.3 m)"
    assert kit.rover.last[0] == STOP and len(kit.events(RECOVERY)) == 3


def test_back_up_progress_resets_the_count(kit):
    at(kit)
    b = acting(kit, recovery.BackUp)
    for i in range(int(P.max_recoveries) + 1):
        y0 = kit.rover.pose.y + 1.0  # got 0.7 m past where the last recovery started
        kit.rover.report(Pose(0.0, y0, 0.0))
        assert back_up(kit, b, moved=lambda t: y0 - max(0.0, t - 1.1) * 0.05)[-1] == S.SUCCESS
    # (The guard calls the scripted 1 m hops implausible; the back-up itself never gave up.)
    assert not str(get("/abort_reason") if written("/abort_reason") else "").startswith("cannot go on")
    assert kit.events(RECOVERY)[-1] == "recovery 1: backing up 0.3 m"


# ---------------------------------------------------------------------------------- Paused, RoomToTurn
def test_paused(kit):
    b = node(kit, safety.Paused)
    assert run(b) == S.FAILURE  # nothing written: not paused
    blackboard_set("/paused", True)
    assert run(b) == S.SUCCESS and b.feedback_message == "paused by the operator"
    blackboard_set("/paused", False)
    assert run(b) == S.FAILURE


def test_room_to_turn_checks_the_swept_footprint(kit):
    m = at(kit)
    free_box(m, -1.0, -1.0, 1.0, 1.0)  # the floor seen around (unknown just behind a hit counts as solid)
    blackboard_set("/goal", Waypoint(1.0, 0.0))  # 90 deg right
    b = node(kit, recovery.RoomToTurn)
    assert run(b) == S.SUCCESS and b.feedback_message == "room to turn"
    occupy(m, [(0.22, 0.02)])  # clear of the footprint at 0 and at 90 deg: only the sweep meets it
    assert run(b) == S.FAILURE and b.feedback_message == "no room to turn to 90.0 deg"
    # A small turn does not reach it. The cell counts by its square (aroa_bt.perception.footprint):
    # the footprint's corner reaches the square's from 9 deg on (its centre only from 25 deg).
    blackboard_set("/goal", Waypoint(math.sin(math.radians(5)), math.cos(math.radians(5))))
    assert run(b) == S.SUCCESS


# ---------------------------------------------------------------------------------- the IR rangers' stop
@pytest.mark.parametrize("flag", ["front_obstacle", "cliff"])
def test_ir_flags_forbid_forward_and_make_the_rover_stuck(kit, flag):
    at(kit)
    kit.rover.report(faults=frozenset({flag}))
    sense(kit)
    b = node(kit, following.ForwardClear)
    assert run(b) == S.FAILURE and b.feedback_message == f"the IR rangers see something just ahead: {flag}"
    s = node(kit, recovery.Stuck)
    assert run(s) == S.SUCCESS and flag in s.feedback_message
    kit.rover.report(faults=frozenset())
    sense(kit)
    assert run(b) == S.SUCCESS and run(s) == S.FAILURE


def test_back_up_keeps_off_what_the_map_remembers_behind(kit):
    """After a turn in place the way the rover came is no longer behind it: it backs up only as
    far as the map shows room, and not at all with less than ``backup_min``."""
    m = at(kit)
    occupy_box(m, -0.3, -0.45, 0.3, -0.40)  # a wall 0.40 m behind the reference point
    b = acting(kit, recovery.BackUp)
    start = kit.rover.pose.y
    statuses = back_up(kit, b, moved=lambda t: start - max(0.0, t - P.recovery_wait - 0.1) * P.backup_speed)
    assert statuses[-1] == S.SUCCESS
    nearest = -max(y for _, y in occupied_points(m))  # the wall cells' centres
    room = nearest - P.robot_length / 2 - P.plan_margin - m.resolution / 2
    gone = start - kit.rover.pose.y
    assert gone == pytest.approx(room, abs=0.01) and gone < P.backup_distance
    said = re.fullmatch(r"recovery 1: backing up ([0-9.]+) m \(room behind for ([0-9.]+) m of 0.3 m\)",
                        kit.events(RECOVERY)[-1])
    assert said and float(said[1]) == pytest.approx(room, abs=0.01) and said[1] == said[2]
    # Right behind the footprint: it does not move at all.
    m = at(kit, Pose(0.0, 0.0, 0.0))
    occupy_box(m, -0.3, -0.23, 0.3, -0.17)
    sent_before = len(kit.rover.sent)
    b = acting(kit, recovery.BackUp)
    statuses = back_up(kit, b, moved=lambda t: 0.0 - max(0.0, t - P.recovery_wait - 0.1) * P.backup_speed)
    assert statuses[-1] == S.SUCCESS and BACK not in kit.rover.commands[sent_before:]
    assert kit.events(RECOVERY)[-1] == "recovery 1: backing up 0 m (room behind for 0.00 m of 0.3 m)"


def test_back_up_stops_short_of_a_keepout_zone_behind(kit):
    """Nothing on the map behind, but a keepout zone 0.35 m behind the rover's centre (0.20 m
    behind its rear): it backs up only as far as the zone's edge."""
    from aroa_bt.core.zones import KEEPOUT, Zone
    from aroa_bt.perception.keepout import Keepout

    at(kit)
    zone = Zone(KEEPOUT, ((-1.0, -0.35), (1.0, -0.35), (1.0, -1.0), (-1.0, -1.0)))
    kit.ctx.zones, kit.ctx.keepout = (zone,), Keepout([zone], P)
    b = acting(kit, recovery.BackUp)
    start = kit.rover.pose.y
    statuses = back_up(kit, b, moved=lambda t: start - max(0.0, t - P.recovery_wait - 0.1) * P.backup_speed)
    assert statuses[-1] == S.SUCCESS
    room = 0.35 - P.robot_length / 2
    said = re.fullmatch(r"recovery 1: backing up ([0-9.]+) m \(room behind for ([0-9.]+) m of 0.3 m\)",
                        kit.events(RECOVERY)[-1])
    assert said and room - 0.01 <= float(said[2]) <= room
    assert start - kit.rover.pose.y <= room + 0.005  # the footprint's rear never past the edge


# ---------------------------------------------------------------------------------- PassCorner
def corner_route(x: float, y: float, inserted: bool = True) -> Route:
    own = Waypoint(0.0, 3.0)
    return Route(points=(Waypoint(x, y, inserted),) + ((own,) if inserted else ()), reached=(),
                 inserted=(Waypoint(x, y, True),) if inserted else (), skipped=())


def test_pass_corner_takes_off_a_near_corner_the_rover_may_not_drive_on_to(kit):
    at(kit, route=corner_route(0.0, 0.18))
    kit.rover.report(faults=frozenset({"front_obstacle"}))
    sense(kit)
    b = node(kit, recovery.PassCorner)
    assert run(b) == S.SUCCESS
    assert get("/route_out").front == Waypoint(0.0, 3.0)  # on to the next leg, from here
    assert kit.events(WAYPOINT_REACHED) == [
        "corner (0.00, 0.18) passed 0.18 m short: the IR rangers see something just ahead: front_obstacle"]


def test_pass_corner_takes_off_a_near_corner_the_rover_has_no_room_to_turn_to(kit):
    """Beside the box it went round, the corner 0.18 m ahead and to the right: a turn towards it
    would swing the footprint's rear into the box. The corner is passed; the next leg starts here."""
    m = at(kit, route=corner_route(0.12, 0.14))
    occupy_box(m, 0.20, -0.40, 0.40, -0.05)  # the box, beside the rover's rear right
    sense(kit)
    assert not swept_clear(m, 0.0, 0.0, 0.0, bearing_deg(0.0, 0.0, 0.12, 0.14), P.plan_margin)
    b = node(kit, recovery.PassCorner)
    assert run(b) == S.SUCCESS
    assert get("/route_out").front == Waypoint(0.0, 3.0)
    assert kit.events(WAYPOINT_REACHED) == ["corner (0.12, 0.14) passed 0.18 m short: no room to turn to it"]


@pytest.mark.parametrize("case", ["the route's own", "too far", "not blocked", "blind", "not facing it"])
def test_pass_corner_leaves_everything_else_to_the_other_recoveries(kit, case):
    x, y = (0.3, 0.12) if case == "not facing it" else (0.0, 0.40 if case == "too far" else 0.18)
    route = corner_route(x, y, inserted=case != "the route's own")
    at(kit, route=route)
    kit.rover.report(faults=frozenset() if case == "not blocked" else frozenset({"front_obstacle"}))
    if case == "blind":
        kit.obstacles.set(valid_fraction=0.1)
    sense(kit)
    b = node(kit, recovery.PassCorner)
    assert run(b) == S.FAILURE and not written("/route_out") and not kit.events(WAYPOINT_REACHED)
