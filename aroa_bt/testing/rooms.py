"""Furnished rooms generated from a seed, for the localisation bench and its tests.

Each kind is a function ``(rng) -> WorldCase`` (as in ``aroa_bt.testing.worlds``) that draws the
room's sizes, its furniture and its route from ``rng``, so every seed is a different room of
its kind. Every route ends where it started. Kinds:

``table_laps``
    A living room: a table in it, a sofa or two and more against the walls; laps round the
    table, 30-60 m.
``two_rooms``
    Two furnished rooms through a 0.8 m door; there and back 2 or 3 times, 30-60 m.
``corridor``
    A 1.6 m corridor with cabinets and radiators along its walls; 8 m out and back twice.
``serpentine``
    An office with rows of desks and chairs; a serpentine between the rows and back, 30-60 m.
``featureless``
    An open hall: nothing within the camera's range (``max_range``) of any point of the route,
    which loops round an empty square, 20-40 m.

Waypoints keep ``WAYPOINT_CLEARANCE`` from every obstacle (the rover turns in place there) and
every leg, the straight line between two waypoints, keeps ``LEG_CLEARANCE``; furniture keeps a
little more (``FURNITURE_GAP``) from the legs. ``clearance`` measures both.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from aroa_bt.core.params import Params
from aroa_bt.drivers.sim.contact import rect_circle_distance, rect_distance
from aroa_bt.perception.planner import turn_radius
from aroa_bt.testing.worlds import WorldCase, box, cyl, wall

Point = tuple[float, float]

_P = Params()
#: m: a waypoint keeps this far from every obstacle: the disc the footprint sweeps turning in
#: place, the envelope margin and the waypoint radius (the rover may turn anywhere within it);
#: and, whichever way the rover faces there, its camera (``camera_offset_y`` ahead of the centre)
#: 0.25 m farther from it than ``min_range``: nearer, a wall filling the view gives no depth,
#: and a blind camera stops the rover.
WAYPOINT_CLEARANCE = max(turn_radius(_P) + _P.envelope_margin + _P.waypoint_radius,
                         _P.min_range + 0.25 + _P.camera_offset_y)
#: m: a leg keeps this far from every obstacle: half the envelope's width and 5 cm.
LEG_CLEARANCE = _P.envelope_half_width + 0.05
#: m: furniture keeps this much more than ``LEG_CLEARANCE`` from the legs (the door and the
#: corridor are as narrow as they are; the furniture need not be).
FURNITURE_GAP = 0.15
#: m: the walls' thickness (``worlds.wall``'s).
WALL = 0.10
#: m: the route's length range of each kind.
ROUTE_LENGTH = {"table_laps": (30.0, 60.0), "two_rooms": (30.0, 60.0), "corridor": (30.0, 34.0),
                "serpentine": (30.0, 60.0), "featureless": (20.0, 40.0)}


# ---------------------------------------------------------------------------------- geometry
def solid(obstacle: dict) -> bool:
    """Whether the rover can hit it: a table top above the envelope is passed under."""
    return obstacle.get("base", 0.0) < _P.envelope_top


def clearance(obstacles: Sequence[dict], a: Point, b: Point | None = None) -> float:
    """Distance (m) from the segment a-b (the point a without b) to the nearest solid obstacle's
    outline; inf with none."""
    b = a if b is None else b
    length = math.hypot(b[0] - a[0], b[1] - a[1])
    bearing = math.degrees(math.atan2(b[0] - a[0], b[1] - a[1])) if length > 0 else 0.0
    # The segment as a rectangle of no width, its own y along it (the contact module's convention).
    seg = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, 0.0, length / 2, bearing)
    best = math.inf
    for o in obstacles:
        if not solid(o):
            continue
        (cx, cy) = o["center"]
        if o["type"] == "cylinder":
            d = rect_circle_distance(*seg, cx, cy, o["radius"])
        else:
            d = rect_distance(seg, (cx, cy, o["size"][0] / 2, o["size"][1] / 2, o.get("yaw", 0.0)))
        best = min(best, d)
    return best


def route_length(case: WorldCase) -> float:
    """Length (m) of the straight legs from the start through every waypoint."""
    pts = [case.start[:2]] + list(case.route)
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts, pts[1:]))


def legs(case: WorldCase) -> list[tuple[Point, Point]]:
    """The route's legs, from the start, each once (laps repeat them)."""
    pts = [case.start[:2]] + list(case.route)
    out: list[tuple[Point, Point]] = []
    for a, b in zip(pts, pts[1:]):
        if (a, b) not in out and (b, a) not in out:
            out.append((a, b))
    return out


