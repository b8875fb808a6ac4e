"""Depth frames rendered from geometry: a flat floor and axis-aligned boxes in the rover frame.

Each pixel's ray (the camera model's, in the camera frame ``(xn, yn, 1)`` per metre of depth) is
turned into the rover frame with the mount, and the nearest surface it meets gives the depth.
Used by the tests and the detection benchmark.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aroa_bt.perception.camera_model import CameraModel
from aroa_bt.perception.detector import pixel_rays
from aroa_bt.perception.geometry import Mount


@dataclass(frozen=True)
class Box:
    """Rover frame: x (lateral, + right) and y (forward) extents, from the floor up to ``top``."""

    x0: float
    x1: float
    y0: float
    y1: float
    top: float
    bottom: float = 0.0


def render(camera: CameraModel, mount: Mount, boxes: list[Box] = (), floor: bool = True,
           far: float = 8.0, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """HxW float32 depth (camera z, m); NaN where nothing is hit within ``far``."""
    xn, yn = pixel_rays(camera)
    rot, t = mount.rotation(), mount.translation()
    a = [rot[i, 0] * xn + rot[i, 1] * yn + rot[i, 2] for i in range(3)]
    depth = np.full(xn.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if floor:
            s = -t[2] / a[2]
            depth = np.where((s > 0) & (s < depth), s, depth)
        for b in boxes:
            lo = np.full(xn.shape, 0.0)
            hi = np.full(xn.shape, np.inf)
            for i, (mn, mx) in enumerate(((b.x0, b.x1), (b.y0, b.y1), (b.bottom, b.top))):
                s1, s2 = (mn - t[i]) / a[i], (mx - t[i]) / a[i]
                near, farr = np.minimum(s1, s2), np.maximum(s1, s2)
                inside = (t[i] >= mn) & (t[i] <= mx)
                parallel = a[i] == 0
                near = np.where(parallel, np.where(inside, -np.inf, np.inf), near)
                farr = np.where(parallel, np.where(inside, np.inf, -np.inf), farr)
                lo, hi = np.maximum(lo, near), np.minimum(hi, farr)
            s = np.where((lo <= hi) & (lo > 0), lo, np.inf)
            depth = np.minimum(depth, s)
    if noise > 0:
        rng = np.random.default_rng(seed)
        depth = depth + rng.normal(0.0, noise, depth.shape)
    depth[~np.isfinite(depth) | (depth > far)] = np.nan
    return depth.astype(np.float32)
