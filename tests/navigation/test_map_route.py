"""The route over the whole map (``aroa_bt.perception.map_route``): on random coarse grids it
finds a way exactly when a brute-force search of the planner's rule does, and every leg keeps
the inflation from every solid cell; the grid built from a loaded map (a wall with a door, one
cell of range error not closing it, the window's view near and far); the three tiers of unknown
and lasting cells; the route's blocking check; the worker thread."""

from __future__ import annotations

import collections
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aroa_bt.core.params import Params
from aroa_bt.drivers.rover import Pose
from aroa_bt.perception.footprint import CELL_POINTS
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.map_route import (ALL, LASTING, SEEN, CoarseMap, GridBuilder, MapRouter, blocking,
                                          coarse_map, plan_route, route_blocked)
from aroa_bt.perception.planner import inflation_radius
from aroa_bt.testing.maps import occupy

P = Params()
R = inflation_radius(P)
RES = P.map_route_resolution


def grid_of(solid: np.ndarray, known: np.ndarray | None = None, fixed: np.ndarray | None = None,
            near: np.ndarray | None = None) -> CoarseMap:
    """A coarse grid at the origin; every cell known and every solid cell lasting unless told."""
    z = np.zeros_like(solid)
    return CoarseMap(solid, ~solid if known is None else known & ~solid, solid if fixed is None else fixed,
                     z if near is None else near, z, (0.0, 0.0), RES)


# ---------------------------------------------------------------------------------- the oracle
def square_distance(px: float, py: float, solid: np.ndarray) -> float:
    """Brute force: the distance from (px, py) to the nearest point of a solid cell's square."""
    iy, ix = np.nonzero(solid)
    if iy.size == 0:
        return math.inf
    dx = np.maximum(np.abs(px - (ix + 0.5) * RES) - RES / 2, 0.0)
    dy = np.maximum(np.abs(py - (iy + 0.5) * RES) - RES / 2, 0.0)
    return float(np.sqrt(dx * dx + dy * dy).min())


def passable(solid: np.ndarray) -> np.ndarray:
    """The planner's rule, worked out the slow way: a cell is passable when some point of its
    square (centre, side middles, corners) is farther than the inflation from every solid cell."""
    out = np.zeros(solid.shape, bool)
    for iy, ix in np.ndindex(solid.shape):
        for dy, dx in CELL_POINTS:
            if square_distance((ix + 0.5 + dx / 2) * RES, (iy + 0.5 + dy / 2) * RES, solid) > R + 1e-6:
                out[iy, ix] = True
                break
    return out


def reachable(ok: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> bool:
    """Breadth first, 8-connected, one cell at a time."""
    seen, todo = {s}, collections.deque([s])
    while todo:
        y, x = todo.popleft()
        if (y, x) == g:
            return True
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                n = (y + dy, x + dx)
                if n not in seen and 0 <= n[0] < ok.shape[0] and 0 <= n[1] < ok.shape[1] and ok[n]:
                    seen.add(n)
                    todo.append(n)
    return False


def shortest(ok: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> float:
    """Dijkstra over the passable cells' centres, 8-connected, m."""
    import heapq
    dist, todo = {s: 0.0}, [(0.0, s)]
    while todo:
        d, (y, x) = heapq.heappop(todo)
        if (y, x) == g:
            return d
        if d > dist[(y, x)]:
            continue
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                n = (y + dy, x + dx)
                if (dy or dx) and 0 <= n[0] < ok.shape[0] and 0 <= n[1] < ok.shape[1] and ok[n]:
                    nd = d + RES * math.hypot(dy, dx)
                    if nd < dist.get(n, math.inf):
                        dist[n] = nd
                        heapq.heappush(todo, (nd, n))
    return math.inf


def leg_clearance(a, b, solid: np.ndarray) -> float:
    """The least distance from the segment a-b (sampled every millimetre) to a solid square."""
    n = max(2, int(math.dist(a, b) / 0.001))
    return min(square_distance(a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, solid)
               for t in np.linspace(0.0, 1.0, n))


@st.composite
def worlds(draw):
    """A 14 x 14 grid with walls round it and a few random walls and blocks in it, and a start
    and a goal on cell centres clear of everything by the inflation."""
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 31)))
    n = 14
    solid = np.zeros((n, n), bool)
    solid[0, :] = solid[-1, :] = solid[:, 0] = solid[:, -1] = True
    for _ in range(int(rng.integers(1, 5))):
        if rng.random() < 0.6:  # a wall, with a door or not
            i = int(rng.integers(3, n - 3))
            line = np.ones(n, bool)
            if rng.random() < 0.7:
                d = int(rng.integers(1, n - 5))
                line[d:d + int(rng.integers(2, 5))] = False
            if rng.random() < 0.5:
                solid[i, :] |= line
            else:
                solid[:, i] |= line
        else:
            y, x = (int(v) for v in rng.integers(1, n - 3, 2))
            solid[y:y + int(rng.integers(1, 3)), x:x + int(rng.integers(1, 3))] = True
    centres = [(iy, ix) for iy, ix in np.ndindex(solid.shape)
               if square_distance((ix + 0.5) * RES, (iy + 0.5) * RES, solid) > R + 1e-6]
    if len(centres) < 2:
        return solid, None, None
    i, j = rng.choice(len(centres), 2, replace=False)
    return solid, centres[int(i)], centres[int(j)]


