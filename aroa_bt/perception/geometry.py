"""The camera mount and the obstacle envelope, both in the rover frame (``aroa_bt.core.frames``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aroa_bt.core.params import Params

#: The defaults of the mount and the envelope are the parameter schema's.
_DEFAULT = Params()


@dataclass(frozen=True)
class Mount:
    """Where the camera sits on the rover: offsets in m, angles in degrees."""

    offset_x: float = _DEFAULT.camera_offset_x
    offset_y: float = _DEFAULT.camera_offset_y
    height: float = _DEFAULT.camera_height
    pitch: float = _DEFAULT.camera_pitch
    roll: float = _DEFAULT.camera_roll

    @classmethod
    def from_params(cls, p: Params) -> "Mount":
        return cls(p.camera_offset_x, p.camera_offset_y, p.camera_height, p.camera_pitch, p.camera_roll)

    def rotation(self) -> np.ndarray:
        """3x3 matrix taking camera-frame vectors (x right, y down, z forward) to the rover frame
        (x right, y forward, z up)."""
        # Level camera: camera x -> rover x, camera z -> rover y, camera y (down) -> rover -z.
        level = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
        p, r = math.radians(self.pitch), math.radians(self.roll)
        # Pitch down about the rover x axis (forward axis tips towards -z).
        rx = np.array([[1.0, 0.0, 0.0],
                       [0.0, math.cos(p), math.sin(p)],
                       [0.0, -math.sin(p), math.cos(p)]])
        # Roll clockwise seen from behind, about the rover y axis (camera x tips towards -z).
        ry = np.array([[math.cos(r), 0.0, math.sin(r)],
                       [0.0, 1.0, 0.0],
                       [-math.sin(r), 0.0, math.cos(r)]])
        return rx @ ry @ level

    def translation(self) -> np.ndarray:
        return np.array([self.offset_x, self.offset_y, self.height])


@dataclass(frozen=True)
class Envelope:
    """The region ahead of the rover where a point is an obstacle (rover frame, m).

    Lateral: |offset| <= half_width; height: floor_clearance <= z <= top; forward distance from
    the reference point up to the detection depth (given per assessment); camera depth
    min_range..max_range.
    """

    half_width: float = _DEFAULT.envelope_half_width
    floor_clearance: float = _DEFAULT.floor_clearance
    top: float = _DEFAULT.envelope_top
    min_range: float = _DEFAULT.min_range
    max_range: float = _DEFAULT.max_range
    column_width: float = _DEFAULT.column_width

    @classmethod
    def from_params(cls, p: Params) -> "Envelope":
        return cls(p.envelope_half_width, p.floor_clearance, p.envelope_top, p.min_range,
                   p.max_range, p.column_width)

    @property
    def n_columns(self) -> int:
        return int(math.ceil(2 * self.half_width / self.column_width - 1e-9))

    def column_offsets(self) -> np.ndarray:
        """Lateral centre of each column, m, + right."""
        n = self.n_columns
        return -self.half_width + (np.arange(n) + 0.5) * (2 * self.half_width / n)
