"""The planner on the local map: through a gap, around a box, none into a closed room, a goal
beyond the map; the swept-footprint and segment checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aroa_bt.drivers.rover import Pose
from aroa_bt.core.frames import advance, bearing_deg
from aroa_bt.core.params import Params
from aroa_bt.perception.footprint import in_rectangle, swept_clear, turn_clear, turn_reach
from aroa_bt.perception.planner import Planner, inflation_radius, turn_radius
from aroa_bt.testing.maps import free_box, centred_map, occupy, occupy_box

P = Params()
R = inflation_radius(P)


def empty():
    """A map whose floor the camera has seen all round (only what a test puts there is solid)."""
    m = centred_map(P, Pose(0.0, 0.0, 0.0))
    free_box(m, -3.0, -3.0, 3.0, 3.0)
    return m


def legs(plan, start=(0.0, 0.0)):
    pts = [start] + list(plan.points)
    return list(zip(pts, pts[1:]))


def crossing_x(plan, y, start=(0.0, 0.0)):
    """Where the planned way crosses the line y (the first time)."""
    for a, b in legs(plan, start):
        if (a[1] - y) * (b[1] - y) <= 0 and a[1] != b[1]:
            t = (y - a[1]) / (b[1] - a[1])
            return a[0] + t * (b[0] - a[0])
    return None


def assert_clear(planner, plan, start=(0.0, 0.0)):
    for a, b in legs(plan, start):
        assert planner.segment_clear(a, b, R), (a, b)


def test_straight_on_an_empty_map():
    plan = Planner(empty(), P).plan((0.0, 0.0), (0.0, 2.0))
    assert plan.points == ((0.0, 2.0),) and plan.length == pytest.approx(2.0) and not plan.leaves_map


def test_through_a_045_m_gap():
    m = empty()
    occupy_box(m, -2.4, 0.98, -0.225, 1.06)
    occupy_box(m, 0.225, 0.98, 2.4, 1.06)
    planner = Planner(m, P)
    plan = planner.plan((0.3, 0.0), (-0.4, 2.0))
    assert plan is not None and plan.points[-1] == (-0.4, 2.0)
    assert abs(crossing_x(plan, 1.02, (0.3, 0.0))) < 0.05  # through the middle of the gap
    assert_clear(planner, plan, (0.3, 0.0))


def free_across(m, y):
    """Centres (x) of the cells not solid across the map's row at y, within 0.5 m of x = 0."""
    row = m.solid(P.obstacle_thickness)[m.cell_of(0.0, y)[0]]
    xs = [m.center_of(0, ix)[0] for ix in range(row.size)]
    return [x for x, solid in zip(xs, row) if not solid and abs(x) < 0.5]


def test_through_a_045_m_gap_whose_middle_lies_on_the_cells_sides():
    """The wall's faces at -+0.225 m lie in the cells centred at -+0.22: 10 cells free between
    them, a passage of 0.40 m between the solid squares, wide enough for the inflation
    (2 x 0.1915 m); but its middle, x = 0, is on the cells' sides, and no cell centre lies within
    the 0.0085 m about it that keep the inflation. Through centres alone the wall was shut: the
    rover drove round its end (or found no way where the map showed none)."""
    m = empty()
    assert m.cell_of(-0.001, 1.0) != m.cell_of(0.001, 1.0)  # x = 0 is on the cells' sides
    occupy_box(m, -2.4, 0.98, -0.215, 1.06)  # to the cell centred at -0.22
    occupy_box(m, 0.215, 0.98, 2.4, 1.06)
    free = free_across(m, 1.02)
    assert len(free) == 10 and min(free) == pytest.approx(-0.18) and max(free) == pytest.approx(0.18)
    planner = Planner(m, P)
    plan = planner.plan((0.3, 0.0), (-0.4, 2.0))
    assert plan is not None and plan.points[-1] == (-0.4, 2.0)
    assert abs(crossing_x(plan, 1.02, (0.3, 0.0))) < 0.005  # through the very middle
    assert_clear(planner, plan, (0.3, 0.0))


