"""Kinect v2 depth images of a simulated world, fast enough for 30 fps at many times real time.

Each pixel's ray is cast from the camera, mounted on the rover (``Mount``), against the floor
(z = 0) and the obstacles; the depth is the camera z of the nearest hit (not the ray length),
NaN where nothing is hit or outside the Kinect's 0.5 - 4.5 m. Pixel rays use the OpenCV
convention of ``CameraModel`` (x = (u - cx) z / fx): a ray with camera z = 1 reaches its hit at
parameter t = depth.

Why it is fast:
    * On a flat floor the floor's depth image does not depend on the rover's pose: it is computed
      once per mount, and so is a bank of ``NOISE_BANK`` noisy copies of it (depth noise
      ``NOISE_BASE + NOISE_QUAD * z^2``, ``DROPOUT`` invalid pixels). A frame starts as a copy
      of one of them.
    * Each obstacle's bounding prism is clipped to the space in front of the camera and projected;
      only the pixels of that rectangle are ray-cast (slab test for boxes, quadric for cylinders),
      and their noise and dropouts come from the same bank frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from aroa_bt.drivers.rover import Pose
from aroa_bt.perception.camera_model import KINECT2_IR, CameraModel
from aroa_bt.perception.geometry import Mount

from .world import Box, Cylinder, Obstacle

KINECT_MIN_RANGE = 0.5  # m: nearer, the Kinect v2 returns no depth
KINECT_MAX_RANGE = 4.5  # m
NOISE_BASE = 0.0015  # m: depth noise sigma at 0 m ...
NOISE_QUAD = 0.0015  # m/m^2: ... growing with the square of the depth
DROPOUT = 0.005  # fraction of pixels without a depth in each frame
NOISE_BANK = 8  # precomputed noise / dropout frames, one picked per frame
SPECKLE_SIZE = 4  # px: side of a false-positive cluster
_Z_NEAR = 0.02  # m: obstacles are clipped to camera z >= this before projecting


@dataclass(frozen=True)
class Speckle:
    """A false-positive cluster at a point of the rover frame (offset right, forward, up), m."""

    offset: float
    forward: float
    up: float


def world_from_heading(heading_deg: float) -> np.ndarray:
    """Rotation taking rover-frame vectors (x right, y forward, z up) of a rover with this
    heading to the mission frame (``aroa_bt.frames.rover_to_mission``)."""
    h = math.radians(heading_deg)
    c, s = math.cos(h), math.sin(h)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7))


class DepthRenderer:
    """Renders depth frames for one camera model and mount."""

    def __init__(self, mount: Mount, rng: np.random.Generator, model: CameraModel = KINECT2_IR,
                 bank_size: int = NOISE_BANK) -> None:
        self.model = model
        self.mount = mount
        self.rot = mount.rotation()  # camera -> rover
        self.trans = mount.translation()
        w, h = model.width, model.height
        self.xn = ((np.arange(w) - model.cx) / model.fx)
        self.yn = ((np.arange(h) - model.cy) / model.fy)
        # Floor: rover-frame z of each ray (camera z = 1); it meets z = 0 at t = -height / dz.
        dz = self.rot[2, 0] * self.xn[None, :] + self.rot[2, 1] * self.yn[:, None] + self.rot[2, 2]
        with np.errstate(divide="ignore"):
            floor = np.where(dz < -1e-9, -self.trans[2] / dz, np.inf)
        self.floor = floor.astype(np.float32)  # true depth, inf where the floor is not seen
        self.noise = rng.standard_normal((bank_size, h, w), dtype=np.float32)
        self.drop = rng.random((bank_size, h, w), dtype=np.float32) < DROPOUT
        self.noisy_floor = np.stack([self._measure(self.floor, self.noise[k], self.drop[k])
                                     for k in range(bank_size)])

    @property
    def bank_size(self) -> int:
        return self.noise.shape[0]

    @staticmethod
    def _measure(depth: np.ndarray, noise: np.ndarray, drop: np.ndarray) -> np.ndarray:
        """True depths as the Kinect reports them: noise, dropouts, range limits."""
        with np.errstate(invalid="ignore"):
            out = depth + (NOISE_BASE + NOISE_QUAD * depth * depth) * noise
            # A surface out of range gives no measurement, whatever its noise would be (the floor
            # near the horizon is hundreds of metres away; its noise must not land it in range).
            bad = (drop | ~(depth >= KINECT_MIN_RANGE) | ~(depth <= KINECT_MAX_RANGE)
                   | ~(out >= KINECT_MIN_RANGE) | ~(out <= KINECT_MAX_RANGE))
        out = out.astype(np.float32, copy=False)
        out[bad] = np.nan
        return out

    def camera_pose(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """(rotation camera -> mission frame, camera position in the mission frame)."""
        wr = world_from_heading(pose.heading)
        return wr @ self.rot, np.array([pose.x, pose.y, 0.0]) + wr @ self.trans

    def render(self, pose: Pose, obstacles: Sequence[tuple[Obstacle, tuple[float, float]]],
               noise_index: int = 0, speckle: Speckle | None = None, noisy: bool = True) -> np.ndarray:
        """One depth frame (float32 m, NaN invalid) from the camera on a rover at ``pose``.

        ``obstacles`` pairs each obstacle with its centre at the frame's time. ``noisy`` False
        gives the true depths (range limits still applied), for tests.
        """
        k = noise_index % self.bank_size
        if noisy:
            out = self.noisy_floor[k].copy()
        else:
            out = self._exact(self.floor)
        r_wc, c = self.camera_pose(pose)
        zbuf = None
        for obstacle, center in obstacles:
            hit = self._cast(obstacle, center, r_wc, c)
            if hit is None:
                continue
            (v0, v1, u0, u1), t = hit
            if zbuf is None:
                zbuf = self.floor.copy()
            zb = zbuf[v0:v1, u0:u1]
            nearer = t < zb
            if not nearer.any():
                continue
            zb[nearer] = t[nearer]
            if noisy:
                meas = self._measure(t[nearer], self.noise[k, v0:v1, u0:u1][nearer],
                                     self.drop[k, v0:v1, u0:u1][nearer])
            else:
                meas = self._exact(t[nearer])
            out[v0:v1, u0:u1][nearer] = meas
        if speckle is not None:
            self._speckle(out, speckle)
        return out

    @staticmethod
    def _exact(depth: np.ndarray) -> np.ndarray:
        out = np.asarray(depth, dtype=np.float32).copy()
        out[~((out >= KINECT_MIN_RANGE) & (out <= KINECT_MAX_RANGE))] = np.nan
        return out

    # ------------------------------------------------------------------ obstacles
    def _cast(self, ob: Obstacle, center: tuple[float, float], r_wc: np.ndarray, c: np.ndarray):
        """((v0, v1, u0, u1), t) for the pixels the obstacle may cover; t = inf where missed."""
        if isinstance(ob, Box):
            b = world_from_heading(ob.yaw)
            hx, hy = ob.size[0] / 2.0, ob.size[1] / 2.0
        elif isinstance(ob, Cylinder):
            b = np.eye(3)
            hx = hy = ob.radius
        else:
            return None
        origin = np.array([center[0], center[1], 0.0])
        corners = np.array([[sx * hx, sy * hy, z] for z in (ob.base, ob.top)
                            for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        cam = (corners @ b.T + origin - c) @ r_wc  # rows: corner positions in the camera frame
        rect = self._rect(cam)
        if rect is None:
            return None
        v0, v1, u0, u1 = rect
        xs, ys = self.xn[u0:u1][None, :], self.yn[v0:v1][:, None]
        m = b.T @ r_wc  # camera -> obstacle frame
        o = b.T @ (c - origin)  # camera position in the obstacle frame
        d = [m[i, 0] * xs + m[i, 1] * ys + m[i, 2] for i in range(3)]
        if isinstance(ob, Box):
            t = _slab(o, d, (-hx, -hy, ob.base), (hx, hy, ob.top))
        else:
            t = _cylinder(o, d, ob.radius, ob.base, ob.top)
        return rect, t

    def _rect(self, cam: np.ndarray) -> tuple[int, int, int, int] | None:
        """Image rectangle covering the part of the prism in front of the camera."""
        z = cam[:, 2]
        if z.max() < _Z_NEAR:
            return None
        pts = [cam[z >= _Z_NEAR]]
        for i, j in _EDGES:
            if (z[i] >= _Z_NEAR) != (z[j] >= _Z_NEAR):
                f = (_Z_NEAR - z[i]) / (z[j] - z[i])
                pts.append((cam[i] + f * (cam[j] - cam[i]))[None, :])
        p = np.concatenate(pts)
        if p[:, 2].min() > KINECT_MAX_RANGE + 0.2:
            return None  # all of it beyond the range: nothing to see
        u = self.model.fx * p[:, 0] / p[:, 2] + self.model.cx
        v = self.model.fy * p[:, 1] / p[:, 2] + self.model.cy
        w, h = self.model.width, self.model.height
        u0, u1 = max(0, int(math.floor(u.min())) - 1), min(w, int(math.ceil(u.max())) + 2)
        v0, v1 = max(0, int(math.floor(v.min())) - 1), min(h, int(math.ceil(v.max())) + 2)
        if u0 >= u1 or v0 >= v1:
            return None
        return v0, v1, u0, u1

    # ------------------------------------------------------------------ false positives
    def _speckle(self, out: np.ndarray, s: Speckle) -> None:
        p = self.rot.T @ (np.array([s.offset, s.forward, s.up]) - self.trans)
        if p[2] <= KINECT_MIN_RANGE:
            return
        u = int(round(self.model.fx * p[0] / p[2] + self.model.cx))
        v = int(round(self.model.fy * p[1] / p[2] + self.model.cy))
        half = SPECKLE_SIZE // 2
        u0, u1 = max(0, u - half), min(self.model.width, u - half + SPECKLE_SIZE)
        v0, v1 = max(0, v - half), min(self.model.height, v - half + SPECKLE_SIZE)
        if u0 < u1 and v0 < v1:
            out[v0:v1, u0:u1] = np.float32(p[2])


def _slab(o: np.ndarray, d: list[np.ndarray], lo: tuple[float, ...], hi: tuple[float, ...]) -> np.ndarray:
    """Ray parameter of the entry into an axis-aligned box; inf where missed or behind."""
    near = far = None
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(3):
            inv = 1.0 / d[i]
            t1 = (lo[i] - o[i]) * inv
            t2 = (hi[i] - o[i]) * inv
            a, b = np.minimum(t1, t2), np.maximum(t1, t2)
            near = a if near is None else np.maximum(near, a)
            far = b if far is None else np.minimum(far, b)
        hit = (near <= far) & (near > 0)
    return np.where(hit, near, np.inf)


def _cylinder(o: np.ndarray, d: list[np.ndarray], r: float, base: float, top: float) -> np.ndarray:
    """Ray parameter of the first hit on an upright cylinder at the origin; inf where missed."""
    dx, dy, dz = d
    ox, oy, oz = o
    t = np.full(dx.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = dx * dx + dy * dy
        b = ox * dx + oy * dy
        cc = ox * ox + oy * oy - r * r
        disc = b * b - a * cc
        ts = (-b - np.sqrt(disc)) / a
        zs = oz + ts * dz
        side = (disc >= 0) & (a > 0) & (ts > 0) & (zs >= base) & (zs <= top)
        t = np.where(side, ts, t)
        cap_z = top if oz > top else (base if oz < base else None)
        if cap_z is not None:
            tc = (cap_z - oz) / dz
            xc, yc = ox + tc * dx, oy + tc * dy
            cap = (tc > 0) & (xc * xc + yc * yc <= r * r)
            t = np.where(cap & (tc < t), tc, t)
    return t
