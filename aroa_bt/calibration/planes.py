"""Plane fits to 3D points (numpy only): least squares and RANSAC."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Plane:
    """Points p with ``normal . p + offset = 0``; ``normal`` is a unit vector."""

    normal: np.ndarray
    offset: float

    def distances(self, pts: np.ndarray) -> np.ndarray:
        """Signed distances of N x 3 points, + on the side the normal points to."""
        return pts @ self.normal + self.offset

    def facing_origin(self) -> "Plane":
        """The same plane with its normal towards the origin (the camera): offset > 0."""
        return self if self.offset >= 0 else Plane(-self.normal, -self.offset)


def fit_plane(pts: np.ndarray) -> Plane:
    """Total least squares: the normal is the direction of least spread about the centroid."""
    centre = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centre, full_matrices=False)
    n = vt[2] / np.linalg.norm(vt[2])
    return Plane(n, float(-n @ centre))


def ransac_plane(pts: np.ndarray, threshold: float, iterations: int = 300,
                 seed: int = 0) -> tuple[Plane, np.ndarray]:
    """The plane with most points within ``threshold``, refined by least squares on them.

    Returns (plane, inlier mask). Deterministic for a given seed so a calibration can be repeated.
    """
    rng = np.random.default_rng(seed)
    n = len(pts)
    if n < 3:
        raise ValueError("a plane needs at least 3 points")
    # Score on a subsample: enough to rank candidates, much cheaper than all points.
    probe = pts if n <= 20000 else pts[rng.choice(n, 20000, replace=False)]
    best_count, best = -1, None
    for _ in range(iterations):
        a, b, c = pts[rng.choice(n, 3, replace=False)]
        normal = np.cross(b - a, c - a)
        length = np.linalg.norm(normal)
        if length < 1e-12:
            continue
        normal /= length
        count = int(np.count_nonzero(np.abs((probe - a) @ normal) < threshold))
        if count > best_count:
            best_count, best = count, Plane(normal, float(-normal @ a))
    if best is None:
        raise ValueError("all samples were collinear")
    inliers = np.abs(best.distances(pts)) < threshold
    # Two rounds of least squares, each on the points near the previous fit.
    for _ in range(2):
        best = fit_plane(pts[inliers])
        inliers = np.abs(best.distances(pts)) < threshold
    return best, inliers