def test_no_way_through_a_passage_of_free_cells_narrower_than_the_inflation():
    """9 cells free (0.36 m between the solid squares) do not take 2 x 0.1915 m, whichever
    point of a cell the way goes through."""
    m = empty()
    occupy_box(m, -2.4, 0.98, -0.175, 1.06)
    occupy_box(m, 0.215, 0.98, 2.4, 1.06)
    assert len(free_across(m, 1.02)) == 9
    assert Planner(m, P).plan((0.0, 0.0), (0.0, 2.0)) is None


def test_no_way_through_a_gap_narrower_than_the_rover():
    m = empty()
    occupy_box(m, -2.4, 0.98, -0.15, 1.06)
    occupy_box(m, 0.15, 0.98, 2.4, 1.06)
    assert Planner(m, P).plan((0.0, 0.0), (0.0, 2.0)) is None  # the wall spans the map: no way round


def test_around_a_box():
    m = empty()
    occupy_box(m, -0.2, 0.9, 0.2, 1.1)
    planner = Planner(m, P)
    plan = planner.plan((0.0, 0.0), (0.0, 2.0))
    assert plan is not None and len(plan.points) >= 2 and plan.points[-1] == (0.0, 2.0)
    assert_clear(planner, plan)
    assert 2.0 < plan.length < 2.6
    x = crossing_x(plan, 1.0)
    assert abs(x) >= 0.2 + R - 0.04  # beside the box with the rover's half width and margin


def test_keeps_off_obstacles_when_it_can():
    m = empty()
    occupy_box(m, -0.2, 0.9, 0.2, 1.1)
    planner = Planner(m, P)
    plan = planner.plan((0.0, 0.0), (0.0, 2.0))
    # Where it turns, the rover keeps plan_keep_off (0.45 m) from the box rather than the tightest
    # way's inflation radius, which is not much shorter here.
    for corner in plan.points[:-1]:
        assert planner.point_clear(*corner, P.plan_keep_off)
    tight = Planner(m, Params(plan_keep_off=0.0)).plan((0.0, 0.0), (0.0, 2.0))
    assert tight.length <= plan.length and not all(planner.point_clear(*c, P.plan_keep_off) for c in tight.points[:-1])


def test_none_into_a_closed_room():
    m = empty()
    for box in ((-0.6, 1.4, 0.6, 1.5), (-0.6, 2.5, 0.6, 2.6), (-0.6, 1.4, -0.5, 2.6), (0.5, 1.4, 0.6, 2.6)):
        occupy_box(m, *box)
    assert Planner(m, P).plan((0.0, 0.0), (0.0, 2.0)) is None


def test_none_to_a_goal_inside_an_obstacle():
    m = empty()
    occupy_box(m, -0.3, 1.2, 0.3, 1.8)
    assert Planner(m, P).plan((0.0, 0.0), (0.0, 1.5)) is None


def test_plans_from_a_start_inside_the_inflation():
    m = empty()
    occupy_box(m, 0.18, -0.3, 0.25, 0.3)  # a wall just beside the footprint, inside the inflation radius
    assert not Planner(m, P).point_clear(0.0, 0.0, R)
    plan = Planner(m, P).plan((0.0, 0.0), (-1.0, 1.0))
    assert plan is not None and plan.points[-1] == (-1.0, 1.0)


def test_goal_beyond_the_map():
    m = empty()
    occupy_box(m, -0.2, 0.9, 0.2, 1.1)
    planner = Planner(m, P)
    plan = planner.plan((0.0, 0.0), (0.0, 8.0))
    assert plan is not None and plan.leaves_map and plan.points[-1] == (0.0, 8.0)
    leave = plan.points[-2]
    assert m.cell_of(*leave) is not None and leave[1] > 2.0  # the map's far border
    assert_clear(planner, plan)
    assert plan.length == pytest.approx(sum(math.dist(a, b) for a, b in legs(plan)))


