"""The obstacle scan: what one depth frame says about the region ahead (SPEC 6, 7).

A scan keeps the 2D obstacle vector (the nearest forward distance in each lateral column of the
envelope) so that the questions that depend on a detection depth (is there an obstacle nearer
than the next waypoint? which side to turn?) are answered from a few dozen numbers, per tick,
without touching the image again.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np


class Side(enum.Enum):
    LEFT = "LEFT"
    RIGHT = "RIGHT"


@dataclass(frozen=True)
class Assessment:
    """The scan judged against a detection depth (m, forward from the reference point)."""

    obstacle: bool
    nearest_m: float | None
    nearest_offset_m: float | None
    weight_left: float
    weight_right: float
    #: The side to turn to avoid it (SPEC 7.1), None when there is no obstacle.
    turn: Side | None


@dataclass(frozen=True)
class WideScan:
    """The whole field of view as a 2D laser scan in the rover frame (as pointcloud_to_laserscan
    makes one), rays starting at the camera's floor point ``origin``.

    Per bearing bin: ``hit_range``, the horizontal distance of the nearest surface inside the
    obstacle height band (inf: none seen; ``aroa_bt.perception.wide_scan``: the mean of the
    points within a noise window of the nearest), at ``hit_bearing`` (the mean bearing of those
    points, within the bin; None: the free ray's); ``free_range``, how far the view is known
    free along ``ray_bearings`` (the mean bearing of the bin's pixels, inside the view in its
    partly covered edge bins; None: the bins' centres): the farthest valid measurement below
    the band's top, capped at the nearest point hit; 0: nothing seen, which is unknown, not
    free; ``near_range``, the nearest distance the camera can measure in that
    bin at all (nearer is never seen: neither free nor hit).
    """

    stamp: float
    seq: int
    #: (offset m + right, forward m) of the camera in the rover frame: where every ray starts.
    origin: tuple[float, float]
    #: Bin centres, deg relative to the rover's heading, + right (clockwise), ascending.
    bearings: np.ndarray
    hit_range: np.ndarray
    free_range: np.ndarray
    near_range: np.ndarray
    hit_bearing: np.ndarray | None = None
    ray_bearings: np.ndarray | None = None

    def hit_bearings(self) -> np.ndarray:
        """Bearing of each bin's hit, deg (its free ray's where it has none)."""
        return self.free_bearings() if self.hit_bearing is None else self.hit_bearing

    def free_bearings(self) -> np.ndarray:
        """Bearing of each bin's free ray, deg."""
        return self.bearings if self.ray_bearings is None else self.ray_bearings

    def hit_points(self) -> tuple[np.ndarray, np.ndarray]:
        """(offset, forward) in the rover frame of every bin's hit, m (bins without one left out)."""
        hit = np.isfinite(self.hit_range)
        b = np.radians(self.hit_bearings()[hit])
        r = self.hit_range[hit]
        return self.origin[0] + r * np.sin(b), self.origin[1] + r * np.cos(b)


@dataclass(frozen=True)
class ObstacleScan:
    stamp: float
    seq: int
    #: Lateral centre of each column, m, + right (rover frame).
    column_offsets: np.ndarray
    #: Nearest forward distance in each column, m; +inf where the column is free.
    column_nearest: np.ndarray
    #: Fraction of the envelope's pixels that hold a valid depth.
    valid_fraction: float
    blind: bool
    #: The whole view as a 2D scan, from the same frame (None when the source gives none).
    wide: WideScan | None = None

    def assess(self, max_depth: float, near_threshold: float = 0.75,
               side_split: float = 0.0) -> Assessment:
        """Obstacle within ``max_depth``, nearest point, side weights and turn side.

        Weight of a side = 1 + sum(1 / distance) over its columns with an obstacle within the
        detection depth. Within ``near_threshold`` the rover turns away from the nearest point's
        side; otherwise away from the heavier side (a tie turns left, as the thesis's code).
        """
        near = self.column_nearest
        hit = near <= max_depth
        if not hit.any():
            return Assessment(False, None, None, 1.0, 1.0, None)
        left = hit & (self.column_offsets <= side_split)
        right = hit & ~left
        w_left = 1.0 + float(np.sum(1.0 / near[left]))
        w_right = 1.0 + float(np.sum(1.0 / near[right]))
        i = int(np.argmin(np.where(hit, near, np.inf)))
        nearest, offset = float(near[i]), float(self.column_offsets[i])
        if nearest <= near_threshold:
            turn = Side.RIGHT if offset <= side_split else Side.LEFT
        else:
            turn = Side.RIGHT if w_left > w_right else Side.LEFT
        return Assessment(True, nearest, offset, w_left, w_right, turn)

    @property
    def nearest(self) -> float:
        """Nearest obstacle at any depth in range, m (inf when none)."""
        return float(self.column_nearest.min()) if self.column_nearest.size else math.inf
