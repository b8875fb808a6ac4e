"""2D distances between the rover's footprint and the obstacles' outlines (mission frame, m).

Shapes are convex: rectangles (centre, half sizes along their own x and y, heading/yaw in
degrees clockwise like headings) and circles. A distance of 0 means the shapes touch or overlap.
"""

from __future__ import annotations

import math

from aroa_bt.core.frames import rover_to_mission


def rect_corners(cx: float, cy: float, half_x: float, half_y: float, yaw_deg: float) -> list[tuple[float, float]]:
    """Corners of a rectangle whose own x is ``yaw_deg`` clockwise from the mission x axis."""
    # The rectangle's own (x, y) are a rover frame's (offset, forward) at that heading.
    return [rover_to_mission(cx, cy, yaw_deg, ox, oy)
            for ox, oy in ((-half_x, -half_y), (half_x, -half_y), (half_x, half_y), (-half_x, half_y))]


def _axes(poly: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out = []
    for i in range(len(poly)):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % len(poly)]
        out.append((y0 - y1, x1 - x0))
    return out


def _separated(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> bool:
    for ax, ay in _axes(a) + _axes(b):
        pa = [x * ax + y * ay for x, y in a]
        pb = [x * ax + y * ay for x, y in b]
        if max(pa) < min(pb) or max(pb) < min(pa):
            return True
    return False


def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    dx, dy = bx - ax, by - ay
    n = dx * dx + dy * dy
    f = 0.0 if n == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / n))
    return math.hypot(px - ax - f * dx, py - ay - f * dy)


def polygon_distance(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> float:
    """Distance between two convex polygons; 0 when they overlap."""
    if not _separated(a, b):
        return 0.0
    best = math.inf
    for p, q in ((a, b), (b, a)):
        for px, py in p:
            for i in range(len(q)):
                (ax, ay), (bx, by) = q[i], q[(i + 1) % len(q)]
                best = min(best, _point_segment(px, py, ax, ay, bx, by))
    return best


def rect_circle_distance(cx: float, cy: float, half_x: float, half_y: float, yaw_deg: float,
                         px: float, py: float, radius: float) -> float:
    """Distance between a rectangle and a circle; 0 when they overlap."""
    h = math.radians(yaw_deg)
    c, s = math.cos(h), math.sin(h)
    dx, dy = px - cx, py - cy
    # Inverse of rect_corners' rotation: the circle's centre in the rectangle's own frame.
    lx, ly = dx * c - dy * s, dx * s + dy * c
    ex, ey = max(abs(lx) - half_x, 0.0), max(abs(ly) - half_y, 0.0)
    return max(0.0, math.hypot(ex, ey) - radius)


def point_rect_distance(px: float, py: float, cx: float, cy: float, half_x: float, half_y: float,
                        c: float, s: float) -> float:
    """Distance from a point to a rectangle whose yaw has cosine ``c`` and sine ``s``; 0 inside."""
    dx, dy = px - cx, py - cy
    lx, ly = dx * c - dy * s, dx * s + dy * c
    return math.hypot(max(abs(lx) - half_x, 0.0), max(abs(ly) - half_y, 0.0))


def rect_distance(a: tuple[float, float, float, float, float], b: tuple[float, float, float, float, float]) -> float:
    """Distance between two rectangles given as (cx, cy, half_x, half_y, yaw_deg); 0 when they
    overlap. The same as ``polygon_distance`` of their corners, several times faster: for
    disjoint convex shapes the nearest pair always includes a corner of one of them, and shapes
    whose enclosing circles are apart need no overlap test."""
    ca, cb = rect_corners(*a), rect_corners(*b)
    apart = math.hypot(a[0] - b[0], a[1] - b[1]) > math.hypot(a[2], a[3]) + math.hypot(b[2], b[3])
    if not apart and not _separated(ca, cb):
        return 0.0
    ha, hb = math.radians(a[4]), math.radians(b[4])
    cosb, sinb, cosa, sina = math.cos(hb), math.sin(hb), math.cos(ha), math.sin(ha)
    best = math.inf
    for px, py in ca:
        best = min(best, point_rect_distance(px, py, b[0], b[1], b[2], b[3], cosb, sinb))
    for px, py in cb:
        best = min(best, point_rect_distance(px, py, a[0], a[1], a[2], a[3], cosa, sina))
    return best
