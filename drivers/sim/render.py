"""Kinect v2 depth images of a simulated world, fast enough for 30 fps at many times real time.

Each pixel's ray is cast from the camera, mounted on the rover (``Mount``), against the floor
(z = 0) and the obstacles; the depth is the camera z of the nearest hit (not the ray length),
NaN where nothing is hit or outside the camera's range (``min_range`` - ``max_range`` of the
parameters: the Kinect v2's 0.5 - 4.5 m). Pixel rays use the OpenCV
convention of ``CameraModel`` (x = (u - cx) z / fx): a ray with camera z = 1 reaches its hit at
parameter t = depth.

Why it is fast:
    * On a flat floor the floor's depth image does not depend on the rover's pose: it is computed
      once per mount, and so is a bank of ``NOISE_BANK`` noisy copies of it (depth noise
      ``NOISE_BASE + NOISE_QUAD * z^2``, ``DROPOUT`` invalid pixels). A frame starts as a copy
      of one of them.
    * A box is drawn face by face: only the (at most three) faces turned to the camera, each
      clipped to the space in front of the camera, projected and filled by OpenCV at the pixel
      centres; along a pixel's ray 1 / depth of a plane is affine in the pixel's coordinates, so
      a face costs a few operations per pixel it covers. Cylinders are ray-cast (quadric and
      caps) inside the projected rectangle of their bounding prism. ``box_method="slab"``
      ray-casts boxes too (the reference the tests compare the faces with).
    * The noise and dropouts of the obstacles' pixels come from the same bank frame, applied
      only inside the rectangles the obstacles touched.

Kinect flying pixels (``flying_pixels``): a pixel next to a depth edge (its neighbour to the
left, right, above or below nearer by more than ``FLY_JUMP`` + ``FLY_JUMP_REL`` x depth) mixes
the two surfaces: with probability ``FLY_PROB`` its depth is ``near + f (far - near)`` with f
uniform in [0, 1) (the far side capped at ``max_range``, so an edge against nothing flies too).
The jump is larger than the floor's own step from row to row near the horizon (about
z^2 / (fy h), 0.2 m at 4.3 m), so only obstacles' edges fly. Only the obstacles' rectangles are
looked at; the uniform numbers come from a bank like the noise.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np
from aroa_bt.drivers.rover import Pose

from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR, CameraModel
from aroa_bt.perception.geometry import Mount

from .world import Box, Cylinder, Obstacle

NOISE_BASE = 0.0015  # m: depth noise sigma at 0 m ...
NOISE_QUAD = 0.0015  # m/m^2: ... growing with the square of the depth
DROPOUT = 0.005  # fraction of pixels without a depth in each frame
NOISE_BANK = 8  # precomputed noise / dropout frames, one picked per frame
SPECKLE_SIZE = 4  # px: side of a false-positive cluster
FLY_PROB = 0.5  # of the pixels along a depth edge
FLY_JUMP, FLY_JUMP_REL = 0.05, 0.06  # m, 1: a depth edge is a jump larger than this
_Z_NEAR = 0.002  # m: obstacles are clipped to camera z >= this before projecting (the projected
# coordinates stay well inside what OpenCV fills with 4 fractional bits)


@dataclass(frozen=True)
class Speckle:
    """A false-positive cluster at a point of the rover frame (offset right, forward, up), m."""

    offset: float
    forward: float
    up: float


def world_from_heading(heading_deg: float) -> np.ndarray:
    """Rotation taking rover-frame vectors (x right, y forward, z up) of a rover with this
    heading to the mission frame (``aroa_bt.core.frames.rover_to_mission``)."""
    h = math.radians(heading_deg)
    c, s = math.cos(h), math.sin(h)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


#: Faces of a box's corners (0-3 bottom ring, 4-7 top ring): corner indices, axis of the outward
#: normal and its sign.
_FACES = (((0, 1, 2, 3), 2, -1), ((4, 5, 6, 7), 2, 1), ((0, 1, 5, 4), 1, -1), ((1, 2, 6, 5), 0, 1),
          ((2, 3, 7, 6), 1, 1), ((3, 0, 4, 7), 0, -1))
_SHIFT = 4  # fractional bits of the polygon vertices handed to OpenCV
_SUB = 1 << _SHIFT
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
#: The x and y signs of a prism's corners, in ``_corners``' order.
_PRISM_SIGNS = np.array([(-1, -1), (1, -1), (1, 1), (-1, 1)] * 2, dtype=float)
_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7))


_CULL_FROM = 4  # obstacles in a world from which they are culled all at once first


def _half_sizes(ob: Obstacle) -> tuple[float, float]:
    """Half sizes of a box's, or a cylinder's bounding, prism along its own x and y, m."""
    if isinstance(ob, Box):
        return ob.size[0] / 2.0, ob.size[1] / 2.0
    if isinstance(ob, Cylinder):
        return ob.radius, ob.radius
    raise TypeError(f"cannot render {type(ob).__name__}")


def _sphere_radius(ob: Obstacle) -> float:
    """Radius of the sphere about the centre of an obstacle's prism that holds its corners, m."""
    hx, hy = _half_sizes(ob)
    return math.sqrt(hx * hx + hy * hy + ob.height * ob.height / 4.0)


