"""The whole field of view as a 2D laser scan, straight from the depth image.

As in the detector, a pixel's rover-frame point is ``t + z * a`` along its fixed ray ``a``, so
its bearing from the camera's floor point does not depend on the depth at all, its horizontal
distance is ``z * |(ax, ay)|`` and its height is linear in ``z``. "Inside the obstacle band" and
"below the band's top" are therefore bounds on ``z`` computed once per camera, mount and band.
The pixels are sorted by bearing bin once, here; per frame the scanner gathers them in that
order, compares with the bounds and reduces each bin's run with ``np.minimum.reduceat`` (nearest
hit) and ``np.maximum.reduceat`` (farthest free). Every second row and column is enough for a
scan of 1 deg bins and keeps the cost low.

A bin's hit is its nearest surface, not its nearest pixel: the mean range of the band's points
within the surface window (``surface``: m, plus m/m^2 x range^2) beyond the nearest. A wall
fills a bin with a hundred pixels, and the nearest of a hundred noisy depths lies 2-3 sigma
short of the wall, 2 cm at 2 m and 6 cm at 4 m (the sigma grows with the square of the depth):
the map was drawn, and the scan matched, that much too near, more the farther the view, so a
rover driving at a wall was pulled back along its way. The window, some 4 sigma of the Kinect
v2's noise, takes in the whole surface and leaves out one farther behind it.
"""

from __future__ import annotations

import math

import numpy as np

from aroa_bt.core.params import Params
from aroa_bt.perception.scan import WideScan

#: Subsampling of the image's rows and columns.
STEP = 2
#: Range grid of the scan of an organized cloud, m.
CLOUD_STEP = 0.005


