"""The rover's footprint, the shapes it sweeps, and which cells of the local map lie in them.

**When a cell counts.** A map cell is a square ``map_resolution`` on a side, and what the map
holds there may be anywhere in it. A cell counts in a shape when any part of its square, edges
included, lies within the shape. Every query here, and the planner's clearance, keeps that one
rule (``cell_side``): a cell that only reaches into the footprint is in the footprint. The one
approximation is on the safe side: ``room_behind`` takes a cell's reach along the heading (the
projection of its square), which may be a little nearer than its nearest corner.

The shapes, each in the frame it is stated in (``aroa_bt.core.frames``):

* a rectangle of the rover frame at a pose (the footprint, the corridor ahead, the room behind);
* a disc (what a turn in place sweeps, a corner's turning circle);
* the points within a radius of a segment (a leg of a plan);
* the footprint turning in place, as rectangles every few degrees of the turn.

Queries take the cells as their centres (mission frame) and the side of the cells: ``side`` 0
makes them points.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from aroa_bt.core.frames import mission_to_rover, rover_to_mission, wrap_deg
from aroa_bt.perception.local_map import LocalMap, PoseLike

#: What rounding may take from a distance that is exactly on a boundary, m: on it counts.
_EPS = 1e-9
#: The footprint turning in place is checked at least this often, deg.
_TURN_STEP = 5.0


# ---------------------------------------------------------------------------------- the rule
def cell_side(m: LocalMap) -> float:
    """The side of the square each of the map's cells counts as: its own (the rule above)."""
    return m.resolution


def in_rectangle(px: np.ndarray, py: np.ndarray, side: float, x: float, y: float, heading: float,
                 fwd_min: float, fwd_max: float, half_width: float) -> np.ndarray:
    """Which cells (centres px, py, squares of ``side`` along the mission axes) reach into the
    rectangle ``fwd_min <= forward <= fwd_max``, ``|offset| <= half_width`` of the rover frame at
    (x, y, heading). Separating axes: the rectangle's two and the cells' two."""
    fwd, lat = mission_to_rover(px, py, x, y, heading)
    h = side / 2.0
    r = math.radians(heading)
    s, c = abs(math.sin(r)), abs(math.cos(r))
    e = h * (s + c) + _EPS  # half a cell's extent along the rover's axes
    hit = (fwd >= fwd_min - e) & (fwd <= fwd_max + e) & (np.abs(lat) <= half_width + e)
    if h > 0.0:
        half_len = (fwd_max - fwd_min) / 2.0
        cx, cy = rover_to_mission(x, y, heading, 0.0, (fwd_min + fwd_max) / 2.0)
        hit &= np.abs(px - cx) <= half_len * s + half_width * c + h + _EPS
        hit &= np.abs(py - cy) <= half_len * c + half_width * s + h + _EPS
    return hit


def in_disc(px: np.ndarray, py: np.ndarray, side: float, x: float, y: float, radius: float) -> np.ndarray:
    """Which cells reach into the disc of ``radius`` round (x, y): the square's nearest point to
    the centre is within the radius."""
    h = side / 2.0
    dx = np.maximum(np.abs(px - x) - h, 0.0)
    dy = np.maximum(np.abs(py - y) - h, 0.0)
    return dx * dx + dy * dy <= (radius + _EPS) ** 2


def near_segment(px: np.ndarray, py: np.ndarray, side: float, a: tuple[float, float],
                 b: tuple[float, float], radius: float) -> np.ndarray:
    """Which cells have a point within ``radius`` of the segment a-b. Two convex shapes apart
    are nearest at a corner of one of them: the segment's ends to the square, the square's
    corners to the segment; a segment that crosses the square is at no distance from it."""
    h = side / 2.0
    d2 = _segment_d2(px, py, a, b)
    if h == 0.0 or px.size == 0:
        return d2 <= (radius + _EPS) ** 2
    out = d2 <= (radius + _EPS) ** 2  # the centre alone is near enough
    maybe = ~out & (d2 <= (radius + h * math.sqrt(2.0) + _EPS) ** 2)
    if maybe.any():
        qx, qy = px[maybe], py[maybe]
        best = np.minimum(_square_d2(qx, qy, h, *a), _square_d2(qx, qy, h, *b))
        for sx in (-h, h):
            for sy in (-h, h):
                best = np.minimum(best, _segment_d2(qx + sx, qy + sy, a, b))
        out[maybe] = (best <= (radius + _EPS) ** 2) | _crosses(qx, qy, h, a, b)
    return out