class _ZBuffer:
    """True depth of the nearest surface so far: the floor's until an obstacle is drawn. Only the
    rectangle the obstacles drew in is held (grown to take in each new one), so a frame with
    nothing in view costs nothing and a small obstacle far away costs no full-frame copy."""

    def __init__(self, floor: np.ndarray) -> None:
        self._floor, self._buf = floor, None
        self._at = (0, 0, 0, 0)  # (v0, v1, u0, u1) of the frame that ``_buf`` holds

    def view(self, v0: int, v1: int, u0: int, u1: int) -> np.ndarray:
        a0, a1, b0, b1 = self._at
        if self._buf is None or v0 < a0 or v1 > a1 or u0 < b0 or u1 > b1:
            if self._buf is not None:
                v0n, v1n, u0n, u1n = min(v0, a0), max(v1, a1), min(u0, b0), max(u1, b1)
            else:
                v0n, v1n, u0n, u1n = v0, v1, u0, u1
            buf = self._floor[v0n:v1n, u0n:u1n].copy()
            if self._buf is not None:
                buf[a0 - v0n:a1 - v0n, b0 - u0n:b1 - u0n] = self._buf
            self._buf, self._at = buf, (v0n, v1n, u0n, u1n)
            a0, b0 = v0n, u0n
        return self._buf[v0 - a0:v1 - a0, u0 - b0:u1 - b0]


#: Noise banks already drawn, by all they are drawn from: the camera, the mount, the settings and
#: the random generator's state before the draw. A simulation built again with the same seed (the
#: tests and the benches build hundreds, a bank costs some 50 ms) takes the same read-only bank and
#: leaves its generator where drawing it would have. The last ``BANKS_KEPT`` are kept (16-23 MB each).
_BANKS: OrderedDict[tuple, tuple] = OrderedDict()
_BANKS_LOCK = threading.Lock()
BANKS_KEPT = 4


def _bank_key(rng: np.random.Generator, *settings) -> tuple | None:
    """The key of the bank drawn from ``rng`` now with these settings; None for a generator whose
    state is not plain numbers (not looked up, drawn each time)."""
    state = rng.bit_generator.state
    if state.get("bit_generator") not in ("PCG64", "PCG64DXSM"):
        return None
    inner = state["state"]
    return (*settings, state["bit_generator"], inner["state"], inner["inc"], state["has_uint32"],
            state["uinteger"])


