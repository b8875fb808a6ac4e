"""Obstacle detection straight from the depth image (SPEC 6), at the camera's frame rate.

Along the fixed viewing ray of a pixel the camera point is ``z * (xn, yn, 1)``, so in the rover
frame every coordinate is ``t + z * (R @ ray)``: linear in the depth ``z``. Each envelope limit
(lateral half width, floor clearance, top, camera range) is therefore a bound on ``z`` alone, and
the whole envelope test of a pixel becomes ``z_lo <= z <= z_hi`` with bounds computed once per
camera, mount and envelope. The same holds for the depth correction (an additive per-pixel map),
which is folded into the bounds and the per-pixel factors, so a corrected frame costs nothing
more than a raw one.

Per frame the detector only: copies the envelope's bounding rectangle, compares its pixels with their
two bounds (NaN compares false: invalid pixels drop out for free), counts valid pixels inside the
envelope, and for the hits computes the column index and the forward distance (one multiply-add
each) and keeps the minimum per column.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import CameraModel
from aroa_bt.perception.geometry import Envelope, Mount
from aroa_bt.perception.scan import ObstacleScan, WideScan
from aroa_bt.perception.wide_scan import WideScanner

if TYPE_CHECKING:
    from aroa_bt.perception.depth_correction import DepthCorrection

#: Depths at or below this are "no measurement" (Kinect and PCL write 0 for invalid).
MIN_VALID_DEPTH = 1e-3
#: The defaults of the constructor are the parameter schema's.
_DEFAULT = Params()


def pixel_rays(camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """Normalised ray of every pixel, (xn, yn) with the ray ``(xn, yn, 1)``, each HxW float64.

    With distortion coefficients the rays are undistorted once here (cv2.undistortPoints), so a
    frame never needs remapping.
    """
    h, w = camera.height, camera.width
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    if camera.dist and any(camera.dist):
        k = camera.matrix()
        pts = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
        # Iterate more than the default 5 times: the Kinect v2's k3 is large at the corners.
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
        dist = np.asarray(camera.dist, dtype=np.float64)
        if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4
            und = cv2.undistortPointsIter(pts, k, dist, None, None, crit)
        else:  # OpenCV 5 folded the criteria into undistortPoints
            und = cv2.undistortPoints(pts, k, dist, None, None, None, crit)
        und = und.reshape(h, w, 2)
        return und[..., 0].copy(), und[..., 1].copy()
    return (u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy


def _linear_bounds(a: np.ndarray, low: float, high: float,
                   z_lo: np.ndarray, z_hi: np.ndarray) -> None:
    """Narrow [z_lo, z_hi] (in place) to the z > 0 where ``low <= z * a <= high``."""
    # A ray almost parallel to a limit overflows to an infinite bound: what is meant.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        pos, neg = a > 0, a < 0
        np.maximum(z_lo, np.where(pos, low / a, np.where(neg, high / a, -np.inf)), out=z_lo)
        np.minimum(z_hi, np.where(pos, high / a, np.where(neg, low / a, np.inf)), out=z_hi)
        # A ray parallel to the limit: inside everywhere or nowhere.
        zero = ~(pos | neg)
        if not (low <= 0.0 <= high):
            z_hi[zero] = -np.inf


class Detector:
    """Depth image (HxW float32 metres, NaN or 0 invalid) -> ObstacleScan."""

    def __init__(self, camera: CameraModel, mount: Mount, envelope: Envelope,
                 min_valid_fraction: float = _DEFAULT.min_valid_fraction,
                 correction: "DepthCorrection | None" = None,
                 wide_bin: float | None = _DEFAULT.wide_scan_bin,
                 wide_surface: tuple[float, float] = (_DEFAULT.wide_scan_surface,
                                                      _DEFAULT.wide_scan_surface_growth)) -> None:
        """``wide_bin``: bearing bin of the wide scan, deg; None computes none. ``wide_surface``:
        its surface window (m, m/m^2: ``WideScanner``)."""
        self.camera, self.mount, self.envelope = camera, mount, envelope
        self.min_valid_fraction = float(min_valid_fraction)
        self.correction = correction
        self.column_offsets = envelope.column_offsets()
        self.n_columns = len(self.column_offsets)
        h, w = camera.height, camera.width

        xn, yn = pixel_rays(camera)
        rot, t = mount.rotation(), mount.translation()
        # Rover-frame direction of each ray per metre of camera depth.
        ax = rot[0, 0] * xn + rot[0, 1] * yn + rot[0, 2]
        ay = rot[1, 0] * xn + rot[1, 1] * yn + rot[1, 2]
        az = rot[2, 0] * xn + rot[2, 1] * yn + rot[2, 2]

        # Bounds on the (corrected) camera depth z.
        z_lo = np.full((h, w), max(envelope.min_range, MIN_VALID_DEPTH))
        z_hi = np.full((h, w), float(envelope.max_range))
        hw = envelope.half_width
        _linear_bounds(ax, -hw - t[0], hw - t[0], z_lo, z_hi)
        _linear_bounds(az, envelope.floor_clearance - t[2], envelope.top - t[2], z_lo, z_hi)
        mask = z_lo <= z_hi

        # The correction adds corr to the raw depth: a raw z passes when z + corr is in bounds.
        corr = correction.pixel_map(camera) if correction is not None else np.zeros((h, w))
        raw_lo = np.maximum(z_lo - corr, MIN_VALID_DEPTH)
        raw_hi = z_hi - corr
        mask &= raw_lo <= raw_hi
        self.wide = None if wide_bin is None else WideScanner(
            xn, yn, rot, t, corr, envelope.floor_clearance, envelope.top, envelope.min_range,
            envelope.max_range, wide_bin, wide_surface)
        self.envelope_mask = mask
        self.n_envelope = int(mask.sum())

        # Work only on the bounding rectangle of the envelope's pixels (a view per frame).
        if self.n_envelope:
            rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
            self._rows = slice(int(rows[0]), int(rows[-1]) + 1)
            self._cols = slice(int(cols[0]), int(cols[-1]) + 1)
        else:
            self._rows = self._cols = slice(0, 0)
        crop = (self._rows, self._cols)
        m = mask[crop]
        f32 = np.float32
        # Outside the envelope the bounds can never hold (lo=+inf, hi=-inf).
        self._lo = np.where(m, raw_lo[crop], np.inf).astype(f32)
        self._hi = np.where(m, raw_hi[crop], -np.inf).astype(f32)
        # NaN outside the envelope: `z >= NaN` is false, so two comparisons count the valid
        # pixels inside it. Valid is a (corrected) depth from min_range up: nearer than the
        # camera measures is not free space but something too close to see, so a view filled
        # with it is blind. +inf is no measurement either (unknown is not free).
        near_raw = np.maximum(max(envelope.min_range, MIN_VALID_DEPTH) - corr, MIN_VALID_DEPTH)
        self._valid_lo = np.where(m, near_raw[crop], np.nan).astype(f32)
        self._valid_hi = np.where(m, np.finfo(f32).max, np.nan).astype(f32)
        # column = z * kx + bx, forward = z * ky + by (raw z, correction folded in).
        inv_cw = self.n_columns / (2.0 * hw)
        kx = ax * inv_cw
        # Flattened over the rectangle: read with the hits' flat indices.
        self._kx = kx[crop].astype(f32).ravel()
        self._bx = ((t[0] + hw) * inv_cw + corr * kx)[crop].astype(f32).ravel()
        self._ky = ay[crop].astype(f32).ravel()
        self._by = (t[1] + corr * ay)[crop].astype(f32).ravel()
        # For clouds (scan_points): the correction over the rectangle and the mount, once.
        self._corr_crop = corr[crop].astype(f32) if correction is not None else None
        self._rot32, self._t32 = rot.astype(f32), t.astype(f32)
        # Read-only: one detector may serve several threads, nothing per frame writes to these.
        for a in (self.envelope_mask, self.column_offsets, self._lo, self._hi, self._valid_lo,
                  self._valid_hi, self._kx, self._bx, self._ky, self._by, self._rot32, self._t32,
                  *(() if self._corr_crop is None else (self._corr_crop,))):
            a.setflags(write=False)

    @classmethod
    def from_params(cls, camera: CameraModel, params: Params,
                    correction: "DepthCorrection | None" = None) -> "Detector":
        return cls(camera, Mount.from_params(params), Envelope.from_params(params),
                   params.min_valid_fraction, correction, params.wide_scan_bin,
                   (params.wide_scan_surface, params.wide_scan_surface_growth))

    # ------------------------------------------------------------------ per frame
    def _check_shape(self, shape: tuple[int, ...]) -> None:
        if shape[:2] != (self.camera.height, self.camera.width):
            raise ValueError(f"frame is {shape[1]}x{shape[0]} but the camera model is "
                             f"{self.camera.width}x{self.camera.height}")

    def hit_mask(self, depth: np.ndarray) -> np.ndarray:
        """HxW bool: the pixels whose point lies inside the envelope (for plots)."""
        d = np.asarray(depth, dtype=np.float32)
        self._check_shape(d.shape)
        out = np.zeros(d.shape, dtype=bool)
        crop = d[self._rows, self._cols]
        out[self._rows, self._cols] = (crop >= self._lo) & (crop <= self._hi)
        return out

    def scan(self, depth: np.ndarray, stamp: float = 0.0, seq: int = 0) -> ObstacleScan:
        if not np.issubdtype(np.asarray(depth).dtype, np.floating):
            raise TypeError(f"expected depth in metres as floats, got {np.asarray(depth).dtype} "
                            "(raw sensor units? read frames with read_depth_file and a depth scale)")
        d = np.asarray(depth, dtype=np.float32)
        if d.ndim != 2:
            raise ValueError(f"expected an HxW depth image, got shape {d.shape}")
        self._check_shape(d.shape)
        # One contiguous copy of the envelope's rectangle: cheaper than gathering from the frame.
        crop = np.ascontiguousarray(d[self._rows, self._cols])
        valid = crop >= self._valid_lo
        valid &= crop <= self._valid_hi
        n_valid = np.count_nonzero(valid)
        hit = crop >= self._lo
        hit &= crop <= self._hi
        k = np.flatnonzero(hit)   # flat index in the rectangle, few
        # One spare column: a point exactly on the right edge rounds to index n.
        nearest = np.full(self.n_columns + 1, np.inf, dtype=np.float32)
        if k.size:
            z = crop.ravel().take(k)
            col = z * self._kx.take(k)
            col += self._bx.take(k)
            fwd = z * self._ky.take(k)
            fwd += self._by.take(k)
            # Same dtypes on both sides: numpy's fast path of ufunc.at. The bounds keep the
            # index in 0..n (truncation takes a rounding error of -1e-7 to 0).
            np.minimum.at(nearest, col.astype(np.intp), fwd)
            nearest[-2] = min(nearest[-2], nearest[-1])
        wide = None if self.wide is None else self.wide.scan(d, stamp, seq)
        return self._result(n_valid, nearest[:-1].astype(np.float64), stamp, seq, wide)

    def _cloud_hits(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Lateral, forward, envelope hits (over the envelope's rectangle) and valid count."""
        p = np.asarray(xyz, dtype=np.float32)
        if p.ndim != 3 or p.shape[2] < 3:
            raise ValueError(f"expected an HxWx3 cloud, got shape {p.shape}")
        self._check_shape(p.shape)
        crop = p[self._rows, self._cols, :3]
        x, y, z = crop[..., 0], crop[..., 1], crop[..., 2]
        valid = np.isfinite(x) & np.isfinite(y) & (z >= self._valid_lo) & (z <= self._valid_hi)
        n_valid = int(np.count_nonzero(valid))
        if self._corr_crop is not None:
            # The correction moves a point along its own ray by corr metres of depth.
            corr = self._corr_crop
            with np.errstate(divide="ignore", invalid="ignore"):
                s = (z + corr) / z
            x, y, z = x * s, y * s, z + corr
        rot, t = self._rot32, self._t32
        env = self.envelope
        lat = rot[0, 0] * x + rot[0, 1] * y + rot[0, 2] * z + t[0]
        fwd = rot[1, 0] * x + rot[1, 1] * y + rot[1, 2] * z + t[1]
        up = rot[2, 0] * x + rot[2, 1] * y + rot[2, 2] * z + t[2]
        with np.errstate(invalid="ignore"):
            hit = (valid & (z >= max(env.min_range, MIN_VALID_DEPTH)) & (z <= env.max_range)
                   & (np.abs(lat) <= env.half_width) & (up >= env.floor_clearance) & (up <= env.top))
        return lat, fwd, hit, n_valid

    def scan_points(self, xyz: np.ndarray, stamp: float = 0.0, seq: int = 0) -> ObstacleScan:
        """The same scan from an organized cloud (HxWx3 float, camera frame, NaN invalid).

        The cloud's points need not lie on the calibrated rays, so the envelope test is done on
        the rover-frame coordinates themselves; the valid fraction uses the same envelope pixels.
        """
        lat, fwd, hit, n_valid = self._cloud_hits(xyz)
        nearest = np.full(self.n_columns, np.inf)
        if hit.any():
            inv_cw = self.n_columns / (2.0 * self.envelope.half_width)
            col = ((lat[hit] + self.envelope.half_width) * inv_cw).astype(np.intp)
            np.clip(col, 0, self.n_columns - 1, out=col)
            np.minimum.at(nearest, col, fwd[hit].astype(np.float64))
        wide = None if self.wide is None else self.wide.scan_points(xyz, stamp, seq)
        return self._result(n_valid, nearest, stamp, seq, wide)

    def hit_mask_points(self, xyz: np.ndarray) -> np.ndarray:
        """HxW bool: the cloud's points inside the envelope (for plots)."""
        _, _, hit, _ = self._cloud_hits(xyz)
        out = np.zeros((self.camera.height, self.camera.width), dtype=bool)
        out[self._rows, self._cols] = hit
        return out

    def _result(self, n_valid: int, nearest: np.ndarray, stamp: float, seq: int,
                wide: "WideScan | None" = None) -> ObstacleScan:
        frac = n_valid / self.n_envelope if self.n_envelope else 0.0
        return ObstacleScan(stamp=float(stamp), seq=int(seq), column_offsets=self.column_offsets,
                            column_nearest=nearest, valid_fraction=float(frac),
                            blind=bool(frac < self.min_valid_fraction or math.isnan(frac)), wide=wide)
