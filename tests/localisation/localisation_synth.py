"""Synthetic rooms for the localisation tests: axis-aligned rectangles (walls, furniture) on the
floor, the occupancy grid of the cells their outlines pass through (as the local map marks the
cells of the hits), and wide scans ray-cast against the rectangles themselves (one hit per
bearing bin, the nearest, as ``WideScan``)."""

from __future__ import annotations

import math

import numpy as np

from aroa_bt.core.frames import rover_to_mission

RES = 0.04
HALF_FOV = 35.0  # deg, the Kinect v2's field of view is about 70 deg
MAX_RANGE = 4.5  # m


class Room:
    """Rectangles (x0, y0, x1, y1), mission frame, m."""

    def __init__(self) -> None:
        self.rects: list[tuple[float, float, float, float]] = []

    def box(self, x0: float, y0: float, x1: float, y1: float) -> Room:
        self.rects.append((min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)))
        return self

    def walls(self, x0: float, y0: float, x1: float, y1: float, t: float = 0.1) -> Room:
        """Four walls of thickness ``t`` whose inner faces bound [x0, x1] x [y0, y1]."""
        return (self.box(x0 - t, y0 - t, x1 + t, y0).box(x0 - t, y1, x1 + t, y1 + t)
                .box(x0 - t, y0, x0, y1).box(x1, y0, x1 + t, y1))

    def grid(self, origin: tuple[float, float], shape: tuple[int, int], res: float = RES) -> np.ndarray:
        """bool [iy, ix]: the cells the rectangles' outlines pass through."""
        occ = np.zeros(shape, bool)
        for x0, y0, x1, y1 in self.rects:
            nx = max(2, int(math.ceil((x1 - x0) / (res / 4))) + 1)
            ny = max(2, int(math.ceil((y1 - y0) / (res / 4))) + 1)
            xs, ys = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
            px = np.concatenate([xs, xs, np.full(ny, x0), np.full(ny, x1)])
            py = np.concatenate([np.full(nx, y0), np.full(nx, y1), ys, ys])
            ix = np.floor((px - origin[0]) / res).astype(int)
            iy = np.floor((py - origin[1]) / res).astype(int)
            ok = (ix >= 0) & (ix < shape[1]) & (iy >= 0) & (iy < shape[0])
            occ[iy[ok], ix[ok]] = True
        return occ

    def cast(self, x: float, y: float, heading: float, bin_deg: float = 1.0,
             half_fov: float = HALF_FOV, max_range: float = MAX_RANGE, noise: float = 0.0,
             rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Rover-frame points (offset + right, forward) of the nearest rectangle along each
        bearing bin's centre ray from the rover at (x, y, heading), within ``max_range``;
        ``noise``: sigma (m) along the ray."""
        b = np.radians(np.arange(-half_fov + bin_deg / 2, half_fov, bin_deg))
        # The rays' directions in the mission frame, through the one transform.
        dx, dy = rover_to_mission(0.0, 0.0, heading, np.sin(b), np.cos(b))
        r = np.full(b.size, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            for x0, y0, x1, y1 in self.rects:
                tx0, tx1 = (x0 - x) / dx, (x1 - x) / dx
                ty0, ty1 = (y0 - y) / dy, (y1 - y) / dy
                tmin = np.maximum(np.minimum(tx0, tx1), np.minimum(ty0, ty1))
                tmax = np.minimum(np.maximum(tx0, tx1), np.maximum(ty0, ty1))
                hit = (tmax >= np.maximum(tmin, 0.0))
                t = np.where(tmin > 0, tmin, 0.0)
                r = np.where(hit & (t < r), t, r)
        keep = r <= max_range
        r = r[keep]
        if noise > 0:
            r = r + (rng or np.random.default_rng(0)).normal(0.0, noise, r.size)
        return np.sin(b[keep]) * r, np.cos(b[keep]) * r


def living_room() -> Room:
    """A 6 x 5 m room with a sofa, a table, a cupboard and a chair."""
    return (Room().walls(-3.0, -2.0, 3.0, 3.0)
            .box(-2.6, 1.9, -0.8, 2.7)      # sofa
            .box(0.4, 0.3, 1.6, 1.1)        # table
            .box(2.5, -1.5, 3.0, -0.3)      # cupboard
            .box(-1.7, -1.1, -1.25, -0.65))  # chair


def corridor(length: float = 20.0, width: float = 1.6) -> Room:
    """A long corridor along +y, walls only: featureless along its axis."""
    return Room().box(-width / 2 - 0.1, -length / 2, -width / 2, length / 2).box(
        width / 2, -length / 2, width / 2 + 0.1, length / 2)


class Odometry:
    """Wheel odometry and gyro with the platform's flaws: the distance driven scaled by
    ``1 - scale`` (slip, encoder scale), the turns by ``1 + gain`` (the gyro's gain), and a
    heading drift of ``drift`` deg per metre. ``pose`` follows the true motion given step by step."""

    def __init__(self, start, scale: float = 0.02, gain: float = 0.01, drift: float = 0.2) -> None:
        self.x, self.y, self.heading = float(start.x), float(start.y), float(start.heading)
        self.scale, self.gain, self.drift = scale, gain, drift

    def step(self, forward: float, turn: float) -> None:
        """The rover drove ``forward`` m then turned ``turn`` deg (truly)."""
        d = forward * (1.0 - self.scale)
        self.x, self.y = rover_to_mission(self.x, self.y, self.heading, 0.0, d)
        self.heading += turn * (1.0 + self.gain) + self.drift * abs(forward)

    @property
    def pose(self):
        from aroa_bt.drivers.rover import Pose
        return Pose(self.x, self.y, self.heading)


def wide_scan(room: Room, x: float, y: float, heading: float, stamp: float, seq: int,
              origin: tuple[float, float] = (-0.03, -0.10), bin_deg: float = 1.0, noise: float = 0.0,
              rng: np.random.Generator | None = None):
    """The :class:`WideScan` a camera at ``origin`` (rover frame) on the rover at (x, y, heading)
    makes of the room: per 1 deg bin the range of the nearest rectangle (inf: none within
    ``MAX_RANGE``), free up to it (or to ``MAX_RANGE``), nothing measured nearer than 0.5 m."""
    from aroa_bt.perception.scan import WideScan

    cx, cy = rover_to_mission(x, y, heading, origin[0], origin[1])
    bearings = np.arange(-HALF_FOV + bin_deg / 2, HALF_FOV, bin_deg)
    off, fwd = room.cast(cx, cy, heading, bin_deg=bin_deg, noise=noise, rng=rng)
    hit = np.full(bearings.size, np.inf)
    b = np.degrees(np.arctan2(off, fwd))
    idx = np.clip(np.round((b - bearings[0]) / bin_deg).astype(int), 0, bearings.size - 1)
    hit[idx] = np.hypot(off, fwd)
    return WideScan(stamp=stamp, seq=seq, origin=origin, bearings=bearings, hit_range=hit,
                    free_range=np.minimum(hit, MAX_RANGE), near_range=np.full(bearings.size, 0.5))