def _heading(a: Point, b: Point) -> float:
    """Heading (deg, clockwise from +y) from a to b."""
    return math.degrees(math.atan2(b[0] - a[0], b[1] - a[1]))


def _case(kind: str, obstacles: list[dict], start: Point, route: list[Point], description: str) -> WorldCase:
    """A case starting at ``start`` facing the first waypoint."""
    pts = [tuple(round(float(v), 3) for v in p) for p in route]
    s = tuple(round(float(v), 3) for v in start)
    return WorldCase(kind, obstacles, pts, (s[0], s[1], round(_heading(s, pts[0]), 2)), description=description)


def _walls(x0: float, y0: float, x1: float, y1: float) -> list[dict]:
    """Four walls round the floor [x0, x1] x [y0, y1], their inner faces on its edges."""
    t = WALL / 2
    return [wall(x0 - WALL, y0 - t, x1 + WALL, y0 - t), wall(x0 - WALL, y1 + t, x1 + WALL, y1 + t),
            wall(x0 - t, y0, x0 - t, y1), wall(x1 + t, y0, x1 + t, y1)]


def _fits(o: dict, placed: Sequence[dict], route_legs: Sequence[tuple[Point, Point]], gap: float) -> bool:
    """Whether ``o`` keeps clear of what is placed, ``gap`` from every leg and
    ``WAYPOINT_CLEARANCE`` (or ``gap`` if more) from every waypoint."""
    if _overlaps(o, placed):
        return False
    near = max(gap, WAYPOINT_CLEARANCE)
    return all(clearance([o], a, b) >= gap and clearance([o], a) >= near and clearance([o], b) >= near
               for a, b in route_legs)


def _overlaps(o: dict, placed: Sequence[dict]) -> bool:
    """Whether ``o`` comes within 2 cm of anything placed (each shape against each; a table top
    too: nothing stands under one)."""
    for p in placed:
        if o["type"] == "cylinder" and p["type"] == "cylinder":
            d = math.dist(o["center"], p["center"]) - o["radius"] - p["radius"]
        elif o["type"] == "cylinder" or p["type"] == "cylinder":
            c, r = (o, p) if o["type"] == "cylinder" else (p, o)
            d = rect_circle_distance(*_rect(r), *c["center"], c["radius"])
        else:
            d = rect_distance(_rect(o), _rect(p))
        if d < 0.02:
            return True
    return False


def _rect(o: dict) -> tuple[float, float, float, float, float]:
    return (o["center"][0], o["center"][1], o["size"][0] / 2, o["size"][1] / 2, o.get("yaw", 0.0))


