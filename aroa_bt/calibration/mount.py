"""The camera's height, pitch and roll from depth frames of the empty floor.

The floor is the dominant plane of the back-projected points: RANSAC finds it among whatever else
is in view, least squares refines it on its inliers. With the floor's upward unit normal ``n`` in
the camera frame and its distance ``h`` from the optical centre, ``Mount.rotation()`` gives
``n = (-cos(pitch) sin(roll), -cos(pitch) cos(roll), -sin(pitch))`` (its third row: rover +z in
camera coordinates) and ``camera_height = h``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from aroa_bt.calibration.depth_io import back_project, ray_grids
from aroa_bt.calibration.planes import Plane, ransac_plane
from aroa_bt.core.errors import InputError
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import CameraModel

#: Points farther than this from the floor plane are not floor (RANSAC threshold), m.
INLIER_THRESHOLD = 0.02
#: The floor must be at least this fraction of the valid pixels, and this many points.
MIN_FLOOR_FRACTION = 0.3
MIN_FLOOR_POINTS = 500
#: Points used at most (a random subset): plenty for a plane, quick on the rover's computer.
MAX_POINTS = 200_000


@dataclass
class MountResult:
    height: float  # m
    pitch: float  # deg, + looking down
    roll: float  # deg, + clockwise seen from behind
    rms: float  # m, floor points to the plane
    n_inliers: int
    inlier_fraction: float
    n_frames: int
    plane: Plane

    def to_dict(self) -> dict:
        return {"camera_height": self.height, "camera_pitch": self.pitch, "camera_roll": self.roll,
                "rms": self.rms, "n_inliers": self.n_inliers, "inlier_fraction": self.inlier_fraction,
                "frames": self.n_frames, "normal": [float(x) for x in self.plane.normal]}


def angles_from_normal(up: np.ndarray) -> tuple[float, float]:
    """(pitch, roll) in degrees from the floor's upward unit normal in the camera frame."""
    pitch = math.degrees(math.asin(float(np.clip(-up[2], -1.0, 1.0))))
    roll = math.degrees(math.atan2(-float(up[0]), -float(up[1])))
    return pitch, roll


def fit_mount(frames: Sequence[np.ndarray], camera: CameraModel,
              names: Sequence[str | Path] | None = None) -> MountResult:
    """Floor plane of the frames (all from the same mount) and the mount it implies."""
    names = [str(n) for n in names] if names is not None else [f"frame {i}" for i in range(len(frames))]
    if not frames:
        raise InputError(None, "FRAMES", "expected at least one depth frame of the empty floor")
    rays = ray_grids(camera)
    clouds = []
    for depth, name in zip(frames, names):
        pts, _ = back_project(depth, rays)
        if len(pts) < MIN_FLOOR_POINTS:
            raise InputError(name, None, f"only {len(pts)} pixels have depth, expected at least "
                             f"{MIN_FLOOR_POINTS}: point the camera at the floor within its range")
        clouds.append(pts)
    pts = np.concatenate(clouds)
    rng = np.random.default_rng(0)
    if len(pts) > MAX_POINTS:
        pts = pts[rng.choice(len(pts), MAX_POINTS, replace=False)]
    plane, inliers = ransac_plane(pts, INLIER_THRESHOLD)
    plane = plane.facing_origin()
    where = names[0] if len(names) == 1 else None
    n_in = int(inliers.sum())
    frac = n_in / len(pts)
    if n_in < MIN_FLOOR_POINTS or frac < MIN_FLOOR_FRACTION:
        raise InputError(where, "FRAMES", f"no floor: the largest plane holds only {frac:.0%} of the points, "
                         f"expected at least {MIN_FLOOR_FRACTION:.0%}; clear the floor in front of the rover")
    if plane.normal[1] > -0.2:
        # The floor's up direction must point up in the image (camera -y): a wall facing the
        # camera or a ceiling is not the floor.
        raise InputError(where, "FRAMES", "the largest plane in view is not the floor (it does not lie "
                         "below the camera); point the camera at the empty floor")
    pitch, roll = angles_from_normal(plane.normal)
    rms = float(np.sqrt(np.mean(plane.distances(pts[inliers]) ** 2)))
    result = MountResult(height=plane.offset, pitch=pitch, roll=roll, rms=rms, n_inliers=n_in,
                         inlier_fraction=frac, n_frames=len(frames), plane=plane)
    # The values must be ones a mission accepts: checked by the parameter schema itself.
    try:
        Params.from_mapping(mount_params(result), file=where, key_prefix="params")
    except InputError as e:
        raise InputError(where, e.key, f"the measured mount (height {result.height:.3f} m, pitch "
                         f"{pitch:.1f} deg, roll {roll:.1f} deg) is outside what a mission accepts: "
                         f"{e.detail}") from None
    return result


def mount_params(result: MountResult) -> dict[str, float]:
    return {"camera_height": round(result.height, 4), "camera_pitch": round(result.pitch, 2),
            "camera_roll": round(result.roll, 2)}


def params_yaml(result: MountResult) -> str:
    """A ``params:`` block to paste into (or include in) a mission."""
    p = mount_params(result)
    return ("# Camera mount measured by `aroa calibrate mount` from "
            f"{result.n_frames} frame(s) of the floor (plane RMS {result.rms * 1000:.1f} mm).\n"
            "params:\n"
            f"  camera_height: {p['camera_height']}  # m\n"
            f"  camera_pitch: {p['camera_pitch']}  # deg, positive looking down\n"
            f"  camera_roll: {p['camera_roll']}  # deg, positive clockwise seen from behind\n")