class DepthRenderer:
    """Renders depth frames for one camera model and mount."""

    def __init__(self, mount: Mount, rng: np.random.Generator, model: CameraModel = KINECT2_IR,
                 bank_size: int = NOISE_BANK, box_method: str = "faces", min_range: float | None = None,
                 max_range: float | None = None, depth_noise: float = 1.0, flying_pixels: bool = False) -> None:
        """``min_range`` / ``max_range`` default to the parameters' (m); ``depth_noise`` scales the
        noise; ``flying_pixels`` adds the Kinect's mixed pixels at depth edges."""
        if box_method not in ("faces", "slab"):
            raise ValueError(f"box_method: expected faces or slab, got {box_method!r}")
        # Rays, face fills and projections here are all pinhole: a distorted model would render
        # images that the Detector (which undistorts with pixel_rays) reads differently.
        if any(model.dist):
            raise ValueError(f"the simulated camera renders undistorted images only; got a model with "
                             f"distortion {model.dist} (use model.without_distortion())")
        #: ``faces`` rasterizes a box's visible faces; ``slab`` ray-casts it (the reference).
        self.box_method = box_method
        self.model = model
        self.mount = mount
        defaults = Params() if min_range is None or max_range is None else None
        self.min_range = float(defaults.min_range if min_range is None else min_range)
        self.max_range = float(defaults.max_range if max_range is None else max_range)
        self.noise_base, self.noise_quad = NOISE_BASE * depth_noise, NOISE_QUAD * depth_noise
        self.flying_pixels = flying_pixels
        self.rot = mount.rotation()  # camera -> rover
        self.trans = mount.translation()
        w, h = model.width, model.height
        self.xn = ((np.arange(w) - model.cx) / model.fx)
        self.yn = ((np.arange(h) - model.cy) / model.fy)
        self.xn32, self.yn32 = self.xn.astype(np.float32), self.yn.astype(np.float32)
        # The image's sides as planes through the camera (camera frame), normals inward: a point
        # with a negative product with one lies beyond that side (u < -1, u > width, v < -1,
        # v > height), and an obstacle whose corners all do is out of view.
        self._sides = np.array([[model.fx, 0.0, model.cx + 1], [-model.fx, 0.0, model.width - model.cx],
                                [0.0, model.fy, model.cy + 1], [0.0, -model.fy, model.height - model.cy]])
        self._side_norms = np.linalg.norm(self._sides, axis=1)
        # Floor: rover-frame z of each ray (camera z = 1); it meets z = 0 at t = -height / dz.
        dz = self.rot[2, 0] * self.xn[None, :] + self.rot[2, 1] * self.yn[:, None] + self.rot[2, 2]
        with np.errstate(divide="ignore"):
            floor = np.where(dz < -1e-9, -self.trans[2] / dz, np.inf)
        self.floor = floor.astype(np.float32)  # true depth, inf where the floor is not seen
        key = _bank_key(rng, model, mount, bank_size, self.min_range, self.max_range, self.noise_base,
                        self.noise_quad, flying_pixels)
        with _BANKS_LOCK:
            kept = _BANKS.get(key) if key is not None else None
            if kept is not None:
                _BANKS.move_to_end(key)
        if kept is not None:
            self.noise, self.drop, self.mix, self.noisy_floor, after = kept
            rng.bit_generator.state = after  # where drawing the bank would have left it
        else:
            self._draw_bank(rng, key, bank_size, flying_pixels)

    def _draw_bank(self, rng: np.random.Generator, key: tuple | None, bank_size: int, flying_pixels: bool) -> None:
        """The noise bank drawn from ``rng``, kept under ``key`` (None: not kept)."""
        h, w = self.floor.shape
        self.noise = rng.standard_normal((bank_size, h, w), dtype=np.float32)
        self.drop = rng.random((bank_size, h, w), dtype=np.float32) < DROPOUT
        self.mix = rng.random((bank_size, h, w), dtype=np.float32) if flying_pixels else None
        self.noisy_floor = np.stack([self._measure(self.floor, self.noise[k], self.drop[k])
                                     for k in range(bank_size)])
        # Read-only: a frame with nothing drawn on the floor is handed out as the bank frame itself,
        # and a bank may be shared by renderers built from the same generator state (_BANKS).
        for a in (self.noise, self.drop, self.noisy_floor, *(() if self.mix is None else (self.mix,))):
            a.flags.writeable = False
        if key is not None:
            with _BANKS_LOCK:
                _BANKS[key] = (self.noise, self.drop, self.mix, self.noisy_floor, rng.bit_generator.state)
                while len(_BANKS) > BANKS_KEPT:
                    _BANKS.popitem(last=False)

    @property
    def bank_size(self) -> int:
        return self.noise.shape[0]

    def _measure(self, depth: np.ndarray, noise: np.ndarray, drop: np.ndarray) -> np.ndarray:
        """True depths as the Kinect reports them: noise, dropouts, range limits."""
        lo, hi = self.min_range, self.max_range
        with np.errstate(invalid="ignore", over="ignore"):
            out = np.multiply(depth, depth, dtype=np.float32)
            out *= self.noise_quad
            out += self.noise_base
            out *= noise
            out += depth
            # A surface out of range gives no measurement, whatever its noise would be (the floor
            # near the horizon is hundreds of metres away; its noise must not land it in range).
            bad = depth < lo
            bad |= ~(depth <= hi)  # inf as well
            bad |= out < lo
            bad |= out > hi
            bad |= drop
        np.copyto(out, np.float32(np.nan), where=bad)
        return out

    def camera_pose(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """(rotation camera -> mission frame, camera position in the mission frame)."""
        wr = world_from_heading(pose.heading)
        return wr @ self.rot, np.array([pose.x, pose.y, 0.0]) + wr @ self.trans

    def render(self, pose: Pose, obstacles: Sequence[tuple[Obstacle, tuple[float, float]]],
               noise_index: int = 0, speckle: Speckle | None = None, noisy: bool = True) -> np.ndarray:
        """One depth frame (float32 m, NaN invalid) from the camera on a rover at ``pose``.

        ``obstacles`` pairs each obstacle with its centre at the frame's time. ``noisy`` False
        gives the true depths (range limits still applied), for tests. A noisy frame is
        read-only: one with nothing drawn on the floor is a frame of the bank itself.
        """
        k = noise_index % self.bank_size
        r_wc, c = self.camera_pose(pose)
        zbuf = _ZBuffer(self.floor)
        touched = []  # rectangles where obstacles may have come nearer than the floor
        seen = self._maybe_in_view(obstacles, r_wc, c)
        cylinders = [i for i, (ob, _) in enumerate(seen) if isinstance(ob, Cylinder)]
        cylinder_rects = dict(zip(cylinders, self._cylinder_rects([seen[i] for i in cylinders], r_wc, c)))
        r32 = r_wc.astype(np.float32) if cylinders else None  # camera -> every cylinder's frame
        for i, (obstacle, center) in enumerate(seen):
            if i in cylinder_rects:
                rect = cylinder_rects[i]
                if rect is not None:
                    self._cast_cylinder(obstacle, center, rect, r32, c, zbuf)
                    touched.append(rect)
            elif self.box_method == "faces":
                touched += self._box_faces(obstacle, center, r_wc, c, zbuf)
            else:
                rect = self._slab_cast(obstacle, center, r_wc, c, zbuf)
                if rect is not None:
                    touched.append(rect)
        if not noisy:
            out = self._exact(self.floor)
        elif touched or speckle is not None:
            out = self.noisy_floor[k].copy()
        else:
            return self.noisy_floor[k]
        for v0, v1, u0, u1 in _merge(touched):
            zb = zbuf.view(v0, v1, u0, u1)
            if noisy and self.mix is not None:
                self._fly(zb, self.mix[k, v0:v1, u0:u1])
            hit = zb < self.floor[v0:v1, u0:u1]
            if noisy:
                meas = self._measure(zb, self.noise[k, v0:v1, u0:u1], self.drop[k, v0:v1, u0:u1])
            else:
                meas = self._exact(zb)
            np.copyto(out[v0:v1, u0:u1], meas, where=hit)
        if speckle is not None:
            self._speckle(out, speckle)
        if noisy:
            out.flags.writeable = False
        return out

    def _exact(self, depth: np.ndarray) -> np.ndarray:
        out = np.asarray(depth, dtype=np.float32).copy()
        out[~((out >= self.min_range) & (out <= self.max_range))] = np.nan
        return out

    def _fly(self, zb: np.ndarray, mix: np.ndarray) -> None:
        """Flying pixels into the true depths ``zb`` (in place): each pixel with a neighbour
        nearer by more than the edge jump takes, with probability ``FLY_PROB``, a depth between
        the nearest neighbour's and its own."""
        d = np.minimum(zb, np.float32(self.max_range))
        near = cv2.erode(d, _CROSS)  # the nearest of the pixel and its 4 neighbours
        jump = d - near
        thr = near * np.float32(FLY_JUMP_REL)
        thr += np.float32(FLY_JUMP)
        sel = jump > thr
        sel &= mix < np.float32(FLY_PROB)
        if not sel.any():
            return
        f = mix[sel] * np.float32(1.0 / FLY_PROB)
        n = near[sel]
        zb[sel] = n + f * jump[sel]

    # ------------------------------------------------------------------ obstacles
    @staticmethod
    def _frame_of(ob: Obstacle, center: tuple[float, float]):
        """(rotation obstacle -> mission frame, origin, half sizes) of a box or a cylinder's prism."""
        hx, hy = _half_sizes(ob)
        b = world_from_heading(ob.yaw) if isinstance(ob, Box) else np.eye(3)
        return b, np.array([center[0], center[1], 0.0]), hx, hy

    @staticmethod
    def _corners(ob: Obstacle, hx: float, hy: float) -> np.ndarray:
        return np.array([[sx * hx, sy * hy, z] for z in (ob.base, ob.top)
                         for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])

    def _box_faces(self, ob: Box, center: tuple[float, float], r_wc: np.ndarray, c: np.ndarray,
                   zbuf: _ZBuffer) -> list[tuple[int, int, int, int]]:
        """Draws a box into ``zbuf`` from the planes of its faces turned to the camera; returns the
        rectangles touched.

        Along a pixel's ray (camera z = 1) the 1 / depth of a plane is affine in the pixel's
        normalized coordinates. A ray inside the box's silhouette enters the (convex) box where
        it has crossed every visible face's plane: its depth is the largest of their depths, i.e.
        1 / the smallest of their 1 / depths. So a box costs one OpenCV fill of its silhouette
        (the hull of its visible faces) and a few operations per covered pixel, with no seams
        between faces.
        """
        b, origin, hx, hy = self._frame_of(ob, center)
        cam = (self._corners(ob, hx, hy) @ b.T + origin - c) @ r_wc  # corners in the camera frame
        if not self._in_view(cam):
            return []
        o = b.T @ (c - origin)  # the camera in the box's frame
        lo, hi = (-hx, -hy, ob.base), (hx, hy, ob.top)
        local_to_cam = (b.T @ r_wc).T
        planes, points = [], []
        for idx, axis, sign in _FACES:
            if (sign > 0 and o[axis] <= hi[axis]) or (sign < 0 and o[axis] >= lo[axis]):
                continue  # the camera is behind this face's plane: the face looks away
            poly = _clip_near(cam[list(idx)])
            if poly is None:
                continue
            n = local_to_cam[:, axis] * sign  # the face's outward normal in the camera frame
            dplane = float(n @ poly[0])  # < 0: the camera is outside
            if dplane > -1e-9:
                continue  # seen edge-on
            planes.append(n / dplane)
            points.append(poly)
        if not planes:
            return []  # the camera is inside the box
        pts3 = np.concatenate(points)
        if pts3[:, 2].min() > self.max_range + 0.2:
            return []
        u = self.model.fx * pts3[:, 0] / pts3[:, 2] + self.model.cx
        v = self.model.fy * pts3[:, 1] / pts3[:, 2] + self.model.cy
        rect = self._bounds(u, v, margin=1)
        if rect is None:
            return []
        v0, v1, u0, u1 = rect
        # Each face clipped to the rectangle first: OpenCV's fixed-point fill overflows on the
        # huge coordinates of a face that reaches nearly to the camera's plane. The clipped faces
        # tile the clipped silhouette, so their hull is it.
        clipped, start = [], 0
        for poly in points:
            k = len(poly)
            part = _clip_box(np.stack([u[start:start + k] - u0, v[start:start + k] - v0], axis=1),
                             u1 - u0, v1 - v0)
            start += k
            if part is not None:
                clipped.append(part)
        if not clipped:
            return []
        hull = cv2.convexHull(np.concatenate(clipped).astype(np.float32)).reshape(-1, 2).astype(np.float64)
        mask = np.zeros((v1 - v0, u1 - u0), np.uint8)
        cv2.fillConvexPoly(mask, np.round(_pixel_centres_polygon(hull) * _SUB).astype(np.int32), 1,
                           lineType=cv2.LINE_8, shift=_SHIFT)
        xs, ys = self.xn32[u0:u1], self.yn32[v0:v1]
        inv = None
        for a in planes:
            a = a.astype(np.float32)
            this = np.add.outer(a[1] * ys + a[2], a[0] * xs)
            inv = this if inv is None else np.minimum(inv, this, out=inv)
        sel = mask.view(bool)
        sel &= inv > 0
        with np.errstate(divide="ignore"):
            depth = np.reciprocal(inv, out=inv)
        zb = zbuf.view(v0, v1, u0, u1)
        np.minimum(zb, depth, out=zb, where=sel)
        return [rect]

    def _slab_cast(self, ob: Box, center: tuple[float, float], r_wc: np.ndarray, c: np.ndarray,
                   zbuf: _ZBuffer) -> tuple[int, int, int, int] | None:
        """Ray-casts the pixels the box may cover into ``zbuf`` by the slab test, in double
        precision (the reference ``_box_faces`` is checked against); returns the rectangle touched."""
        b, origin, hx, hy = self._frame_of(ob, center)
        cam = (self._corners(ob, hx, hy) @ b.T + origin - c) @ r_wc
        if not self._in_view(cam):
            return None
        rect = self._rect(cam)
        if rect is None:
            return None
        v0, v1, u0, u1 = rect
        xs, ys = self.xn[u0:u1][None, :], self.yn[v0:v1][:, None]
        m = b.T @ r_wc  # camera -> box frame
        o = b.T @ (c - origin)  # camera position in the box frame
        d = [m[i, 0] * xs + m[i, 1] * ys + m[i, 2] for i in range(3)]
        zb = zbuf.view(v0, v1, u0, u1)
        np.minimum(zb, _slab(o, d, (-hx, -hy, ob.base), (hx, hy, ob.top)), out=zb, casting="unsafe")
        return rect

    def _cylinder_rects(self, cylinders: Sequence[tuple[Cylinder, tuple[float, float]]], r_wc: np.ndarray,
                        c: np.ndarray) -> list[tuple[int, int, int, int] | None]:
        """The image rectangle of each cylinder's bounding prism (None: out of view), as
        ``_in_view`` and ``_rect`` give it, for all of them at once: among poles a frame holds a
        dozen, and the Python work per corner cost more than casting their pixels. A prism with a
        corner behind the near plane is clipped by ``_rect``, one by one."""
        if not cylinders:
            return []
        geo = np.array([(x, y, ob.radius, ob.base, ob.top) for ob, (x, y) in cylinders])
        corners = np.empty((len(cylinders), 8, 3))
        corners[:, :, 0] = _PRISM_SIGNS[:, 0] * geo[:, 2:3] + geo[:, 0:1]
        corners[:, :, 1] = _PRISM_SIGNS[:, 1] * geo[:, 2:3] + geo[:, 1:2]
        corners[:, :4, 2], corners[:, 4:, 2] = geo[:, 3:4], geo[:, 4:5]
        cam = (corners - c) @ r_wc
        z = cam[:, :, 2]
        seen = ~((z.max(axis=1) < _Z_NEAR) | (z.min(axis=1) > self.max_range + 0.2))
        seen &= ~(cam @ self._sides.T < 0).all(axis=1).any(axis=1)
        ahead = seen & (z.min(axis=1) >= _Z_NEAR)  # all in front: no clipping at the near plane
        m = self.model
        with np.errstate(divide="ignore", invalid="ignore"):
            u = m.fx * cam[:, :, 0] / z + m.cx
            v = m.fy * cam[:, :, 1] / z + m.cy
        w, h = m.width, m.height
        u0 = np.maximum(0, np.floor(u.min(axis=1)).astype(np.int64) - 1)
        u1 = np.minimum(w, np.ceil(u.max(axis=1)).astype(np.int64) + 2)
        v0 = np.maximum(0, np.floor(v.min(axis=1)).astype(np.int64) - 1)
        v1 = np.minimum(h, np.ceil(v.max(axis=1)).astype(np.int64) + 2)
        out: list[tuple[int, int, int, int] | None] = []
        for k in range(len(cylinders)):
            if not seen[k]:
                out.append(None)
            elif ahead[k]:
                out.append((int(v0[k]), int(v1[k]), int(u0[k]), int(u1[k]))
                           if u0[k] < u1[k] and v0[k] < v1[k] else None)
            else:
                out.append(self._rect(cam[k]))
        return out

    def _cast_cylinder(self, ob: Cylinder, center: tuple[float, float], rect: tuple[int, int, int, int],
                       m: np.ndarray, c: np.ndarray, zbuf: _ZBuffer) -> None:
        """Ray-casts a cylinder's pixels in ``rect`` into ``zbuf``, in single precision (ample at
        the Kinect's resolution, and twice as fast). A cylinder's frame is the mission frame moved
        to its centre, so ``m`` (float32) is the camera-to-mission rotation."""
        v0, v1, u0, u1 = rect
        xs, ys = self.xn32[u0:u1][None, :], self.yn32[v0:v1][:, None]
        o = (c - np.array([center[0], center[1], 0.0])).astype(np.float32)  # the camera there
        d = [m[i, 0] * xs + m[i, 1] * ys + m[i, 2] for i in range(3)]
        zb = zbuf.view(v0, v1, u0, u1)
        np.minimum(zb, _cylinder(o, d, ob.radius, ob.base, ob.top), out=zb)

    def _maybe_in_view(self, obstacles: Sequence[tuple[Obstacle, tuple[float, float]]], r_wc: np.ndarray,
                       c: np.ndarray) -> Sequence[tuple[Obstacle, tuple[float, float]]]:
        """The obstacles whose bounding spheres reach into the viewing frustum, tested all at once.

        The same planes as ``_in_view`` with the sphere about the prism's centre standing in for
        its corners, so it drops only obstacles ``_in_view`` would drop too (the image is the
        same); among many poles it spares the Python work of looking at each one's corners."""
        if len(obstacles) < _CULL_FROM:
            return obstacles
        n = len(obstacles)
        spheres = np.empty((n, 4))
        for i, (ob, (x, y)) in enumerate(obstacles):
            spheres[i] = x, y, ob.base + ob.height / 2.0, _sphere_radius(ob)
        p = (spheres[:, :3] - c) @ r_wc  # the centres in the camera frame
        r = spheres[:, 3] * (1.0 + 1e-9) + 1e-9
        z = p[:, 2]
        out = (z + r < _Z_NEAR) | (z - r > self.max_range + 0.2)
        out |= (p @ self._sides.T + r[:, None] * self._side_norms < 0).any(axis=1)
        return [obstacles[i] for i in np.flatnonzero(~out)]

    def _in_view(self, cam: np.ndarray) -> bool:
        """False when all the corners (camera frame) lie beyond one side of the viewing frustum,
        or all too near or too far: then nothing of the obstacle can be seen."""
        z = cam[:, 2]
        if z.max() < _Z_NEAR or z.min() > self.max_range + 0.2:
            return False
        return not (cam @ self._sides.T < 0).all(axis=0).any()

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
        if p[:, 2].min() > self.max_range + 0.2:
            return None  # all of it beyond the range: nothing to see
        u = self.model.fx * p[:, 0] / p[:, 2] + self.model.cx
        v = self.model.fy * p[:, 1] / p[:, 2] + self.model.cy
        return self._bounds(u, v, margin=1)

    def _bounds(self, u: np.ndarray, v: np.ndarray, margin: int) -> tuple[int, int, int, int] | None:
        """(v0, v1, u0, u1) of the pixels around projected points, clipped to the image."""
        w, h = self.model.width, self.model.height
        u0, u1 = max(0, int(math.floor(u.min())) - margin), min(w, int(math.ceil(u.max())) + margin + 1)
        v0, v1 = max(0, int(math.floor(v.min())) - margin), min(h, int(math.ceil(v.max())) + margin + 1)
        if u0 >= u1 or v0 >= v1:
            return None
        return v0, v1, u0, u1

    # ------------------------------------------------------------------ false positives
    def _speckle(self, out: np.ndarray, s: Speckle) -> None:
        p = self.rot.T @ (np.array([s.offset, s.forward, s.up]) - self.trans)
        if p[2] <= self.min_range:
            return
        u = int(round(self.model.fx * p[0] / p[2] + self.model.cx))
        v = int(round(self.model.fy * p[1] / p[2] + self.model.cy))
        half = SPECKLE_SIZE // 2
        u0, u1 = max(0, u - half), min(self.model.width, u - half + SPECKLE_SIZE)
        v0, v1 = max(0, v - half), min(self.model.height, v - half + SPECKLE_SIZE)
        if u0 < u1 and v0 < v1:
            out[v0:v1, u0:u1] = np.float32(p[2])


def _merge(rects: list[tuple[int, int, int, int]]) -> list[tuple[int, int, int, int]]:
    """Rectangles (v0, v1, u0, u1) covering ``rects``: overlapping ones become their union when
    that is not much larger than the two, so no pixel is measured twice over and far apart
    obstacles do not drag in the floor between them."""
    out = list(rects)
    merged = True
    while merged and len(out) > 1:
        merged = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                a, b = out[i], out[j]
                u = (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))
                area = lambda r: (r[1] - r[0]) * (r[3] - r[2])  # noqa: E731
                overlap = (min(a[1], b[1]) > max(a[0], b[0])) and (min(a[3], b[3]) > max(a[2], b[2]))
                if overlap and area(u) <= 1.25 * (area(a) + area(b)):
                    out[i] = u
                    del out[j]
                    merged = True
                    break
            if merged:
                break
    return out


