"""Depth frames for calibration: read them, check them against the camera, back-project them."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from aroa_bt.core.errors import InputError
from aroa_bt.perception.camera_model import CameraModel


def read_frames(paths: Sequence[str | Path], depth_scale: float | None, camera: CameraModel) -> list[np.ndarray]:
    """Every frame as HxW float32 metres (NaN invalid); each must have the camera's size."""
    from aroa_bt.drivers.frame_readers import read_depth_file

    if depth_scale is not None and not (depth_scale > 0 and np.isfinite(depth_scale)):
        raise InputError(None, "--depth-scale", f"expected metres per depth unit > 0, got {depth_scale!r}")
    frames = []
    for p in paths:
        depth = read_depth_file(p, depth_scale)
        if depth.shape != (camera.height, camera.width):
            raise InputError(p, None, f"frame is {depth.shape[1]}x{depth.shape[0]} but the camera is "
                             f"{camera.width}x{camera.height}; give the depth camera's file with --camera")
        frames.append(depth)
    return frames


def ray_grids(camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """(xn, yn) of every pixel's viewing ray (xn, yn, 1), undistorted when the camera says so."""
    from aroa_bt.perception.detector import pixel_rays
    return pixel_rays(camera)


def back_project(depth: np.ndarray, rays: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(N x 3 camera-frame points of the valid pixels, their flat pixel indices)."""
    xn, yn = rays
    valid = np.isfinite(depth) & (depth > 0)
    idx = np.flatnonzero(valid)
    z = depth.ravel()[idx].astype(np.float64)
    pts = np.column_stack([xn.ravel()[idx] * z, yn.ravel()[idx] * z, z])
    return pts, idx