@settings(max_examples=60, deadline=None)
@given(worlds())
def test_a_way_is_found_exactly_when_brute_force_finds_one_and_keeps_the_inflation(world):
    solid, s, g = world
    if s is None:
        return
    start, goal = ((s[1] + 0.5) * RES, (s[0] + 0.5) * RES), ((g[1] + 0.5) * RES, (g[0] + 0.5) * RES)
    ok = passable(solid)
    way = plan_route(grid_of(solid), P, start, goal)
    assert (way is not None) == reachable(ok, s, g)
    if way is None:
        return
    assert way.counts == SEEN and way.points[-1] == goal
    pts = [start] + list(way.points)
    for a, b in zip(pts, pts[1:]):
        assert leg_clearance(a, b, solid) >= R - 1e-3, (a, b)
    length = sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))
    assert length == pytest.approx(way.length, abs=1e-6)
    # No shorter than the straight line, and not much longer than the shortest way between the
    # cells (the planner keeps off obstacles where that costs little: up to a quarter more).
    assert length >= math.dist(start, goal) - 1e-9
    assert length <= 1.25 * shortest(ok, s, g) + 0.3 + 2 * RES


# ---------------------------------------------------------------------------------- the tiers
def walled(n: int = 20) -> np.ndarray:
    """A room of n x n cells, a wall across its middle (x = 10) with a door at rows 3..7."""
    solid = np.zeros((n, n), bool)
    solid[0, :] = solid[-1, :] = solid[:, 0] = solid[:, -1] = True
    solid[:, 10] = True
    solid[3:8, 10] = False
    return solid


START, GOAL = (5.5 * RES, 15.5 * RES), (15.5 * RES, 15.5 * RES)  # either side of the wall, far from the door


def through_door(way) -> bool:
    return any(3 * RES <= y <= 8 * RES for x, y in way.points if 9 * RES <= x <= 12 * RES) or \
        min(y for _, y in way.points) < 8 * RES


def test_the_way_on_known_floor_goes_through_the_door():
    way = plan_route(grid_of(walled()), P, START, GOAL)
    assert way is not None and way.counts == SEEN and through_door(way)


def test_a_door_closed_by_a_glimpse_is_driven_to_as_the_lasting_map_has_it():
    solid = walled()
    fixed = solid.copy()
    solid[3:8, 10] = True  # seen closed from afar: solid, but not what lasts
    way = plan_route(grid_of(solid, fixed=fixed), P, START, GOAL)
    assert way is not None and way.counts == LASTING and through_door(way)


def test_the_rovers_near_view_of_a_closed_door_closes_it():
    solid = walled()
    fixed = solid.copy()
    solid[3:8, 10] = True
    near = np.zeros_like(solid)
    near[3:8, 10] = True  # seen from near: what the rover sees there counts
    assert plan_route(grid_of(solid, fixed=fixed, near=near), P, START, GOAL) is None


