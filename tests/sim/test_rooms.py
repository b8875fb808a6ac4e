"""The furnished rooms (aroa_bt.testing.rooms): every kind on seeds 1-20 is a world the simulator
loads, with waypoints where the rover fits and turns, legs it can drive, routes of the kind's
length that end at the start, and (but for the featureless hall) walls in the camera's range."""

from __future__ import annotations

import math

import pytest

from aroa_bt.app.mission import load_mission
from aroa_bt.core.params import Params
from aroa_bt.drivers.sim.contact import rect_circle_distance, rect_distance
from aroa_bt.drivers.sim.world import Cylinder, load_world
from aroa_bt.testing import rooms, worlds

SEEDS = range(1, 21)
P = Params()


def _footprint_gap(world, x: float, y: float, heading: float) -> float:
    """The simulator's distance from the footprint grown by the envelope margin, at (x, y,
    heading), to the nearest obstacle the rover can hit."""
    hx, hy = P.robot_width / 2 + P.envelope_margin, P.robot_length / 2 + P.envelope_margin
    best = math.inf
    for ob in world.obstacles:
        if not ob.overlaps_heights(0.0, P.robot_height):
            continue
        ox, oy = ob.position(0.0)
        if isinstance(ob, Cylinder):
            d = rect_circle_distance(x, y, hx, hy, heading, ox, oy, ob.radius)
        else:
            d = rect_distance((x, y, hx, hy, heading), (ox, oy, ob.size[0] / 2, ob.size[1] / 2, ob.yaw))
        best = min(best, d)
    return best


@pytest.fixture(scope="module", params=list(rooms.KINDS))
def cases(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(request.param)
    out = []
    for seed in SEEDS:
        case = rooms.make(request.param, seed)
        mission = load_mission(case.write(folder, "aroa", seed))
        out.append((seed, case, load_world(mission.world), mission))
    return out


def test_every_seed_is_a_world_the_simulator_loads(cases):
    for seed, case, world, mission in cases:
        assert len(world.obstacles) == len(case.obstacles) >= 4, seed
        assert [tuple(w) for w in case.route] == [(w.x, w.y) for w in mission.waypoints], seed
    assert len({str(c.obstacles) for _, c, _, _ in cases}) == len(cases)  # every seed its own room


def test_the_rover_fits_and_turns_at_every_waypoint(cases):
    for seed, case, world, _ in cases:
        for x, y in {case.start[:2], *case.route}:
            gap = min(_footprint_gap(world, x, y, h) for h in range(0, 180, 10))
            assert gap > 0.0, (case.kind, seed, (x, y), gap)
            assert rooms.clearance(case.obstacles, (x, y)) >= rooms.WAYPOINT_CLEARANCE - 1e-3, (case.kind, seed, (x, y))


def test_every_leg_is_straight_and_reachable(cases):
    for seed, case, world, _ in cases:
        for a, b in rooms.legs(case):
            assert rooms.clearance(case.obstacles, a, b) >= rooms.LEG_CLEARANCE - 1e-3, (case.kind, seed, a, b)
            # The footprint along the leg, facing along it, is clear of everything (the simulator's geometry).
            heading = math.degrees(math.atan2(b[0] - a[0], b[1] - a[1]))
            n = max(2, int(math.dist(a, b) / 0.2))
            assert all(_footprint_gap(world, a[0] + (b[0] - a[0]) * i / n, a[1] + (b[1] - a[1]) * i / n, heading) > 0
                       for i in range(n + 1)), (case.kind, seed, a, b)
            # A grid search with the envelope's inflation finds the way, about as long as the leg.
            found = worlds.shortest_path(worlds.WorldCase(case.kind, case.obstacles, [b], start=(*a, 0.0)),
                                         res=0.05, inflate=P.envelope_half_width)
            assert found is not None and found <= 1.09 * math.dist(a, b) + 0.1, (case.kind, seed, a, b, found)


def test_routes_have_the_kinds_length_and_end_at_the_start(cases):
    lo, hi = rooms.ROUTE_LENGTH[cases[0][1].kind]
    for seed, case, _, _ in cases:
        assert lo <= rooms.route_length(case) <= hi, (seed, rooms.route_length(case))
        assert tuple(case.route[-1]) == case.start[:2], seed
        first = case.route[0]
        assert math.degrees(math.atan2(first[0] - case.start[0], first[1] - case.start[1])) == pytest.approx(
            case.start[2], abs=0.01)  # it starts facing the first waypoint


def test_walls_are_in_view_but_for_the_featureless_hall(cases):
    for seed, case, _, _ in cases:
        nearest = max(rooms.clearance(case.obstacles, a) for a in _along(case))
        if case.kind == "featureless":
            # Nothing within the camera's range of any point of the route (its mount is near the centre).
            assert min(rooms.clearance(case.obstacles, a, b) for a, b in rooms.legs(case)) > P.max_range + 0.5, seed
        else:
            assert nearest < 2.5, (case.kind, seed)  # something within 2.5 m all the way


def _along(case, step: float = 0.25):
    for a, b in rooms.legs(case):
        n = max(1, int(math.dist(a, b) / step))
        yield from ((a[0] + (b[0] - a[0]) * i / n, a[1] + (b[1] - a[1]) * i / n) for i in range(n + 1))


def _vertical_walls(case):
    return [o for o in case.obstacles if o["type"] == "box" and o["height"] == 0.6 and abs(o["yaw"] + 90) < 1e-6]


def test_the_kinds_are_what_they_say():
    corridor = rooms.make("corridor", 3)
    xs = sorted(o["center"][0] for o in _vertical_walls(corridor))
    assert len(xs) == 2 and xs[1] - xs[0] - rooms.WALL == pytest.approx(1.6)  # between the walls' faces
    assert math.dist(corridor.route[0], corridor.start[:2]) == pytest.approx(8.0)
    assert len(corridor.route) == 4  # out and back twice
    for seed in (3, 4):
        two = rooms.make("two_rooms", seed)
        walls = _vertical_walls(two)
        outer = (min(o["center"][0] for o in walls), max(o["center"][0] for o in walls))
        a, b = sorted((o for o in walls if o["center"][0] not in outer), key=lambda o: o["center"][1])
        assert a["center"][0] == b["center"][0]  # the wall between the rooms, in two parts
        door = (b["center"][1] - b["size"][0] / 2) - (a["center"][1] + a["size"][0] / 2)
        assert door == pytest.approx(0.8)
        x = a["center"][0]
        crossings = sum(1 for p, q in zip(two.route, two.route[1:]) if (p[0] - x) * (q[0] - x) < 0)
        assert crossings in (4, 6)  # 2 or 3 times there and back