def _furnish(rng: np.random.Generator, floor: tuple[float, float, float, float], items: Sequence[tuple],
             placed: list[dict], route_legs: Sequence[tuple[Point, Point]], sides: Sequence[int] = (0, 1, 2, 3),
             tries: int = 60) -> int:
    """Puts each item (``(along, depth, height, where)``, ``where`` "wall" or "free"; a cylinder
    is ``(radius, None, height, where)``) on ``floor`` = (x0, y0, x1, y1), against one of its
    ``sides`` (0 bottom, 1 top, 2 left, 3 right) drawn at random or anywhere, where it fits
    (``_fits``); appends to ``placed``; returns how many it placed."""
    x0, y0, x1, y1 = floor
    n = 0
    for along, depth, height, where in items:
        for _ in range(tries):
            if depth is None:  # a cylinder: a plant, a lamp, a chair
                r = along
                if where == "wall":
                    side = int(rng.choice(sides))
                    u = rng.uniform(0.0, 1.0)
                    cx, cy = [(x0 + r + u * (x1 - x0 - 2 * r), y0 + r), (x0 + r + u * (x1 - x0 - 2 * r), y1 - r),
                              (x0 + r, y0 + r + u * (y1 - y0 - 2 * r)), (x1 - r, y0 + r + u * (y1 - y0 - 2 * r))][side]
                else:
                    cx, cy = rng.uniform(x0 + r, x1 - r), rng.uniform(y0 + r, y1 - r)
                o = cyl(cx, cy, r, height)
            elif where == "wall":
                side = int(rng.choice(sides))
                off = depth / 2 + rng.uniform(0.0, 0.03)
                if side < 2:  # along a wall of constant y
                    if x1 - x0 < along:
                        continue
                    cx = rng.uniform(x0 + along / 2, x1 - along / 2)
                    o = box(cx, y0 + off if side == 0 else y1 - off, along, depth, height)
                else:
                    if y1 - y0 < along:
                        continue
                    cy = rng.uniform(y0 + along / 2, y1 - along / 2)
                    o = box(x0 + off if side == 2 else x1 - off, cy, depth, along, height)
            else:
                yaw = rng.uniform(-90.0, 90.0)
                reach = math.hypot(along, depth) / 2
                if x1 - x0 < 2 * reach or y1 - y0 < 2 * reach:
                    continue
                o = box(rng.uniform(x0 + reach, x1 - reach), rng.uniform(y0 + reach, y1 - reach), along, depth,
                        height, yaw)
            if _fits(o, placed, route_legs, LEG_CLEARANCE + FURNITURE_GAP):
                placed.append(o)
                n += 1
                break
    return n


# ---------------------------------------------------------------------------------- kinds
def table_laps(rng: np.random.Generator) -> WorldCase:
    tw, td = rng.uniform(1.2, 1.8), rng.uniform(0.8, 1.0)  # the table
    d = rng.uniform(0.6, 0.8)  # the route's distance from the table's edges
    ax, ay = tw / 2 + d, td / 2 + d  # the loop's half sizes
    gaps = rng.uniform(0.7, 1.1, 4)  # loop to wall: bottom, top, left, right (``_furnish``'s sides)
    sofas = rng.choice(4, size=int(rng.integers(1, 3)), replace=False)
    sofa_depth = rng.uniform(0.8, 0.95)
    for s in sofas:  # room for a sofa beyond the loop on its side
        gaps[s] += sofa_depth + LEG_CLEARANCE + FURNITURE_GAP
    x0, y0 = 0.0, 0.0
    x1, y1 = gaps[2] + 2 * ax + gaps[3], gaps[0] + 2 * ay + gaps[1]
    tx, ty = gaps[2] + ax, gaps[0] + ay
    # A dining table: a top the rover passes under, on four legs it does not.
    leg = 0.03
    obs = _walls(x0, y0, x1, y1) + [box(tx, ty, tw, td, 0.04, base=0.71)]
    obs += [cyl(tx + sx * (tw / 2 - 0.06), ty + sy * (td / 2 - 0.06), leg, 0.71) for sx in (-1, 1) for sy in (-1, 1)]
    corners = [(tx - ax, ty - ay), (tx - ax, ty + ay), (tx + ax, ty + ay), (tx + ax, ty - ay)]
    if rng.random() < 0.5:
        corners = corners[:1] + corners[:0:-1]  # the other way round
    perimeter = 4 * (ax + ay)
    lo, hi = ROUTE_LENGTH["table_laps"]
    laps = int(rng.integers(math.ceil(lo / perimeter), math.floor(hi / perimeter) + 1))
    route = (corners[1:] + corners[:1]) * laps
    route_legs = list(zip(corners, corners[1:] + corners[:1]))
    n_sofas = 0
    for s in sofas:  # against its wall, along it, clear of the other sofa
        n_sofas += _furnish(rng, (x0, y0, x1, y1), [(rng.uniform(1.6, 2.2), sofa_depth, 0.8, "wall")], obs, route_legs,
                 sides=(int(s),))
    extras = [(rng.uniform(0.8, 1.6), rng.uniform(0.3, 0.45), 1.8, "wall"),   # shelves
              (rng.uniform(0.8, 1.2), rng.uniform(0.4, 0.5), 0.5, "wall"),    # a TV bench
              (rng.uniform(0.15, 0.25), None, 1.0, "wall"),                   # a plant
              (rng.uniform(0.7, 0.85), rng.uniform(0.7, 0.85), 0.8, "free")]  # an armchair
    n = _furnish(rng, (x0, y0, x1, y1), extras[: int(rng.integers(2, 5))], obs, route_legs)
    return _case("table_laps", obs, corners[0], route,
                 f"a {x1:.1f} x {y1:.1f} m living room, a {tw:.1f} x {td:.1f} m table, {n_sofas} sofa(s), "
                 f"{n} more pieces; {laps} laps of {perimeter:.1f} m round the table")