def test_unknown_floor_is_gone_through_only_when_known_floor_has_no_way():
    solid = walled()
    solid[3:8, 10] = True  # no door
    known = ~solid
    known[12:16, 10] = False  # a stretch of the wall nobody has seen: unknown, not solid
    solid[12:16, 10] = False
    way = plan_route(grid_of(solid, known=known), P, START, GOAL)
    assert way is not None and way.counts == ALL
    # With the door open as well, the way keeps to known floor.
    solid[3:8, 10] = False
    known[3:8, 10] = True
    way = plan_route(grid_of(solid, known=known), P, START, GOAL)
    assert way is not None and way.counts == SEEN and through_door(way)


def test_a_closed_room_has_no_way():
    solid = walled()
    solid[3:8, 10] = True
    assert plan_route(grid_of(solid), P, START, GOAL) is None


def test_a_goal_beside_a_wall_is_reached_from_the_clearest_point_of_its_cell():
    solid = walled()
    goal = (11.05 * RES, 15.5 * RES)  # 0.008 m from the wall's face: its cell has no room
    way = plan_route(grid_of(solid), P, START, goal)
    assert way is not None and way.points[-1] == goal
    assert math.dist(way.points[-2], goal) <= 1.5 * math.sqrt(2) * RES  # a neighbouring cell's centre


# ---------------------------------------------------------------------------------- from a map
def loaded(params: Params = P, door: bool = True, at: Pose = Pose(0.0, 5.0, 90.0)) -> LocalMap:
    """A loaded map of two rooms: x in [-2, 6], y in [-1, 7], a wall at x = 2 (2.0 .. 2.08) with a
    0.8 m door at y in [0.2, 1.0], the floor free; the window round the rover ``at``."""
    res = params.map_resolution
    x0, y0 = -2.0, -1.0
    nx, ny = int(8.0 / res), int(8.0 / res)
    l = np.full((ny, nx), params.map_logodds_min, np.float32)
    xs = x0 + (np.arange(nx) + 0.5) * res
    ys = y0 + (np.arange(ny) + 0.5) * res
    wall = (xs >= 2.0) & (xs <= 2.08)
    opening = (ys >= 0.2) & (ys <= 1.0) if door else np.zeros(ny, bool)
    l[np.ix_(~opening, wall)] = params.map_logodds_max
    l[[0, -1], :] = l[:, [0, -1]] = params.map_logodds_max
    m = LocalMap(params)
    m.load_prior(l, (round(x0 / res), round(y0 / res)))
    m.update(at, None, (), 0.0)
    return m


def test_the_grid_of_a_loaded_map_holds_its_wall_and_its_door():
    m = loaded()
    g = coarse_map(m, P, (0.0, 5.0), (4.0, 5.0))
    assert g.resolution == pytest.approx(RES)
    for y in (-0.5, 2.0, 5.0, 6.5):
        cell = g.cell_of(2.04, y)
        assert g.solid_cells[cell] and g.fixed[cell], y
    assert not g.solid_cells[g.cell_of(2.04, 0.6)]
    assert g.known[g.cell_of(3.5, 3.0)]
    way = plan_route(g, P, (0.0, 5.0), (4.0, 5.0))
    assert way is not None and way.counts == SEEN
    assert min(y for _, y in way.points) < 1.0  # through the door


def test_one_cell_of_range_error_in_a_doorway_does_not_close_it():
    m = loaded()
    # Hits beyond the window (the camera sees farther than it reaches): a cell of each jamb grown
    # into the doorway, as a doorway seen edge on from afar gets them.
    res = m.resolution
    for x, y in ((2.02, 0.34), (2.06, 0.90)):
        m.lasting_map.write("logodds", (math.floor(x / res), math.floor(y / res)), np.full((1, 1), 3.0, np.float32))
    g = coarse_map(m, P, (0.0, 5.0), (4.0, 5.0))
    way = plan_route(g, P, (0.0, 5.0), (4.0, 5.0))
    assert way is not None and way.counts == SEEN
    # One cell per coarse cell takes: with the least at one, the door is too narrow.
    tight = P.with_overrides(map_route_solid_cells=1)
    way1 = plan_route(coarse_map(m, tight, (0.0, 5.0), (4.0, 5.0)), tight, (0.0, 5.0), (4.0, 5.0))
    assert way1 is None or way1.counts != SEEN