def _pixel_centres_polygon(pts: np.ndarray) -> np.ndarray:
    """A convex image polygon shrunk so that OpenCV's fill, which takes every pixel from round(left)
    to round(right), takes about the pixels whose centres lie inside the original.

    Each edge moves inwards by half a pixel times the larger component of its normal: the
    rounding OpenCV adds to each scanline's ends (rows, for the flat edges). A polygon thinner
    than that keeps its shape (a one-pixel sliver).
    Plain Python: the polygons have at most five corners.
    """
    p: list[tuple[float, float]] = []
    for x, y in pts.tolist():
        if not p or abs(x - p[-1][0]) > 1e-6 or abs(y - p[-1][1]) > 1e-6:
            p.append((x, y))
    if len(p) > 1 and abs(p[0][0] - p[-1][0]) <= 1e-6 and abs(p[0][1] - p[-1][1]) <= 1e-6:
        p.pop()
    n = len(p)
    if n < 3:
        return pts
    area2 = sum(p[i][0] * p[(i + 1) % n][1] - p[(i + 1) % n][0] * p[i][1] for i in range(n))
    if abs(area2) < 1e-9:
        return pts
    sign = 1.0 if area2 > 0 else -1.0
    lines = []  # inward unit normal and offset of each edge, moved in by half a pixel
    for i in range(n):
        (x0, y0), (x1, y1) = p[i], p[(i + 1) % n]
        nx, ny = -(y1 - y0) * sign, (x1 - x0) * sign
        length = math.hypot(nx, ny)
        nx, ny = nx / length, ny / length
        lines.append((nx, ny, nx * x0 + ny * y0 + 0.5 * max(abs(nx), abs(ny))))
    q = []
    for i in range(n):
        ax, ay, ca = lines[i - 1]
        bx, by, cb = lines[i]
        det = ax * by - ay * bx
        if abs(det) < 1e-9:
            continue  # two edges in line: the vertex between them adds nothing
        q.append(((ca * by - cb * ay) / det, (ax * cb - bx * ca) / det))
    m = len(q)
    if m < 3:
        return pts
    area_q = sum(q[i][0] * q[(i + 1) % m][1] - q[(i + 1) % m][0] * q[i][1] for i in range(m))
    if area_q * area2 <= 0 or abs(area_q) > abs(area2):
        return pts  # too thin to shrink: it collapsed or turned inside out
    return np.array(q)