def two_rooms(rng: np.random.Generator) -> WorldCase:
    door = 0.8
    wa, wb, h = rng.uniform(3.6, 4.8), rng.uniform(3.6, 4.8), rng.uniform(3.0, 4.2)
    yd = rng.uniform(0.7 + door / 2, h - 0.7 - door / 2)  # the door's middle
    xw = wa + WALL / 2  # the wall between the rooms, its centre line
    xb = wa + WALL  # room B's floor starts here
    e = rng.uniform(0.7, 1.0, 2)  # the waypoints before and after the door, from its faces
    s = (rng.uniform(0.7, 1.2), rng.uniform(0.7, h - 0.7))
    da, db = (wa - e[0], yd), (xb + e[1], yd)
    t = (xb + wb - rng.uniform(0.7, 1.2), rng.uniform(0.7, h - 0.7))
    trip = [da, db, t, db, da, s]
    one_way = math.dist(s, da) + math.dist(da, db) + math.dist(db, t)
    lo, hi = ROUTE_LENGTH["two_rooms"]
    trips = [n for n in (2, 3) if lo <= 2 * n * one_way <= hi] or [2]
    n = int(rng.choice(trips))
    obs = _walls(0.0, 0.0, xb + wb, h)[:2]
    obs += [wall(-WALL / 2, 0.0, -WALL / 2, h), wall(xb + wb + WALL / 2, 0.0, xb + wb + WALL / 2, h),
            wall(xw, 0.0, xw, yd - door / 2), wall(xw, yd + door / 2, xw, h)]
    route_legs = list(zip([s] + trip[:3], trip[:3]))
    k = sum(_furnish(rng, floor, _room_pieces(rng)[: int(rng.integers(2, 5))], obs, route_legs)
            for floor in ((0.0, 0.0, wa, h), (xb, 0.0, xb + wb, h)))
    return _case("two_rooms", obs, s, trip * n,
                 f"rooms of {wa:.1f} and {wb:.1f} x {h:.1f} m, a {door:g} m door at y={yd:.2f}, {k} pieces; "
                 f"{n} times there and back, {one_way:.1f} m each way")


def _room_pieces(rng: np.random.Generator) -> list[tuple]:
    return [(rng.uniform(1.0, 2.0), rng.uniform(0.5, 0.6), 1.9, "wall"),   # a wardrobe
            (rng.uniform(1.9, 2.1), rng.uniform(0.9, 1.5), 0.5, "wall"),   # a bed
            (rng.uniform(1.0, 1.4), rng.uniform(0.6, 0.7), 0.75, "wall"),  # a desk
            (rng.uniform(0.5, 0.8), rng.uniform(0.5, 0.8), 0.45, "free")]  # a low table


def corridor(rng: np.random.Generator) -> WorldCase:
    width, out = 1.6, 8.0
    half = width / 2
    ends = rng.uniform(0.66, 0.9, 2)  # the end walls' faces beyond the two waypoints
    xo = rng.uniform(-0.12, 0.12)  # the waypoints' line, off the middle
    s, o = (xo, 0.0), (xo, out)
    obs = _walls(-half, -ends[0], half, out + ends[1])
    route_legs = [(s, o)]
    pieces = [(rng.uniform(0.4, 1.2), rng.uniform(0.08, 0.25), rng.uniform(0.4, 1.0), "wall")
              for _ in range(int(rng.integers(2, 6)))]  # cabinets and radiators
    placed = _furnish(rng, (-half, -ends[0], half, out + ends[1]), pieces, obs, route_legs, sides=(2, 3))
    return _case("corridor", obs, s, [o, s, o, s],
                 f"a {width:g} m corridor, {out:g} m between its waypoints, {placed} pieces on its walls")