def _bounds(a: np.ndarray, low: float, high: float, z_lo: np.ndarray, z_hi: np.ndarray) -> None:
    """Narrow [z_lo, z_hi] (in place) to the z > 0 where ``low <= z * a <= high``."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        pos, neg = a > 0, a < 0
        np.maximum(z_lo, np.where(pos, low / a, np.where(neg, high / a, -np.inf)), out=z_lo)
        np.minimum(z_hi, np.where(pos, high / a, np.where(neg, low / a, np.inf)), out=z_hi)
    if not (low <= 0.0 <= high):
        z_hi[~(pos | neg)] = -np.inf


class WideScanner:
    """Depth image -> :class:`WideScan`, for one camera, mount and obstacle band."""

    def __init__(self, xn: np.ndarray, yn: np.ndarray, rot: np.ndarray, t: np.ndarray,
                 corr: np.ndarray, floor_clearance: float, top: float, min_depth: float,
                 max_depth: float, bin_deg: float, surface: tuple[float, float] | None = None) -> None:
        """``surface``: the surface window, m and m/m^2 (default: the parameters' ``wide_scan_surface``
        and ``wide_scan_surface_growth``)."""
        h, w = xn.shape
        if surface is None:
            defaults = Params()
            surface = (defaults.wide_scan_surface, defaults.wide_scan_surface_growth)
        self.surface = (float(surface[0]), float(surface[1]))
        self.shape = (h, w)
        self.origin = (float(t[0]), float(t[1]))
        sub = (slice(0, h, STEP), slice(0, w, STEP))
        flat = np.arange(h * w).reshape(h, w)[sub].ravel()
        xs, ys, cs = xn[sub].ravel(), yn[sub].ravel(), corr[sub].ravel()
        ax = rot[0, 0] * xs + rot[0, 1] * ys + rot[0, 2]
        ay = rot[1, 0] * xs + rot[1, 1] * ys + rot[1, 2]
        az = rot[2, 0] * xs + rot[2, 1] * ys + rot[2, 2]
        kr = np.hypot(ax, ay)  # horizontal metres per metre of depth
        bearing = np.degrees(np.arctan2(ax, ay))

        # Bounds on the corrected depth: a valid measurement, below the band's top, in the band.
        lo_top = np.full(ax.shape, max(min_depth, 1e-3))
        hi_top = np.full(ax.shape, float(max_depth))
        _bounds(az, -np.inf, top - t[2], lo_top, hi_top)
        lo_band, hi_band = lo_top.copy(), hi_top.copy()
        _bounds(az, floor_clearance - t[2], top - t[2], lo_band, hi_band)
        # Pixels that look forward (a bearing) and can say something (free or hit) at all.
        use = (ay > 1e-6) & (lo_top <= hi_top)

        self.bin_deg = float(bin_deg)
        # For organized clouds (scan_points): the mount, the band and the correction, once.
        self._rot, self._t = rot.astype(np.float32), t.astype(np.float32)
        self._band = (float(floor_clearance), float(top))
        self._depths = (max(min_depth, 1e-3), float(max_depth))
        self._corr_sub = cs.reshape(xn[sub].shape).astype(np.float32) if np.any(cs) else None
        if use.any():
            first = math.floor(bearing[use].min() / bin_deg)
            last = math.ceil(bearing[use].max() / bin_deg)
        else:
            first, last = 0, 1
        n_bins = max(1, last - first)
        self.bearings = (first + np.arange(n_bins) + 0.5) * bin_deg
        self._first = first
        b = np.clip(np.floor(bearing / bin_deg).astype(np.int64) - first, 0, n_bins - 1)

        order = np.flatnonzero(use)
        order = order[np.argsort(b[order], kind="stable")]
        bins = b[order]
        self._bins = np.unique(bins)  # the bins that own pixels
        self._starts = np.searchsorted(bins, self._bins)
        self._owner = np.searchsorted(self._bins, bins)  # each pixel's run among the bins that own pixels
        f32 = np.float32
        self._idx = flat[order]
        # Raw depth bounds (the correction adds corr to the raw depth) and range = z * kr + br.
        c = cs[order]
        self._top_lo = np.maximum(lo_top[order] - c, 1e-3).astype(f32)
        self._top_hi = (hi_top[order] - c).astype(f32)
        self._band_lo = np.maximum(lo_band[order] - c, 1e-3).astype(f32)
        self._band_hi = (hi_band[order] - c).astype(f32)
        self._bearing = bearing[order].astype(f32)
        # The free rays' bearings: the mean of each bin's pixels, the bin's centre where the view
        # covers it whole; the edge bins, which the view covers in part, have their rays inside it,
        # not through what no pixel saw (a pole just out of view, cleared as the rover turned).
        self.ray_bearings = self.bearings.copy()
        if order.size:
            count = np.diff(np.append(self._starts, order.size))
            self.ray_bearings[self._bins] = np.add.reduceat(bearing[order], self._starts) / count
        self._kr = kr[order].astype(f32)
        self._br = (c * kr[order]).astype(f32)
        self._corrected = bool(np.any(self._br))
        near = np.full(n_bins, np.inf)
        if order.size:
            near[self._bins] = np.minimum.reduceat(lo_top[order] * kr[order], self._starts)
        self.near_range = near
        for a in (self.bearings, self.ray_bearings, self.near_range, self._bins, self._starts, self._owner,
                  self._idx, self._bearing, self._top_lo, self._top_hi, self._band_lo, self._band_hi, self._kr,
                  self._br):
            a.setflags(write=False)

    @property
    def n_pixels(self) -> int:
        return int(self._idx.size)

    def scan(self, depth: np.ndarray, stamp: float, seq: int) -> WideScan:
        """``depth``: HxW float32 raw depth, NaN or 0 invalid (NaN compares false: drops out)."""
        n = self.bearings.size
        hit = np.full(n, np.inf)
        hit_bearing = self.ray_bearings.copy()
        free = np.zeros(n)
        if self._idx.size:
            z = depth.ravel().take(self._idx)
            in_band = z >= self._band_lo
            in_band &= z <= self._band_hi
            below_top = z >= self._top_lo
            below_top &= z <= self._top_hi
            # The range only where it counts (no depth, NaN or inf, is outside both bounds);
            # elsewhere +inf for the nearest hit and -inf for the farthest free, which no range
            # beats. Ranges are clamped to [1e-6, 1e6] (a raw 0 with a negative correction is
            # not a range): clamping is monotonic, so it is done on the bins' results.
            f32 = np.float32
            r_hit = np.full(z.shape, np.inf, dtype=f32)
            np.multiply(z, self._kr, out=r_hit, where=in_band)
            r_free = np.full(z.shape, -np.inf, dtype=f32)
            np.multiply(z, self._kr, out=r_free, where=below_top)
            if self._corrected:
                np.add(r_hit, self._br, out=r_hit, where=in_band)
                np.add(r_free, self._br, out=r_free, where=below_top)
            nearest = np.minimum.reduceat(r_hit, self._starts)
            near, bearing = self._surface(nearest, r_hit)
            # Free only up to the nearest hit, not to the surface's mean: the bin's free ray must
            # not clear the near face of a thin pole at the bin's edge.
            far = np.minimum(np.maximum.reduceat(r_free, self._starts), nearest)
            np.maximum(near, f32(1e-6), out=near)
            np.minimum(near, f32(1e6), out=near, where=near < np.inf)
            unseen = far == -np.inf
            np.maximum(far, f32(1e-6), out=far)
            np.minimum(far, f32(1e6), out=far)
            far[unseen] = 0.0
            hit[self._bins] = near
            hit_bearing[self._bins] = np.where(np.isfinite(bearing), bearing, hit_bearing[self._bins])
            free[self._bins] = far
        return WideScan(stamp=float(stamp), seq=int(seq), origin=self.origin, bearings=self.bearings,
                        hit_range=hit, free_range=free, near_range=self.near_range, hit_bearing=hit_bearing,
                        ray_bearings=self.ray_bearings)

    def window(self, near: np.ndarray) -> np.ndarray:
        """The surface window's far end for bins whose nearest hit is ``near``, m."""
        base, growth = self.surface
        return near + (np.float32(base) + np.float32(growth) * near * near)

    def _surface(self, near: np.ndarray, r_hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per bin that owns pixels: the mean range and the mean bearing (deg; NaN: no hit) of its
        hits (``r_hit``, inf where none) within the surface window of its nearest, ``near`` (inf:
        none). The bearing as well: a wall seen at a slant fills the window from the near side of
        the bin only, and its mean range belongs there, not at the bin's centre."""
        with np.errstate(invalid="ignore"):
            far_end = np.where(near < np.inf, self.window(near), -np.inf)  # a bin without a hit takes none
        sel = np.flatnonzero(r_hit <= far_end.take(self._owner))
        return _means(self._owner.take(sel), r_hit.take(sel), self._bearing.take(sel), near)

    def scan_points(self, xyz: np.ndarray, stamp: float, seq: int) -> WideScan:
        """The same scan from an organized cloud (HxWx3, camera frame, NaN invalid).

        The cloud's points need not lie on the calibrated rays, so each point's own bearing and
        range are used. Per bin, the nearest hit and the farthest free point are found on a grid
        of ``CLOUD_STEP`` m in range (np.bincount, not np.ufunc.at, which is slow on older
        numpy), both rounded down: nearer, never farther, than measured; the hit is then the
        surface's mean as from a depth image.
        """
        p = np.asarray(xyz, dtype=np.float32)[::STEP, ::STEP, :3]
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        if self._corr_sub is not None:
            # The correction moves a point along its own ray by corr metres of depth.
            corr = self._corr_sub
            with np.errstate(divide="ignore", invalid="ignore"):
                s = (z + corr) / z
            x, y, z = x * s, y * s, z + corr
        rot, t = self._rot, self._t
        dx = rot[0, 0] * x + rot[0, 1] * y + rot[0, 2] * z + (t[0] - self.origin[0])
        dy = rot[1, 0] * x + rot[1, 1] * y + rot[1, 2] * z + (t[1] - self.origin[1])
        up = rot[2, 0] * x + rot[2, 1] * y + rot[2, 2] * z + t[2]
        n = self.bearings.size
        with np.errstate(invalid="ignore"):
            ok = (z >= self._depths[0]) & (z <= self._depths[1]) & (dy > 1e-6) & np.isfinite(dx)
            ok &= up <= self._band[1]
        dx, dy, up = dx[ok], dy[ok], up[ok]
        deg = np.degrees(np.arctan2(dx, dy))
        b = np.floor(deg / self.bin_deg).astype(np.intp) - self._first
        inside = (b >= 0) & (b < n)
        b, r, up, deg = b[inside], np.hypot(dx[inside], dy[inside]), up[inside], deg[inside]
        cells = int(np.ceil(float(r.max()) / CLOUD_STEP)) + 1 if r.size else 1
        q = np.minimum((r / CLOUD_STEP).astype(np.intp), cells - 1)
        key = b * cells + q
        seen = np.bincount(key, minlength=n * cells).reshape(n, cells) > 0
        band = up >= self._band[0]
        hits = np.bincount(key[band], minlength=n * cells).reshape(n, cells) > 0
        hit = np.where(hits.any(axis=1), hits.argmax(axis=1) * CLOUD_STEP, np.inf)
        free = np.where(seen.any(axis=1), (cells - 1 - seen[:, ::-1].argmax(axis=1)) * CLOUD_STEP, 0.0)
        np.minimum(free, hit, out=free)  # up to the nearest hit, as from a depth image
        # The surface: the mean of the band's points within the window of the bin's nearest (the
        # nearest on the grid: at most a step short of the depth image's).
        sel = band & (r <= self.window(hit.astype(np.float32))[b])
        hit, bearing = _means(b[sel], r[sel], deg[sel], hit)
        hit_bearing = np.where(np.isfinite(bearing), bearing, self.ray_bearings)
        return WideScan(stamp=float(stamp), seq=int(seq), origin=self.origin, bearings=self.bearings,
                        hit_range=hit, free_range=free, near_range=self.near_range, hit_bearing=hit_bearing,
                        ray_bearings=self.ray_bearings)


def _means(owner: np.ndarray, r: np.ndarray, deg: np.ndarray, near: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per bin (``owner``: each point's, an index into ``near``): the mean range (never below the
    bin's ``near``, the rounding; ``near`` where no point) and the mean bearing (deg; NaN where
    no point) of the points ``r``, ``deg``."""
    n = near.size
    count = np.bincount(owner, minlength=n)
    total = np.bincount(owner, weights=r, minlength=n)
    turned = np.bincount(owner, weights=deg, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean, bearing = total / count, turned / count
    return np.where(count > 0, np.maximum(mean.astype(near.dtype), near), near), bearing