def test_goal_beyond_the_map_with_the_rover_walled_in():
    m = empty()
    for box in ((-0.6, -0.6, 0.6, -0.5), (-0.6, 0.5, 0.6, 0.6), (-0.6, -0.6, -0.5, 0.6), (0.5, -0.6, 0.6, 0.6)):
        occupy_box(m, *box)
    assert Planner(m, P).plan((0.0, 0.0), (0.0, 8.0)) is None


def test_corners_keep_room_to_turn():
    m = empty()
    occupy_box(m, -0.2, 0.9, 0.2, 1.1)
    planner = Planner(m, P)
    plan = planner.plan((0.0, 0.0), (0.0, 2.0))
    for corner in plan.points[:-1]:  # the rover turns in place at each corner
        assert planner.point_clear(*corner, turn_radius(P) + P.plan_margin)


def test_segment_clear():
    m = empty()
    occupy(m, [(0.3, 1.0)])
    (cx, cy), = [m.center_of(*c) for c in [m.cell_of(0.3, 1.0)]]
    h = m.resolution / 2  # a cell counts by its square: its near side is half a cell nearer
    planner = Planner(m, P)
    assert planner.segment_clear((0.0, 0.0), (0.0, 2.0), cx - h - 0.01)
    assert not planner.segment_clear((0.0, 0.0), (0.0, 2.0), cx - h + 0.01)
    # The segment's ends count: one that stops short of the cell is measured from its end.
    assert planner.segment_clear((cx, 0.0), (cx, cy - h - 0.21), 0.2)
    assert not planner.segment_clear((cx, 0.0), (cx, cy - h - 0.19), 0.2)
    # Beside the square's corner: the corner is what is nearest (0.15 m diagonally: 0.21 m).
    assert planner.segment_clear((0.0, cy - h - 0.15), (cx - h - 0.15, cy - h - 0.15), 0.2)
    assert not planner.segment_clear((0.0, cy - h - 0.15), (cx - h - 0.15, cy - h - 0.15), 0.22)
    # A point is a segment too.
    assert not planner.segment_clear((cx, cy - 0.1), (cx, cy - 0.1), 0.2)
    assert Planner(empty(), P).segment_clear((0.0, 0.0), (5.0, 5.0), 1.0)


def test_swept_clear():
    m = empty()
    free_box(m, -1.0, -1.0, 1.0, 1.0)  # the floor seen around (unknown just behind a hit counts as solid)
    assert swept_clear(m, 0.0, 0.0, 0.0, 90.0, P.plan_margin / 2)
    occupy(m, [(0.22, 0.02)])  # clear of the footprint at 0 and 90 deg, not of its corner between
    assert not swept_clear(m, 0.0, 0.0, 0.0, 90.0, P.plan_margin / 2)
    # Its square, not only its centre: a 16 deg turn already reaches the cell's corner, 10 deg does not.
    assert swept_clear(m, 0.0, 0.0, 0.0, 10.0, P.plan_margin / 2)
    assert not swept_clear(m, 0.0, 0.0, 0.0, 16.0, P.plan_margin / 2)
    assert not swept_clear(m, 0.0, 0.0, 0.0, 180.0, P.plan_margin / 2)
    # The short way round: from 170 to -170 deg is 20 deg, not 340.
    assert swept_clear(m, 0.0, 0.0, 170.0, -170.0, P.plan_margin / 2) == swept_clear(
        m, 0.0, 0.0, 170.0, 190.0, P.plan_margin / 2)
    # Far from the rover nothing counts.
    assert swept_clear(m, 1.0, 1.0, 0.0, 180.0, P.plan_margin / 2)


