"""The rover's four Sharp GP2D12 IR rangers, simulated: two at the front corners looking ahead,
two beside them looking down at the floor.

A front ranger casts one ray forward (along the rover's heading) from its corner of the
footprint (``robot_width`` / 2 - ``CORNER_INSET`` right or left of the centre line,
``robot_length`` / 2 ahead of the reference point) at ``HEIGHT`` above the floor, against the
outlines of the obstacles that span that height. A reading is the distance plus noise
(``SIGMA``, clipped to +-``NOISE_LIMIT``); the GP2D12 measures 0.10 - 0.80 m, so anything
nearer or farther (or nothing) reads NaN. Nearer than ``FRONT_STOP`` (0.20 m, including nearer
than 0.10 m: the firmware decides on the raw reading) counts as near, for the firmware's
``front_obstacle``. The down rangers see the flat floor at ``DOWN_RANGE``.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
from aroa_bt.drivers.rover import Pose

from aroa_bt.core.frames import rover_to_mission

from .world import Box, Cylinder, Obstacle

MIN_RANGE, MAX_RANGE = 0.10, 0.80  # m: what a GP2D12 measures
SIGMA, NOISE_LIMIT = 0.012, 0.03  # m
FRONT_STOP = 0.20  # m: the firmware's front_obstacle distance
HEIGHT = 0.10  # m: the front rangers' beams above the floor
CORNER_INSET = 0.03  # m: from the footprint's side to a front ranger
DOWN_RANGE = 0.12  # m: from a down ranger to the floor

Placed = Sequence[tuple[Obstacle, tuple[float, float]]]


def ray_distance(ox: float, oy: float, heading_deg: float, ob: Obstacle, center: tuple[float, float]) -> float:
    """Distance along a ray from (ox, oy) at ``heading_deg`` (clockwise from +y) to the obstacle's
    outline; 0 from inside, inf when it misses."""
    h = math.radians(heading_deg)
    dx, dy = math.sin(h), math.cos(h)
    px, py = ox - center[0], oy - center[1]
    if isinstance(ob, Cylinder):
        b = px * dx + py * dy
        c = px * px + py * py - ob.radius * ob.radius
        if c <= 0.0:
            return 0.0
        disc = b * b - c
        if disc < 0.0 or b > 0.0:
            return math.inf
        return -b - math.sqrt(disc)
    if isinstance(ob, Box):
        # Into the box's own frame (as contact.rect_circle_distance does).
        y = math.radians(ob.yaw)
        cy, sy = math.cos(y), math.sin(y)
        lo = (px * cy - py * sy, px * sy + py * cy)
        ld = (dx * cy - dy * sy, dx * sy + dy * cy)
        near, far = 0.0, math.inf
        for o, d, half in ((lo[0], ld[0], ob.size[0] / 2.0), (lo[1], ld[1], ob.size[1] / 2.0)):
            if abs(d) < 1e-12:
                if abs(o) > half:
                    return math.inf
                continue
            t1, t2 = (-half - o) / d, (half - o) / d
            near, far = max(near, min(t1, t2)), min(far, max(t1, t2))
            if near > far:
                return math.inf
        return near
    raise TypeError(f"cannot range {type(ob).__name__}")


class IrRangers:
    """The rangers of a rover with the footprint ``length`` x ``width``; ``placed()`` gives the
    obstacles with their centres now."""

    def __init__(self, length: float, width: float, placed: Callable[[], Placed], rng: np.random.Generator) -> None:
        side = width / 2.0 - CORNER_INSET
        self.mounts = ((side, length / 2.0), (-side, length / 2.0))  # front-right, front-left
        self._placed = placed
        self._rng = rng

    def read(self, pose: Pose) -> tuple[tuple[float, float, float, float], tuple[bool, bool]]:
        """(front-right, front-left, down-right, down-left) in m (NaN = no valid reading), and
        whether each front ranger sees something at or nearer than ``FRONT_STOP``."""
        noise = np.clip(self._rng.normal(0.0, SIGMA, 4), -NOISE_LIMIT, NOISE_LIMIT)
        obstacles = [(ob, c) for ob, c in self._placed() if ob.base <= HEIGHT <= ob.top]
        front, near = [], []
        for (off, fwd), n in zip(self.mounts, noise[:2]):
            sx, sy = rover_to_mission(pose.x, pose.y, pose.heading, off, fwd)
            d = math.inf
            for ob, c in obstacles:
                if math.hypot(c[0] - sx, c[1] - sy) - ob.reach > MAX_RANGE + NOISE_LIMIT:
                    continue
                d = min(d, ray_distance(sx, sy, pose.heading, ob, c))
            measured = d + float(n)
            near.append(measured <= FRONT_STOP)
            front.append(measured if MIN_RANGE <= d <= MAX_RANGE else math.nan)
        down = [DOWN_RANGE + float(n) for n in noise[2:]]
        return (front[0], front[1], down[0], down[1]), (near[0], near[1])
