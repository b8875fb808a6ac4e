"""SkipUnreachable's watch, tick by tick on a manual clock: a waypoint is given up only after it
has looked unreachable for ``unreachable_confirm`` for one reason."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from aroa_bt.behaviours import detours
from aroa_bt.drivers.rover import Pose
from aroa_bt.core.params import Params
from aroa_bt.perception.planner import Planner, inflation_radius
from aroa_bt.core.route import Route
from aroa_bt.testing import blackboard_set
from aroa_bt.testing.kit import S, get, make_kit, node, run, sense, written
from aroa_bt.testing.maps import clear, free_box, occupy, occupy_box
from aroa_bt.core.waypoints import Waypoint

GOAL = Waypoint(0.0, 1.5)


def setup():
    kit = make_kit(Params(unreachable_confirm=3.0))
    pose = Pose(0.0, 0.0, 0.0)
    kit.rover.report(pose)
    kit.obstacles.clear()
    sense(kit)
    blackboard_set("/route", Route.of([(GOAL.x, GOAL.y)]))
    m = kit.map_at(pose)
    free_box(m, -3.0, -3.0, 3.0, 3.0)
    return kit, m


def tick(kit, b, dt=0.5):
    kit.clock.advance(dt)
    return run(b)


def test_the_watch_starts_again_when_the_reason_changes():
    kit, m = setup()
    b = node(kit, detours.SkipUnreachable)
    blackboard_set("/no_way", GOAL)  # the plan found no way to it
    assert run(b) == S.FAILURE and b.feedback_message == "waypoint looks unreachable (no way to it on the map): watching"
    for _ in range(4):  # 2 s of it
        assert tick(kit, b) == S.FAILURE
    # A way found, but now the map shows it inside an obstacle: another reason, a watch of its own.
    blackboard_set("/no_way", Waypoint(5.0, 5.0))
    occupy_box(m, -0.35, 1.15, 0.35, 1.85)
    for _ in range(6):  # seen at 2.5 s, watched to 5 s: 2.5 s of it (5 s since the first)
        assert tick(kit, b) == S.FAILURE and b.feedback_message == "waypoint looks unreachable (inside an obstacle): watching"
    assert not written("/route_out")
    assert tick(kit, b) == S.SUCCESS  # 3 s of the one reason
    assert b.feedback_message == "waypoint (0.00, 1.50) unreachable: inside an obstacle"
    assert get("/route_out").skipped == (GOAL,)


def test_the_watch_starts_again_after_the_waypoint_looked_reachable():
    kit, m = setup()
    b = node(kit, detours.SkipUnreachable)
    occupy_box(m, -0.35, 1.15, 0.35, 1.85)
    for _ in range(5):
        assert tick(kit, b) == S.FAILURE
    clear(m)
    free_box(m, -3.0, -3.0, 3.0, 3.0)
    assert tick(kit, b) == S.FAILURE and b.feedback_message == "next waypoint reachable"
    occupy_box(m, -0.35, 1.15, 0.35, 1.85)
    for _ in range(6):  # 0 .. 2.5 s of it again
        assert tick(kit, b) == S.FAILURE
    assert tick(kit, b) == S.SUCCESS


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(0, 120), gx=st.floats(-1.6, 1.6), gy=st.floats(-1.6, 1.6))
def test_room_near_the_goal_is_the_whole_maps_clearance_round_it(seed, n, gx, gy):
    # Worked out on the cells round the goal, it answers as the clearance of the whole map does.
    kit, m = setup()
    rng = np.random.default_rng(seed)
    # Most round the goal, where whether there is room turns on cells near and a little farther.
    occupy(m, [tuple(p) for p in rng.uniform(-0.5, 0.5, size=(n, 2)) + (gx, gy)])
    goal = Waypoint(gx, gy)
    b = node(kit, detours.SkipUnreachable)
    p = kit.ctx.params
    c = Planner(m, p).clearance()
    k = int(p.waypoint_radius / m.resolution) + 1
    iy, ix = m.cell_of(gx, gy)
    want = bool(np.any(c[max(0, iy - k):iy + k + 1, max(0, ix - k):ix + k + 1] > inflation_radius(p)))
    assert b._room_near(m, goal) == want