def serpentine(rng: np.random.Generator) -> WorldCase:
    lo, hi = ROUTE_LENGTH["serpentine"]
    while True:  # sizes whose serpentine, there and back, is in range for 3 or 4 aisles
        passage, aisle = rng.uniform(1.32, 1.6), rng.uniform(1.32, 1.7)
        desk_depth, row = rng.uniform(0.7, 0.8), rng.uniform(3.5, 5.5)
        along = row + passage
        lengths = {k: 2 * (k * along + (k - 1) * (aisle + desk_depth)) for k in (3, 4)}
        fits = [k for k, v in lengths.items() if lo <= v <= hi]
        if fits:
            break
    k = int(rng.choice(fits))
    w = 2 * passage + row
    h = k * aisle + (k - 1) * desk_depth
    ys = [i * (aisle + desk_depth) + aisle / 2 for i in range(k)]  # the aisles' middles
    left, right = passage / 2, passage + row + passage / 2
    forward: list[Point] = []
    for i, y in enumerate(ys):
        forward += [(left, y), (right, y)] if i % 2 == 0 else [(right, y), (left, y)]
    route = forward[1:] + forward[-2::-1]
    route_legs = list(zip(forward, forward[1:]))
    obs = _walls(0.0, 0.0, w, h)
    chairs = []
    for i in range(k - 1):  # a row of desks between aisles i and i + 1
        y_row = (i + 1) * aisle + i * desk_depth + desk_depth / 2
        n = int(rng.integers(2, 5))
        widths = rng.dirichlet(np.ones(n) * 4) * row
        x = passage
        for dw in widths:
            obs.append(box(x + dw / 2, y_row, dw - 0.02, desk_depth, 0.75))
            for side in (-1, 1):
                if rng.random() < 0.5:
                    r = rng.uniform(0.2, 0.25)
                    chairs.append((x + dw / 2 + rng.uniform(-0.2, 0.2), y_row + side * (desk_depth / 2 + r - 0.1), r))
            x += dw
    for cx, cy, r in chairs:  # a chair pushed in under its desk, as far as it fits
        c = cyl(cx, cy, r, 0.9)
        if not _overlaps(c, [o for o in obs if o["type"] == "cylinder"]) and _fits(c, [], route_legs, LEG_CLEARANCE):
            obs.append(c)
    extras = [(rng.uniform(0.15, 0.25), None, 1.0, "wall") for _ in range(2)]  # plants
    extras.append((rng.uniform(0.8, 1.2), rng.uniform(0.4, 0.5), 1.9, "wall"))  # a cupboard
    _furnish(rng, (0.0, 0.0, w, h), extras, obs, route_legs)
    return _case("serpentine", obs, forward[0], route,
                 f"a {w:.1f} x {h:.1f} m office, {k - 1} rows of desks, a serpentine through {k} aisles and back")


def featureless(rng: np.random.Generator) -> WorldCase:
    a, b = rng.uniform(2.5, 4.0), rng.uniform(2.5, 4.0)
    corners = [(0.0, 0.0), (0.0, b), (a, b), (a, 0.0)]
    lo, hi = ROUTE_LENGTH["featureless"]
    perimeter = 2 * (a + b)
    laps = int(rng.integers(math.ceil(lo / perimeter), math.floor(hi / perimeter) + 1))
    far = _P.max_range + rng.uniform(1.0, 3.0, 4)  # the hall's walls, beyond the camera's range
    obs = _walls(-far[0], -far[2], a + far[1], b + far[3])
    return _case("featureless", obs, corners[0], (corners[1:] + corners[:1]) * laps,
                 f"an open hall, {laps} laps of a {a:.1f} x {b:.1f} m square, no wall within {far.min():.1f} m")


KINDS: dict[str, Callable[[np.random.Generator], WorldCase]] = {
    f.__name__: f for f in (table_laps, two_rooms, corridor, serpentine, featureless)}


def make(kind: str, seed: int) -> WorldCase:
    return KINDS[kind](np.random.default_rng([seed, list(KINDS).index(kind), 16]))