def test_the_windows_view_counts_near_the_rover_and_a_glimpse_farther_does_not_last():
    m = loaded()
    occupy(m, [(0.8, 5.0), (0.8, 5.04)])  # a box 0.8 m ahead: near
    occupy(m, [(0.0, 2.8), (0.04, 2.8)])  # 2.2 m off: a glimpse
    g = coarse_map(m, P, (0.0, 5.0), (4.0, 5.0))
    near, far = g.cell_of(0.8, 5.0), g.cell_of(0.0, 2.8)
    assert g.solid_cells[near] and g.near[near] and not g.fixed[near]
    assert g.solid_cells[far] and not g.near[far] and not g.fixed[far]
    # The blocking check counts what lasts less the near view: the loaded wall, not the box.
    assert len(blocking(g, [(0.0, 5.0), (4.0, 5.0)], P.robot_width / 2)) > 0
    assert len(blocking(g, [(0.0, 5.0), (1.6, 5.0)], P.robot_width / 2)) == 0


def test_a_loaded_wall_seen_free_no_longer_lasts():
    m = loaded()
    res = m.resolution
    ox, oy = m.origin
    iy, ix = m.cell_of(2.04, 4.0)
    m._l[iy - 12:iy + 12, ix - 2:ix + 3] = P.map_logodds_min  # the camera saw through it
    m.changed()
    g = coarse_map(m, P, (0.0, 5.0), (4.0, 5.0))
    assert not g.fixed[g.cell_of(2.04, 4.0)] and not g.solid_cells[g.cell_of(2.04, 4.0)]
    assert ox < 2.04 < ox + m.shape[1] * res


def test_a_route_checked_in_pieces_is_blocked_as_on_the_whole_grid():
    m = loaded()
    whole = coarse_map(m, P, (0.0, 5.0))
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(30):
        pts = [(0.0, 5.0)] + [tuple(float(v) for v in rng.uniform([-1.5, -0.5], [5.5, 6.5])) for _ in range(2)]
        piecewise = route_blocked(m, P, pts)
        assert piecewise == (len(blocking(whole, pts, P.robot_width / 2)) > 0), pts
        hits += piecewise
    assert 0 < hits < 30


def test_the_box_grid_is_a_block_of_the_whole_grid():
    m = loaded()
    whole = coarse_map(m, P, (0.0, 5.0), (4.0, 5.0))
    part = coarse_map(m, P, (0.0, 5.0), box=((1.0, 3.0), (3.0, 6.0)))
    dy = round((part.origin[1] - whole.origin[1]) / RES)
    dx = round((part.origin[0] - whole.origin[0]) / RES)
    h, w = part.shape
    assert np.array_equal(part.solid_cells, whole.solid_cells[dy:dy + h, dx:dx + w])
    assert np.array_equal(part.fixed, whole.fixed[dy:dy + h, dx:dx + w])


def test_the_grid_built_a_strip_at_a_time_is_the_whole_grid(monkeypatch):
    m = loaded()
    occupy(m, [(0.8, 5.0), (0.8, 5.04)])
    whole = coarse_map(m, P, (0.0, 5.0), (4.0, 5.0))
    monkeypatch.setattr(GridBuilder, "STRIP_CELLS", 3000)  # a few rows of coarse cells a step
    builder = GridBuilder(m, P, (0.0, 5.0), (4.0, 5.0))
    steps, grid = 0, None
    while grid is None:
        grid = builder.step(m)
        steps += 1
    assert steps > 5
    assert grid.origin == whole.origin and grid.shape == whole.shape
    for f in ("solid_cells", "known", "fixed", "near", "around"):
        assert np.array_equal(getattr(grid, f), getattr(whole, f)), f


def test_the_router_plans_on_its_thread_and_gives_the_result_once():
    m = loaded()
    g = coarse_map(m, P, (0.0, 5.0), (4.0, 5.0))
    router = MapRouter()
    try:
        assert router.poll() is None and router.pending is None
        router.submit("wp", g, P, (0.0, 5.0), (4.0, 5.0))
        assert router.pending == "wp"
        router.wait()
        key, way = router.poll()
        assert key == "wp" and way is not None
        assert router.poll() is None and router.pending is None
    finally:
        router.close()