def _clip_box(pts: np.ndarray, width: int, height: int, margin: float = 2.0) -> np.ndarray | None:
    """A convex image polygon clipped to [-margin, width + margin] x [-margin, height + margin]
    (Sutherland-Hodgman); the pixels inside the box are the same as before."""
    poly = [tuple(p) for p in pts.tolist()]
    for axis, limit, keep_below in ((0, -margin, False), (0, width + margin, True),
                                    (1, -margin, False), (1, height + margin, True)):
        if not poly:
            return None
        out = []
        n = len(poly)
        for i in range(n):
            p, q = poly[i], poly[(i + 1) % n]
            p_in = p[axis] <= limit if keep_below else p[axis] >= limit
            q_in = q[axis] <= limit if keep_below else q[axis] >= limit
            if p_in:
                out.append(p)
            if p_in != q_in:
                f = (limit - p[axis]) / (q[axis] - p[axis])
                out.append((p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])))
        poly = out
    if len(poly) < 3:
        return None
    return np.array(poly)


def _clip_near(poly: np.ndarray) -> np.ndarray | None:
    """The part of a convex polygon (rows: camera-frame points) with z >= the near plane."""
    inside = poly[:, 2] >= _Z_NEAR
    if inside.all():
        return poly
    if not inside.any():
        return None
    out = []
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        if inside[i]:
            out.append(p)
        if inside[i] != inside[(i + 1) % n]:
            f = (_Z_NEAR - p[2]) / (q[2] - p[2])
            out.append(p + f * (q - p))
    return np.array(out)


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
    """Ray parameter of the first hit on an upright cylinder at the origin; inf where missed (in
    the rays' precision)."""
    dx, dy, dz = d
    ox, oy, oz = o
    with np.errstate(divide="ignore", invalid="ignore"):
        a = dx * dx
        a += dy * dy
        b = ox * dx
        b += oy * dy
        cc = ox * ox + oy * oy - r * r
        disc = b * b
        disc -= a * cc
        # NaN where the ray misses (disc < 0) or runs upright (a = 0): every test below is false there.
        ts = np.sqrt(disc, out=disc)
        ts += b
        np.negative(ts, out=ts)
        ts /= a
        zs = dz * ts
        zs += oz
        side = ts > 0
        side &= zs >= base
        side &= zs <= top
        t = np.where(side, ts, dx.dtype.type(np.inf))
        cap_z = top if oz > top else (base if oz < base else None)
        if cap_z is not None:
            tc = (cap_z - oz) / dz
            xc, yc = ox + tc * dx, oy + tc * dy
            cap = (tc > 0) & (xc * xc + yc * yc <= r * r)
            t = np.where(cap & (tc < t), tc, t)
    return t
