"""Local obstacle maps for tests: built from real wide scans through ``LocalMap.update``, or with
chosen cells made occupied directly.

    m = centred_map(Params(), Pose(0, 0, 0))
    occupy_box(m, -0.2, 0.9, 0.2, 1.1)                     # a 0.4 x 0.2 m box ahead
    scan = wide_face(params, stamp=0.0, seq=1, forward=1.0, left=-0.2, right=0.2)
    m.update(pose, with_wide(obstacles.clear(), scan), (), stamp=0.0)   # one real frame
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from aroa_bt.core.params import Params
from aroa_bt.perception.local_map import LocalMap, PoseLike
from aroa_bt.perception.scan import ObstacleScan, WideScan

#: Half the field of view of the wide scans built here, deg (the Kinect v2's is about 35).
HALF_FOV = 35.0


def centred_map(params: Params, pose: PoseLike, stamp: float = 0.0) -> LocalMap:
    """An empty map centred on ``pose`` (every cell unknown)."""
    m = LocalMap(params)
    m.update(pose, None, (), stamp)
    return m


def clear(m: LocalMap) -> None:
    """Nothing known anywhere."""
    m._l[:] = 0.0
    m.changed()


def occupy(m: LocalMap, points, logodds: float | None = None) -> None:
    """Make the cells of the mission points (x, y) occupied (``map_logodds_max`` by default)."""
    value = m.params.map_logodds_max if logodds is None else logodds
    for x, y in points:
        cell = m.cell_of(float(x), float(y))
        assert cell is not None, f"({x}, {y}) is outside the map"
        m._l[cell] = value
    m.changed()


def unseen_depth(m: LocalMap, points) -> None:
    """Make the cells of the mission points unknown cells just behind a surface seen (what
    ``LocalMap.solid`` counts as the obstacle's depth, when an occupied cell is near)."""
    for x, y in points:
        cell = m.cell_of(float(x), float(y))
        assert cell is not None, f"({x}, {y}) is outside the map"
        m._l[cell] = 0.0
        m._behind[cell] = True
    m.changed()


def occupy_box(m: LocalMap, x0: float, y0: float, x1: float, y1: float) -> None:
    """Every cell whose centre lies in the mission-frame rectangle [x0, x1] x [y0, y1]."""
    _fill_box(m, x0, y0, x1, y1, m.params.map_logodds_max)


def free_box(m: LocalMap, x0: float, y0: float, x1: float, y1: float) -> None:
    """Make the cells in the rectangle known free (``map_logodds_min``)."""
    _fill_box(m, x0, y0, x1, y1, m.params.map_logodds_min)


def _fill_box(m: LocalMap, x0: float, y0: float, x1: float, y1: float, logodds: float) -> None:
    res = m.resolution
    ox, oy = m.origin
    ix0, ix1 = math.ceil((x0 - ox) / res - 0.5), math.floor((x1 - ox) / res - 0.5)
    iy0, iy1 = math.ceil((y0 - oy) / res - 0.5), math.floor((y1 - oy) / res - 0.5)
    n = m.shape[0]
    m._l[max(0, iy0):min(n, iy1 + 1), max(0, ix0):min(n, ix1 + 1)] = logodds
    m.changed()


def occupied_points(m: LocalMap) -> list[tuple[float, float]]:
    """Mission-frame centres of the occupied cells."""
    iy, ix = np.nonzero(m.occupied())
    return [m.center_of(int(a), int(b)) for a, b in zip(iy, ix)]


def wide_face(params: Params, stamp: float, seq: int, forward: float | None, left: float = -math.inf,
              right: float = math.inf, bin_deg: float = 1.0, near: float | None = None) -> WideScan:
    """A wide scan of a flat face ``forward`` m ahead of the rover's reference point spanning
    lateral offsets [left, right] (rover frame, + right); every other bearing sees free floor out
    to ``max_range``. ``forward`` None: nothing seen at all. ``near`` is the nearest measurable
    distance (default: ``min_range`` less the camera's offset behind the reference point)."""
    ox, oy = params.camera_offset_x, params.camera_offset_y
    bearings = np.arange(-HALF_FOV + bin_deg / 2, HALF_FOV, bin_deg)
    b = np.radians(bearings)
    s, c = np.sin(b), np.cos(b)
    hit = np.full(bearings.shape, np.inf)
    if forward is not None:
        t = (forward - oy) / c  # along the ray from the camera to the face's plane
        lat = ox + t * s
        on = (t > 0) & (lat >= left) & (lat <= right)
        hit[on] = t[on] * 1.0
    free = np.minimum(hit, params.max_range)
    near_range = np.full(bearings.shape, params.min_range if near is None else near)
    return WideScan(stamp, seq, (ox, oy), bearings.astype(np.float64), hit, free, near_range)


def with_wide(scan: ObstacleScan, wide: WideScan) -> ObstacleScan:
    """The scan with this wide scan (the ``ScriptedObstacles`` scans carry none)."""
    return dataclasses.replace(scan, wide=dataclasses.replace(wide, stamp=scan.stamp, seq=scan.seq))
