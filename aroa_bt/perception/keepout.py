"""Keepout zones against the rover: which count where it stands, their cells on the local map's
grid (the planner's keepout mask), whether the footprint driving on would enter one, and the
shortest way out of one it is already in (``aroa_bt.core.zones``).

A zone the rover is in, or nearer than the planner's inflation plus ``zone_margin`` (it may have
started there, or drifted there), does not count: it is being left, by its shortest way out. Every
other zone counts, grown by ``zone_margin`` on the map, so a plan keeps the footprint that far out.
"""

from __future__ import annotations

import math
from typing import Iterable

import cv2
import numpy as np

from aroa_bt.core.frames import rover_to_mission
from aroa_bt.core.params import Params
from aroa_bt.core.zones import KEEPOUT, Point, Zone, polygons_overlap
from aroa_bt.perception.local_map import LocalMap, PoseLike
from aroa_bt.perception.planner import inflation_radius


class Keepout:
    def __init__(self, zones: Iterable[Zone], params: Params) -> None:
        self.zones = tuple(z for z in zones if z.type == KEEPOUT)
        self.p = params
        self._masks: dict[tuple, np.ndarray] = {}

    def near(self) -> float:
        """Nearer a zone than this (m) the rover counts as in it."""
        return inflation_radius(self.p) + self.p.zone_margin

    def inside(self, x: float, y: float) -> Zone | None:
        """The zone the rover at (x, y) is in (or too near), None when it is clear of them all."""
        return next((z for z in self.zones if z.reaches(x, y, self.near() - 1e-6)), None)

    def counted(self, x: float, y: float) -> tuple[Zone, ...]:
        return tuple(z for z in self.zones if not z.reaches(x, y, self.near() - 1e-6))

    def way_out(self, zone: Zone, x: float, y: float) -> Point:
        """Where the shortest way out of ``zone`` from (x, y) ends: clear of it by more than
        ``near`` by the waypoint radius and the mask's cells (its margin rounds up by two), so
        the zone counts again once it is reached and the legs from there are clear of its mask."""
        return zone.way_out(x, y, self.near() + self.p.waypoint_radius + 3 * self.p.map_resolution)

    def mask(self, m: LocalMap, x: float, y: float) -> np.ndarray | None:
        """The map's cells (any part of their square) within ``zone_margin`` of a zone that
        counts with the rover at (x, y); None when none does."""
        zones = self.counted(x, y)
        if not zones:
            return None
        key = (m.origin, m.shape, m.resolution, tuple(z.index for z in zones))
        mask = self._masks.get(key)
        if mask is None:
            mask = self._masks[key] = _rasterised(zones, m.origin, m.shape, m.resolution, self.p.zone_margin)
            if len(self._masks) > 64:  # the map moves with the rover: keep the recent windows only
                self._masks.pop(next(iter(self._masks)))
        return mask

    def ahead(self, pose: PoseLike, distance: float) -> Zone | None:
        """The counted zone the footprint would enter driving ``distance`` on from ``pose``."""
        swept = footprint(pose, self.p, distance)
        return next((z for z in self.counted(pose.x, pose.y) if polygons_overlap(swept, z.polygon)), None)


    def room_behind(self, pose: PoseLike, distance: float, step: float = 0.01) -> float:
        """How far (m, up to ``distance``, in ``step``s) the footprint can back straight up from
        ``pose`` before it enters a counted zone."""
        zones = self.counted(pose.x, pose.y)
        room = 0.0
        while room < distance - 1e-9:
            d = min(distance, room + step)
            swept = footprint(pose, self.p, behind=d)
            if any(polygons_overlap(swept, z.polygon) for z in zones):
                break
            room = d
        return room


def footprint(pose: PoseLike, params: Params, ahead: float = 0.0, behind: float = 0.0) -> tuple[Point, ...]:
    """The footprint's corners at ``pose`` (mission frame), its front ``ahead`` m further on and its
    rear ``behind`` m further back."""
    w, l = params.robot_width / 2.0, params.robot_length / 2.0
    corners = ((-w, -l - behind), (w, -l - behind), (w, l + ahead), (-w, l + ahead))
    return tuple((float(a), float(b)) for a, b in (rover_to_mission(pose.x, pose.y, pose.heading, off, fwd)
                                                   for off, fwd in corners))


def _rasterised(zones: tuple[Zone, ...], origin: tuple[float, float], shape: tuple[int, int], res: float,
                margin: float) -> np.ndarray:
    """Cells whose square reaches within ``margin`` of a zone: the polygons filled through the
    cells' centres, grown by the margin and one cell more (a cell only partly inside counts)."""
    img = np.zeros(shape, dtype=np.uint8)
    ox, oy = origin
    shift = 4  # sixteenths of a cell
    polys = [np.round(((np.asarray(z.polygon) - (ox, oy)) / res - 0.5) * (1 << shift)).astype(np.int32)
             for z in zones]
    cv2.fillPoly(img, polys, 1, lineType=cv2.LINE_8, shift=shift)
    cv2.polylines(img, polys, True, 1, lineType=cv2.LINE_8, shift=shift)  # thin parts between centres
    k = int(math.ceil(margin / res)) + 1
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1))
    return cv2.dilate(img, disc).astype(bool)