def _segment_d2(px: np.ndarray, py: np.ndarray, a: tuple[float, float], b: tuple[float, float]) -> np.ndarray:
    """Squared distance from each point to the segment a-b."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = dx * dx + dy * dy
    t = np.zeros_like(px) if n == 0 else np.clip(((px - a[0]) * dx + (py - a[1]) * dy) / n, 0.0, 1.0)
    return (px - a[0] - t * dx) ** 2 + (py - a[1] - t * dy) ** 2


def _square_d2(px: np.ndarray, py: np.ndarray, h: float, x: float, y: float) -> np.ndarray:
    """Squared distance from the point (x, y) to each square of half side h."""
    dx = np.maximum(np.abs(px - x) - h, 0.0)
    dy = np.maximum(np.abs(py - y) - h, 0.0)
    return dx * dx + dy * dy


def _crosses(px: np.ndarray, py: np.ndarray, h: float, a: tuple[float, float], b: tuple[float, float]) -> np.ndarray:
    """The segment a-b passes through each square (separating axes: x, y and the segment's normal)."""
    hit = (np.minimum(a[0], b[0]) <= px + h) & (np.maximum(a[0], b[0]) >= px - h)
    hit &= (np.minimum(a[1], b[1]) <= py + h) & (np.maximum(a[1], b[1]) >= py - h)
    nx, ny = a[1] - b[1], b[0] - a[0]
    return hit & (np.abs(nx * (px - a[0]) + ny * (py - a[1])) <= h * (abs(nx) + abs(ny)) + _EPS)


def clearance_grid(solid: np.ndarray, resolution: float) -> np.ndarray:
    """Distance (m) from each cell's centre to the nearest point of a solid cell's square; 0 in
    a solid cell, inf when none is solid."""
    return np.ascontiguousarray(clearance_nodes(solid, resolution)[1::2, 1::2])


def clearance_nodes(solid: np.ndarray, resolution: float) -> np.ndarray:
    """Distance (m) from each point of the grid of cell centres, corners and side middles (half
    a cell apart, shape ``(2h + 1, 2w + 1)``: centre (iy, ix) is node (2 iy + 1, 2 ix + 1)) to the
    nearest point of a solid cell's square; inf when none is solid. Exact at those points: the
    nearest point of a square to one of them is one of its corners or side middles, so the
    distance transform runs on that grid."""
    h, w = solid.shape
    if not solid.any():
        return np.full((2 * h + 1, 2 * w + 1), np.inf, dtype=np.float32)
    nodes = np.zeros((2 * h + 1, 2 * w + 1), dtype=np.uint8)
    nodes[1::2, 1::2] = solid
    nodes = cv2.dilate(nodes, np.ones((3, 3), np.uint8))  # each solid cell's corners and side middles
    d = cv2.distanceTransform((nodes == 0).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    # Each distance is the root of a whole number of half cells squared: snapped to it, the same
    # map always gives the same clearances, to the bit (OpenCV 4.6's, Debian bookworm's, differs in
    # the last bit from call to call, on one thread as on many), and equals stay equal, so ties go
    # to the centre.
    np.multiply(d, d, out=d)
    np.sqrt(np.rint(d, out=d), out=d)
    return d * np.float32(resolution / 2.0)


#: The nine points of a cell's square on the grid of ``clearance_nodes``, (dy, dx) in half cells
#: from its centre: the centre first, so that it is the one taken where it is as clear as any.
CELL_POINTS = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


def clearest_points(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each cell, the clearance of the point of its square (centre, corners, side middles)
    farthest from a solid cell, and which point that is (an index into ``CELL_POINTS``). A
    passage an even number of cells wide has its middle on the cells' sides, where no centre is:
    half a cell nearer the middle is what lets the rover's centre line through it."""
    h, w = (nodes.shape[0] - 1) // 2, (nodes.shape[1] - 1) // 2
    each = np.stack([nodes[1 + dy:2 * h + 1 + dy:2, 1 + dx:2 * w + 1 + dx:2] for dy, dx in CELL_POINTS])
    which = np.argmax(each, axis=0)  # the first of equals: the centre where it is as clear
    return np.take_along_axis(each, which[None], axis=0)[0], which


# ---------------------------------------------------------------------------------- the footprint
def footprint_hits(px: np.ndarray, py: np.ndarray, x: float, y: float, heading: float,
                   half_width: float, half_length: float, side: float = 0.0) -> np.ndarray:
    """Which cells (or points: ``side`` 0) reach into the footprint at (x, y, heading)."""
    return in_rectangle(px, py, side, x, y, heading, -half_length, half_length, half_width)


def swept_clear(m: LocalMap, x: float, y: float, heading: float, target: float, margin: float) -> bool:
    """The footprint (grown by ``margin``) turning in place at (x, y) from ``heading`` to ``target``
    the short way reaches into no solid cell (occupied, or unknown just behind an occupied one:
    obstacles have depth the camera does not see)."""
    p = m.params
    px, py = m.solid_centres(p.obstacle_thickness)
    return turn_clear(px, py, cell_side(m), x, y, heading, target,
                      p.robot_width / 2.0 + margin, p.robot_length / 2.0 + margin)


def turn_clear(px: np.ndarray, py: np.ndarray, side: float, x: float, y: float, heading: float, target: float,
               half_width: float, half_length: float) -> bool:
    """No cell (centres px, py) reaches into the footprint of ``half_width`` by ``half_length``
    turning in place at (x, y) from ``heading`` to ``target`` the short way: the swept shape of
    ``swept_clear``, on cells given (the planner's, keepout zones included)."""
    near = in_disc(px, py, side, x, y, math.hypot(half_width, half_length))
    if not near.any():
        return True
    px, py = px[near], py[near]
    turn = wrap_deg(target - heading)
    for a in np.linspace(0.0, turn, max(2, int(abs(turn) / _TURN_STEP) + 2)):
        if footprint_hits(px, py, x, y, heading + float(a), half_width, half_length, side).any():
            return False
    return True


def turn_reach(px: np.ndarray, py: np.ndarray, side: float, x: float, y: float, heading: float,
               half_width: float, half_length: float) -> tuple[float, float]:
    """How far (deg, to the right and to the left, multiples of the turn's checking step up to
    180) the footprint turning in place at (x, y) from ``heading`` stays clear of the cells at
    every step; -1 each way when it is not clear at ``heading`` itself. A turn within them may
    still touch a cell between two steps: ``turn_clear`` has the last word."""
    near = in_disc(px, py, side, x, y, math.hypot(half_width, half_length))
    if not near.any():
        return 180.0, 180.0
    px, py = px[near], py[near]
    if footprint_hits(px, py, x, y, heading, half_width, half_length, side).any():
        return -1.0, -1.0
    out = []
    for sign in (1.0, -1.0):
        a = 0.0
        while a < 180.0 and not footprint_hits(px, py, x, y, heading + sign * (a + _TURN_STEP), half_width,
                                               half_length, side).any():
            a += _TURN_STEP
        out.append(a)
    return out[0], out[1]


# ---------------------------------------------------------------------------------- ahead and behind
def corridor_nearest(m: LocalMap, pose: PoseLike, half_width: float, length: float,
                     seen_only: bool = False) -> tuple[float, float] | None:
    """(forward, offset) in the rover frame of the centre of the nearest solid cell (occupied, or
    unknown just behind an occupied one) that reaches into the corridor ``0 <= forward <=
    length``, ``|offset| <= half_width`` ahead; None when it is clear. ``seen_only``: occupied
    cells alone (to track what the camera sees)."""
    x, y = m.occupied_centres() if seen_only else m.solid_centres(m.params.obstacle_thickness)
    if x.size == 0:
        return None
    inside = in_rectangle(x, y, cell_side(m), pose.x, pose.y, pose.heading, 0.0, length, half_width)
    if not inside.any():
        return None
    fwd, lat = mission_to_rover(x[inside], y[inside], pose.x, pose.y, pose.heading)
    k = int(np.argmin(fwd))
    return float(fwd[k]), float(lat[k])


def room_behind(m: LocalMap, pose: PoseLike, distance: float, margin: float) -> float:
    """How far (m, up to ``distance``) the footprint grown by ``margin`` can back straight up
    before it reaches a solid cell behind it (nothing looks back there: after a turn in place
    the way the rover came is no longer behind it). Behind is from the footprint's rear on; a
    cell counts by its square's near side along the heading."""
    p = m.params
    x, y = m.solid_centres(p.obstacle_thickness)
    if x.size == 0:
        return distance
    rear = p.robot_length / 2.0
    back = rear + margin
    side = cell_side(m)
    behind = in_rectangle(x, y, side, pose.x, pose.y, pose.heading, -back - distance, -rear,
                          p.robot_width / 2.0 + margin)
    if not behind.any():
        return distance
    fwd, _ = mission_to_rover(x[behind], y[behind], pose.x, pose.y, pose.heading)
    r = math.radians(pose.heading)
    reach = side / 2.0 * (abs(math.sin(r)) + abs(math.cos(r)))  # the square's near side
    return min(distance, max(0.0, float(-(fwd.max() + reach)) - back))


def seen_free(m: LocalMap, pose: PoseLike, half_width: float, length: float) -> float:
    """Fraction of sample points of the corridor ahead (its centre line and edges, every 10 cm)
    whose cells the map has seen free (outside the map counts as not seen)."""
    f, o = _corridor_samples(half_width, length)
    if not f.size:
        return 0.0
    x, y = rover_to_mission(pose.x, pose.y, pose.heading, o, f)
    ox, oy = m.origin
    ix = np.floor((x - ox) / m.resolution).astype(np.intp)
    iy = np.floor((y - oy) / m.resolution).astype(np.intp)
    inside = (ix >= 0) & (iy >= 0) & (ix < m.shape[1]) & (iy < m.shape[0])
    return float(np.count_nonzero(m.free()[iy[inside], ix[inside]])) / f.size


@functools.lru_cache(maxsize=8)
def _corridor_samples(half_width: float, length: float) -> tuple[np.ndarray, np.ndarray]:
    """(forward, offset) of the corridor's sample points, m: worked out once per shape."""
    f = np.repeat(np.arange(0.1, length + 1e-9, 0.1), 3)
    return f, np.tile(np.array([-half_width, 0.0, half_width]), f.size // 3)