#: Poles (centre, m; 0.06 m radius) of a BARN-style field, gaps of 0.42 m at least: between them no
#: whole turning circle is clear, and the farthest corner in sight was one with no room for its turn.
FIELD = ((0.12, 4.44), (-0.24, 5.64), (-0.72, 3.96), (0.6, 3.96), (-0.12, 3.24), (0.36, 5.64),
         (0.48, 3.12), (0.24, 5.04), (0.0, 3.84), (-0.48, 4.8), (0.84, 4.56), (1.08, 3.48), (0.96, 5.28))


def pole_field(start):
    m = centred_map(P, Pose(*start, 0.0))
    free_box(m, start[0] - 2.5, start[1] - 2.5, start[0] + 2.5, start[1] + 2.5)
    step = m.resolution / 2
    occupy(m, [(a + dx, b + dy) for a, b in FIELD for dx in np.arange(-0.06, 0.061, step)
               for dy in np.arange(-0.06, 0.061, step) if math.hypot(dx, dy) <= 0.06])
    return m


def turns(start, plan, heading=None):
    """(corner, heading arriving, heading leaving) of each turn in place the plan asks for."""
    pts = [start] + list(plan.points)
    out = [] if heading is None else [(start, heading, bearing_deg(*start, *pts[1]))]
    return out + [(b, bearing_deg(*a, *b), bearing_deg(*b, *c)) for a, b, c in zip(pts, pts[1:], pts[2:])]


def test_corners_between_poles_have_room_for_their_turns():
    start, goal = (0.29, 3.57), (0.0, 5.9)
    m = pole_field(start)
    plan = Planner(m, P, turns=True).plan(start, goal)
    assert plan is not None and plan.points[-1] == goal
    for (x, y), arriving, leaving in turns(start, plan):
        assert swept_clear(m, x, y, arriving, leaving, P.plan_margin), (x, y, arriving, leaving)
        # and where the rover stops on arriving, the waypoint radius short
        ax, ay = advance(x, y, arriving, -P.waypoint_radius)
        assert swept_clear(m, ax, ay, arriving, bearing_deg(ax, ay, *plan.points[plan.points.index((x, y)) + 1]),
                           P.plan_margin), (ax, ay)
        # and the footprint's front, at the corner, is clear (the corridor the rover stops for reaches it)
        px, py = Planner(m, P).occupied_points()
        assert not in_rectangle(px, py, m.resolution, x, y, arriving, 0.0, P.robot_length / 2 + P.plan_margin,
                                R).any(), (x, y)
    assert_clear(Planner(m, P), plan, start)


def test_turn_reach_and_turn_clear_keep_swept_clears_rule():
    m = empty()
    free_box(m, -1.0, -1.0, 1.0, 1.0)
    occupy(m, [(0.22, 0.02)])  # clear of the footprint at 0 and 90 deg, not of its corner between
    planner = Planner(m, P)
    px, py = planner.occupied_points()
    hw, hl = P.robot_width / 2 + P.plan_margin / 2, P.robot_length / 2 + P.plan_margin / 2
    for target in (10.0, 16.0, 90.0, -90.0, 180.0):
        assert turn_clear(px, py, m.resolution, 0.0, 0.0, 0.0, target, hw, hl) == swept_clear(
            m, 0.0, 0.0, 0.0, target, P.plan_margin / 2), target
    right, left = turn_reach(px, py, m.resolution, 0.0, 0.0, 0.0, hw, hl)
    # Each way, as far as swept_clear lets it turn, in the steps of the turn's check.
    for turn in (right, -left):
        assert 0.0 < abs(turn) < 180.0 and swept_clear(m, 0.0, 0.0, 0.0, turn, P.plan_margin / 2)
        assert not swept_clear(m, 0.0, 0.0, 0.0, turn + math.copysign(5.0, turn), P.plan_margin / 2)
    assert turn_reach(px, py, m.resolution, 0.22, 0.0, 0.0, hw, hl) == (-1.0, -1.0)  # standing on it