# ---------------------------------------------------------------------------------- the leaf
from aroa_bt.behaviours.map_route import NO_WAY_ON_MAP, RouteOnMap  # noqa: E402
from aroa_bt.core.record import WAYPOINT_INSERTED, WAYPOINT_SKIPPED  # noqa: E402
from aroa_bt.core.route import Route  # noqa: E402
from aroa_bt.core.waypoints import Waypoint  # noqa: E402
from aroa_bt.drivers.rover import Command  # noqa: E402
from aroa_bt.testing import blackboard_set  # noqa: E402
from aroa_bt.testing.kit import get, make_kit, run, written  # noqa: E402

S = __import__("py_trees").common.Status
GOAL_WP = Waypoint(4.0, 5.0, name="wp1", index=0)


def leaf(params: Params = P, door: bool = True, prior: bool = True, goal: Waypoint = GOAL_WP,
         pose: Pose = Pose(0.0, 5.0, 90.0)):
    """The leaf on a kit, the two rooms' map loaded (or only on the blackboard, ``prior``
    False), the rover at ``pose`` and the route to ``goal``; both no_way ports on one key, as
    the tree wires them."""
    kit = make_kit(params)
    m = loaded(params, door, pose)
    if prior:
        kit.ctx.prior_map = (np.zeros((1, 1), np.float32), (0, 0))  # what the leaf asks: a map was loaded
    blackboard_set("/local_map", m)
    blackboard_set("/pose", pose)
    blackboard_set("/route", Route.of([goal]))
    b = RouteOnMap(name="RouteOnMap", context=kit.ctx)
    b.setup_ports({"local_map": "/local_map", "pose": "/pose", "route": "/route", "no_way": "/no_way",
                   "route_out": "/route", "command": "/command", "no_way_out": "/no_way", "abort_reason": "/abort_reason"})
    return kit, b


def tick(kit, b, dt: float = 1 / 30):
    kit.clock.advance(dt)
    if written("/command"):
        __import__("py_trees").blackboard.Blackboard.unset("/command")
    return run(b)


def stopped() -> bool:
    return written("/command") and get("/command").command == Command.STOP


def test_the_leaf_holds_the_rover_while_it_plans_then_puts_the_corners_through_the_door_first():
    kit, b = leaf()
    assert tick(kit, b) == S.RUNNING and stopped()  # the plan is under way on the worker
    b.router.wait()
    assert tick(kit, b) == S.SUCCESS
    route = get("/route")
    assert route.goal == GOAL_WP and route.points[-1] == GOAL_WP
    corners = [w for w in route.points if w.inserted]
    assert corners and min(w.y for w in corners) < 1.0  # through the door
    assert any("on the whole map" in e for e in kit.events(WAYPOINT_INSERTED))
    # Planned once: the route ahead is clear on the map now, then and at the next check.
    assert tick(kit, b) == S.FAILURE and not stopped() and b.router.pending is None
    assert tick(kit, b, P.map_route_period) == S.FAILURE and b.router.pending is None
    b.shutdown()


def test_a_straight_leg_clear_on_the_map_is_left_to_the_local_map():
    # A box 1 m ahead on the way (new: the local map's), the goal in the same room.
    kit, b = leaf(goal=Waypoint(0.0, 2.0))
    occupy(get("/local_map"), [(0.0, 4.0), (0.04, 4.0)])
    assert tick(kit, b) == S.FAILURE and b.router.pending is None and not stopped()


def test_without_a_loaded_map_the_leaf_does_nothing_unless_told_always():
    kit, b = leaf(prior=False)
    assert tick(kit, b) == S.FAILURE and b.router.pending is None
    # Told always: the wall counts where it lasts without a loaded map, beyond the window.
    kit, b = leaf(P.with_overrides(map_route="always"), prior=False, pose=Pose(-1.5, 5.0, 90.0))
    assert tick(kit, b) == S.RUNNING and b.router.pending == GOAL_WP
    kit, b = leaf(P.with_overrides(map_route="always"), prior=False)
    assert tick(kit, b) == S.FAILURE  # in the window it is the local map's
    kit, b = leaf(P.with_overrides(map_route="off"))
    assert tick(kit, b) == S.FAILURE and b.router.pending is None


