"""Zones of a mission, polygons in the mission frame (a loaded map's frame is the mission's):
``keepout`` (the rover never goes in) and ``slow`` (held to the zone's ``speed`` inside).

    zones:
      - {type: keepout, polygon: [[1, 0], [2, 0], [2, 1], [1, 1]]}
      - {type: slow, polygon: [[-1, 2], [1, 2], [1, 3], [-1, 3]], speed: 0.05}

A polygon has at least 3 corners, finite, and its edges do not cross (a closing point equal to
the first is left out). The geometry here is plain: points in, sides and distances out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import COORDINATE_LIMIT_M, known_keys, mapping, number, pair

KEEPOUT, SLOW = "keepout", "slow"
#: The slowest and fastest limit a slow zone may set, m/s (the firmware's FORWARD speeds).
SLOW_SPEED_RANGE = (0.01, 0.30)

Point = tuple[float, float]


@dataclass(frozen=True)
class Zone:
    type: str
    polygon: tuple[Point, ...]
    #: A slow zone's limit, m/s (None for a keepout zone).
    speed: float | None = None
    #: Its place in the mission's ``zones:`` (for the messages).
    index: int = 0

    @property
    def label(self) -> str:
        return f"zones[{self.index}] ({self.type})"

    def contains(self, x: float, y: float) -> bool:
        """(x, y) inside or on the boundary."""
        return self.boundary_distance(x, y) <= 1e-9 or _inside(self.polygon, x, y)

    def boundary_distance(self, x: float, y: float) -> float:
        return min(_segment_distance((x, y), a, b) for a, b in self.edges())

    def reaches(self, x: float, y: float, radius: float) -> bool:
        """(x, y) inside or within ``radius`` of the zone."""
        return _inside(self.polygon, x, y) or self.boundary_distance(x, y) <= radius

    def edges(self) -> list[tuple[Point, Point]]:
        p = self.polygon
        return [(p[i], p[(i + 1) % len(p)]) for i in range(len(p))]

    def way_out(self, x: float, y: float, clearance: float) -> Point:
        """The nearest point ``clearance`` outside the zone from (x, y) inside it: off the nearest
        edge along its outward normal (the shortest way out). A point there that the polygon's
        other edges come nearer to than ``clearance`` (a corner, a narrow part) is pushed on."""
        best = None
        for a, b in self.edges():
            q = _closest_on_segment((x, y), a, b)
            d = math.hypot(q[0] - x, q[1] - y)
            if best is None or d < best[0]:
                best = (d, a, b, q)
        _, a, b, q = best
        ex, ey = b[0] - a[0], b[1] - a[1]
        n = math.hypot(ex, ey)
        # The outward normal: the side of the edge away from the polygon's inside.
        nx, ny = ey / n, -ex / n
        if _inside(self.polygon, q[0] + nx * 1e-6, q[1] + ny * 1e-6):
            nx, ny = -nx, -ny
        step = clearance
        for _ in range(50):
            px, py = q[0] + nx * step, q[1] + ny * step
            if not _inside(self.polygon, px, py) and self.boundary_distance(px, py) >= clearance - 1e-9:
                return px, py
            step += clearance / 4.0
        return px, py


def zones_from(raw: Any, file: str) -> tuple[Zone, ...]:
    """The ``zones:`` of a mission; each error names ``file`` and the key (``zones[i].polygon[j]``)."""
    if not isinstance(raw, list):
        raise InputError(file, "zones", f"expected a list of {{type: keepout | slow, polygon: [[x, y], ...]}}, got {raw!r}")
    return tuple(_zone(z, file, f"zones[{i}]", i) for i, z in enumerate(raw))


def _zone(raw: Any, file: str, key: str, index: int) -> Zone:
    raw = mapping(raw, file, key, "type: keepout or slow, polygon: [[x, y], ...], and a slow zone's speed")
    known_keys(raw, ("type", "polygon", "speed"), file, key)
    kind = raw.get("type")
    if kind not in (KEEPOUT, SLOW):
        raise InputError(file, f"{key}.type", f"expected keepout or slow, got {kind!r}")
    corners = raw.get("polygon")
    if not isinstance(corners, list):
        raise InputError(file, f"{key}.polygon", f"expected a list of at least 3 points [x, y] in m, got {corners!r}")
    points = [pair(p, file, f"{key}.polygon[{j}]", "m", limit=COORDINATE_LIMIT_M) for j, p in enumerate(corners)]
    if len(points) > 1 and points[0] == points[-1]:
        points.pop()  # closed as some tools write them: the first point again
    if len(points) < 3:
        raise InputError(file, f"{key}.polygon", f"expected at least 3 points [x, y] (a closed area), got {len(points)}")
    crossing = _self_crossing(points)
    if crossing is not None:
        i, j = crossing
        raise InputError(file, f"{key}.polygon", f"the edges from point {i} and from point {j} cross or touch; "
                         "expected a simple polygon (corners in order round it)")
    if abs(_area(points)) < 1e-6:
        raise InputError(file, f"{key}.polygon", "encloses no area; expected corners round an area")
    speed = None
    if kind == SLOW:
        if "speed" not in raw:
            raise InputError(file, f"{key}.speed", "missing; expected the slow zone's speed limit in m/s")
        lo, hi = SLOW_SPEED_RANGE
        speed = number(raw["speed"], file, f"{key}.speed", "m/s", low=lo, high=hi)
    elif "speed" in raw:
        raise InputError(file, f"{key}.speed", "a keepout zone has no speed (the rover never goes in); "
                         "expected it only on a slow zone")
    return Zone(kind, tuple(points), speed, index)


def polygons_overlap(a: tuple[Point, ...], b: tuple[Point, ...]) -> bool:
    """Two simple polygons share any point: edges crossing, or one inside the other."""
    ea = [(a[i], a[(i + 1) % len(a)]) for i in range(len(a))]
    eb = [(b[i], b[(i + 1) % len(b)]) for i in range(len(b))]
    if any(_segments_meet(p, q, r, s) for p, q in ea for r, s in eb):
        return True
    return _inside(b, *a[0]) or _inside(a, *b[0])


def _area(p: list[Point]) -> float:
    return 0.5 * sum(p[i][0] * p[(i + 1) % len(p)][1] - p[(i + 1) % len(p)][0] * p[i][1] for i in range(len(p)))


def _self_crossing(p: list[Point]) -> tuple[int, int] | None:
    """The first two edges (by their first point) that meet other than at a corner they share."""
    n = len(p)
    for i in range(n):
        a, b = p[i], p[(i + 1) % n]
        for j in range(i + 1, n):
            c, d = p[j], p[(j + 1) % n]
            if j == i + 1 or (i == 0 and j == n - 1):
                # Neighbours share a corner: they meet elsewhere only by folding back on each other.
                shared, other_a, other_b = (b, a, d) if j == i + 1 else (a, b, c)
                if _cross(shared, other_a, other_b) == 0 and _dot(shared, other_a, other_b) > 0:
                    return i, j
                continue
            if _segments_meet(a, b, c, d):
                return i, j
    return None


def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _dot(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[0] - o[0]) + (a[1] - o[1]) * (b[1] - o[1])


def _on_segment(p: Point, a: Point, b: Point) -> bool:
    return min(a[0], b[0]) - 1e-12 <= p[0] <= max(a[0], b[0]) + 1e-12 and \
        min(a[1], b[1]) - 1e-12 <= p[1] <= max(a[1], b[1]) + 1e-12


def _segments_meet(a: Point, b: Point, c: Point, d: Point) -> bool:
    d1, d2, d3, d4 = _cross(c, d, a), _cross(c, d, b), _cross(a, b, c), _cross(a, b, d)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 and d2 and d3 and d4:
        return True
    return ((d1 == 0 and _on_segment(a, c, d)) or (d2 == 0 and _on_segment(b, c, d))
            or (d3 == 0 and _on_segment(c, a, b)) or (d4 == 0 and _on_segment(d, a, b)))


def _inside(p: tuple[Point, ...] | list[Point], x: float, y: float) -> bool:
    """Even-odd rule (a point on the boundary may go either way: ``Zone.contains`` settles it)."""
    inside = False
    n = len(p)
    for i in range(n):
        (x1, y1), (x2, y2) = p[i], p[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _closest_on_segment(p: Point, a: Point, b: Point) -> Point:
    ex, ey = b[0] - a[0], b[1] - a[1]
    n2 = ex * ex + ey * ey
    t = 0.0 if n2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / n2))
    return a[0] + t * ex, a[1] + t * ey


def _segment_distance(p: Point, a: Point, b: Point) -> float:
    q = _closest_on_segment(p, a, b)
    return math.hypot(p[0] - q[0], p[1] - q[1])
