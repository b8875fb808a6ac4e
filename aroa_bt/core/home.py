"""The way home: where home is, how to get there, and the track driven that a retrace follows
back (as ArduPilot's SmartRTL: the track keeps a point every ``home_track_step`` and drops every
loop it closes, so a patrol's laps or a back-and-forth are not driven again on the way home)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from aroa_bt.core.waypoints import Waypoint

RETRACE, PLAN = "retrace", "plan"
STOP, HOME = "stop", "home"

Point = tuple[float, float]


@dataclass(frozen=True)
class Home:
    x: float
    y: float
    #: retrace: back along the track driven; plan: straight for home, planned round what the map holds.
    via: str = RETRACE
    #: What a failed mission does: stop where it is, or go home (``on_failure:``).
    on_failure: str = STOP


def extended(track: tuple[Point, ...], x: float, y: float, step: float) -> tuple[Point, ...]:
    """The track with the rover at (x, y): unchanged within ``step`` of its last point; cut back
    to the oldest earlier point within ``step`` (the loop since then closed); else one point more."""
    if track and math.hypot(x - track[-1][0], y - track[-1][1]) < step:
        return track
    for i, (px, py) in enumerate(track[:-1]):
        if math.hypot(x - px, y - py) < step:
            return track[:i + 1]
    return track + ((x, y),)


def simplified(points: list[Point], tolerance: float) -> list[Point]:
    """Douglas-Peucker: the fewest of ``points`` (the ends kept) within ``tolerance`` of the line."""
    if len(points) < 3:
        return list(points)
    (ax, ay), (bx, by) = points[0], points[-1]
    length = math.hypot(bx - ax, by - ay)
    far, at = -1.0, 0
    for i, (px, py) in enumerate(points[1:-1], start=1):
        d = (abs((bx - ax) * (ay - py) - (ax - px) * (by - ay)) / length if length > 0
             else math.hypot(px - ax, py - ay))
        if d > far:
            far, at = d, i
    if far <= tolerance:
        return [points[0], points[-1]]
    return simplified(points[:at + 1], tolerance)[:-1] + simplified(points[at:], tolerance)


def way_home(home: Home, track: tuple[Point, ...], at: Point, tolerance: float, near: float) -> tuple[Waypoint, ...]:
    """The route home from ``at``: home alone (``plan``), or the track back, simplified within
    ``tolerance``, its points within ``near`` of the rover left out, as detour corners (a leg
    found blocked is planned again straight for home), then home."""
    goal = Waypoint(home.x, home.y, name="home")
    if home.via == PLAN:
        return (goal,)
    back = simplified([at] + list(reversed(track)) + [(home.x, home.y)], tolerance)[1:-1]
    back = [p for p in back if math.hypot(p[0] - at[0], p[1] - at[1]) > near
            and math.hypot(p[0] - home.x, p[1] - home.y) > near]
    return tuple(Waypoint(x, y, inserted=True, name="home_via") for x, y in back) + (goal,)
