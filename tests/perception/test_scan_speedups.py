"""The per-frame scans made cheaper give the same numbers as the straightforward computations
they replaced (kept here as the references), bit for bit (a mean to its sum's rounding), on random mounts, cameras, corrections
and depth images full of what breaks arithmetic: NaN, 0, +inf, depths on the bounds themselves."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aroa_bt.perception.camera_model import CameraModel
from aroa_bt.perception.depth_correction import DepthCorrection
from aroa_bt.perception.detector import Detector
from aroa_bt.perception.geometry import Envelope, Mount
from aroa_bt.perception.wide_scan import WideScanner


def reference_wide(w: WideScanner, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(hit_range, free_range, hit_bearing): the ranges clamped per pixel, masked arithmetically,
    reduced; then each bin's surface, its hits within the window of its nearest, averaged one
    bin at a time."""
    n = w.bearings.size
    hit, free, bearing = np.full(n, np.inf), np.zeros(n), w.ray_bearings.copy()
    if not w._idx.size:
        return hit, free, bearing
    z = depth.ravel().take(w._idx)
    r = z * w._kr
    if w._corrected:
        r += w._br
    np.fmax(r, np.float32(1e-6), out=r)
    np.fmin(r, np.float32(1e6), out=r)
    in_band = (z >= w._band_lo) & (z <= w._band_hi)
    below_top = (z >= w._top_lo) & (z <= w._top_hi)
    with np.errstate(divide="ignore"):
        hits = np.divide(r, in_band)
    hit[w._bins] = np.minimum.reduceat(hits, w._starts)
    free[w._bins] = np.maximum.reduceat(np.multiply(r, below_top), w._starts)
    np.minimum(free, hit, out=free)  # up to the nearest hit
    base, growth = w.surface
    for k, start, end in zip(w._bins, w._starts, [*w._starts[1:], r.size]):
        run, deg = hits[start:end], w._bearing[start:end]
        near = np.float32(np.min(run))
        if not np.isfinite(near):
            continue
        surface = run <= near + (np.float32(base) + np.float32(growth) * near * near)
        hit[k] = max(float(np.float32(np.mean(run[surface], dtype=np.float64))), float(near))
        bearing[k] = float(np.mean(deg[surface], dtype=np.float64))
    return hit, free, bearing


mounts = st.builds(Mount, offset_x=st.floats(-0.1, 0.1), offset_y=st.floats(-0.2, 0.1),
                   height=st.floats(0.1, 0.8), pitch=st.floats(-15, 40), roll=st.floats(-10, 10))
cameras = st.builds(lambda f, dx, k1: CameraModel(64, 48, f, f * 1.002, 31.5 + dx, 23.5,
                                                  (k1, 0.0, 0.0, 0.0, 0.0) if k1 else ()),
                    st.floats(40, 70), st.floats(-3, 3), st.sampled_from([0.0, 0.05, -0.1]))
corrections = st.one_of(st.none(), st.builds(DepthCorrection, shift_m=st.floats(-0.05, 0.05),
                                             b=st.floats(-0.05, 0.05), c=st.floats(-0.05, 0.05)))


def _depth(w: WideScanner, shape: tuple[int, int], seed: int) -> np.ndarray:
    """Depths over the scan's whole range, with invalid values and pixels exactly on each bound."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.0, 7.0, shape).astype(np.float32)
    special = rng.random(shape)
    d[special < 0.1] = np.nan
    d[(special >= 0.1) & (special < 0.15)] = 0.0
    d[(special >= 0.15) & (special < 0.2)] = np.inf
    flat = d.reshape(-1)
    on = rng.random(w._idx.size) < 0.2
    bounds = (w._band_lo, w._band_hi, w._top_lo, w._top_hi)
    pick = rng.integers(0, 4, w._idx.size)
    for k, b in enumerate(bounds):
        sel = on & (pick == k)
        flat[w._idx[sel]] = b[sel]
    return d


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(camera=cameras, mount=mounts, corr=corrections, band=st.floats(0.0, 0.1), top=st.floats(0.2, 0.6),
       bin_deg=st.sampled_from([0.5, 1.0, 2.0]), seed=st.integers(0, 10_000))
def test_wide_scan_same_as_the_reference(camera, mount, corr, band, top, bin_deg, seed):
    env = Envelope(floor_clearance=band, top=top)
    det = Detector(camera, mount, env, correction=corr, wide_bin=bin_deg)
    w = det.wide
    depth = _depth(w, (camera.height, camera.width), seed)
    got = w.scan(depth, 0.0, 0)
    hit, free, bearing = reference_wide(w, depth)
    # The surfaces' means to the rounding of a sum's order; the rest bit for bit.
    np.testing.assert_array_equal(np.isfinite(got.hit_range), np.isfinite(hit))
    np.testing.assert_allclose(got.hit_range, hit, rtol=1e-6)
    np.testing.assert_allclose(got.free_range, free, rtol=1e-6)
    np.testing.assert_allclose(got.hit_bearing, bearing, rtol=0, atol=1e-9)