@pytest.mark.parametrize("unreachable", ["skip", "fail"])
def test_no_way_on_the_whole_map_is_said_held_still_and_given_up(unreachable):
    p = P.with_overrides(unreachable=unreachable)
    kit, b = leaf(p, door=False)
    assert tick(kit, b) == S.RUNNING
    b.router.wait()
    assert tick(kit, b) == S.RUNNING and stopped()
    assert kit.events(NO_WAY_ON_MAP) == ["no way to waypoint (4.00, 5.00) wp1 on the whole map"]
    # Held still while it watches; no plan again before unreachable_confirm.
    for _ in range(10):
        assert tick(kit, b, 0.1) == S.RUNNING and stopped() and b.router.pending is None
    kit.clock.advance(p.unreachable_confirm)
    assert tick(kit, b) == S.RUNNING and b.router.pending == GOAL_WP  # once more, on the map as it is now
    b.router.wait()
    text = "waypoint (4.00, 5.00) unreachable: no way to it on the whole map"
    if unreachable == "skip":
        assert tick(kit, b) == S.SUCCESS
        assert get("/route").skipped == (GOAL_WP,) and get("/route").goal is None
        assert kit.events(WAYPOINT_SKIPPED) == [text + "; skipped"]
    else:
        assert tick(kit, b) == S.FAILURE
        assert get("/abort_reason") == text and not kit.events(WAYPOINT_SKIPPED)


def test_the_local_maps_no_way_is_planned_over_the_whole_map_and_cleared():
    kit, b = leaf(goal=Waypoint(0.0, 2.0))
    assert tick(kit, b) == S.FAILURE  # the leg is clear on the map
    blackboard_set("/no_way", Waypoint(0.0, 2.0))  # the local map found no way (its window)
    assert tick(kit, b) == S.RUNNING and b.router.pending == Waypoint(0.0, 2.0)
    b.router.wait()
    assert tick(kit, b) == S.SUCCESS and not written("/no_way")
    # Said again at once: planned again only map_route_period after.
    blackboard_set("/no_way", Waypoint(0.0, 2.0))
    assert tick(kit, b) == S.FAILURE and b.router.pending is None
    assert tick(kit, b, P.map_route_period) == S.RUNNING


def test_a_detour_the_local_map_put_into_the_dead_end_is_replaced_at_the_next_check():
    kit, b = leaf()
    tick(kit, b)
    b.router.wait()
    assert tick(kit, b) == S.SUCCESS
    # The local avoidance replaced the corners by a way to the wall (its window ends there).
    blackboard_set("/route", get("/route").with_detour([(1.5, 5.5)]))
    assert tick(kit, b) == S.FAILURE  # not before the check is due
    assert tick(kit, b, P.map_route_period) == S.RUNNING and stopped()
    b.router.wait()
    assert tick(kit, b) == S.SUCCESS
    assert min(w.y for w in get("/route").points if w.inserted) < 1.0


def test_a_large_map_is_read_a_strip_a_tick_the_rover_held_still(monkeypatch):
    monkeypatch.setattr(GridBuilder, "STRIP_CELLS", 5000)
    kit, b = leaf()
    statuses = []
    while b.router.pending is None:
        statuses.append(tick(kit, b))
        assert statuses[-1] == S.RUNNING and stopped()
    assert len(statuses) > 3
    b.router.wait()
    assert tick(kit, b) == S.SUCCESS


def test_in_a_simulation_as_fast_as_the_machine_the_plan_is_taken_the_tick_after_it_was_handed_over():
    # The rover's time runs only with the ticks: the tick waits for the worker, and a simulated
    # run is the same each time.
    kit, b = leaf()
    assert tick(kit, b) == S.RUNNING and b.router.pending == GOAL_WP
    assert tick(kit, b) == S.SUCCESS
    # Kept to real time (pace 1), the tick does not wait: the plan is taken when it is there.
    kit, b = leaf()
    kit.clock.pace = 1.0
    statuses = [tick(kit, b)]
    while statuses[-1] == S.RUNNING and len(statuses) < 10_000:
        statuses.append(tick(kit, b))
    assert statuses[-1] == S.SUCCESS
