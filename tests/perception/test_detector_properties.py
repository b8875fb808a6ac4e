"""The detector against the per-point reference for many random mounts, envelopes, cameras
and scenes (hypothesis), on small images so that many cases run."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aroa_bt.perception.camera_model import CameraModel
from aroa_bt.perception.depth_correction import DepthCorrection
from aroa_bt.perception.detector import Detector, pixel_rays
from aroa_bt.perception.geometry import Envelope, Mount
from perception_synth import Box, render
from test_detector_synthetic import reference_scan

mounts = st.builds(Mount, offset_x=st.floats(-0.1, 0.1), offset_y=st.floats(-0.2, 0.1),
                   height=st.floats(0.1, 0.8), pitch=st.floats(-15, 40), roll=st.floats(-10, 10))
envelopes = st.builds(Envelope, half_width=st.floats(0.1, 0.6), floor_clearance=st.floats(0.0, 0.1),
                      top=st.floats(0.2, 0.6), min_range=st.floats(0.3, 0.8), max_range=st.floats(2.0, 6.0),
                      column_width=st.sampled_from([0.01, 0.02, 0.05]))
boxes = st.lists(st.builds(lambda x, w, y, d, t: Box(x, x + w, y, y + d, t),
                           st.floats(-1, 1), st.floats(0.05, 0.6), st.floats(0.4, 4), st.floats(0.05, 0.5),
                           st.floats(0.05, 0.8)), max_size=4)
cameras = st.builds(lambda f, dx, dy, k1: CameraModel(64, 48, f, f * 1.002, 31.5 + dx, 23.5 + dy,
                                                      (k1, 0.0, 0.0, 0.0, 0.0) if k1 else ()),
                    st.floats(40, 70), st.floats(-3, 3), st.floats(-3, 3),
                    st.sampled_from([0.0, 0.05, -0.1]))


# Derandomized: the same examples every run (a point within float32 rounding of a limit could
# otherwise, very rarely, fall on the other side in the two computations).
@settings(max_examples=200, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(camera=cameras, mount=mounts, env=envelopes, scene=boxes, seed=st.integers(0, 1000))
def test_same_as_the_reference(camera, mount, env, scene, seed):
    depth = render(camera, mount, scene, noise=0.01, seed=seed)
    scan = Detector(camera, mount, env).scan(depth)
    want = reference_scan(depth, camera, mount, env)
    got = scan.column_nearest
    diff = ~np.isclose(got, want, atol=2e-4, rtol=0) & ~(np.isinf(got) & np.isinf(want))
    assert not diff.any(), (got[diff], want[diff])
    # The valid fraction counts the envelope's pixels with a depth the camera measures
    # (min_range and beyond).
    mask = Detector(camera, mount, env).envelope_mask
    if mask.any():
        z = depth[mask]
        expect = np.count_nonzero(np.isfinite(z) & (z >= np.float32(env.min_range))) / mask.sum()
        assert abs(scan.valid_fraction - expect) < 1e-9


@settings(max_examples=50, deadline=None, derandomize=True)
@given(mount=mounts, shift=st.floats(-0.05, 0.05), b=st.floats(-0.05, 0.05), c=st.floats(-0.05, 0.05),
       seed=st.integers(0, 100))
def test_cloud_and_image_agree_with_correction(mount, shift, b, c, seed):
    camera = CameraModel(64, 48, 50.0, 50.0, 31.5, 23.5)
    env = Envelope()
    corr = DepthCorrection(shift_m=shift, b=b, c=c)
    depth = render(camera, mount, [Box(-0.2, 0.15, 1.0, 1.3, 0.3), Box(0.1, 0.5, 2.0, 2.3, 0.2)],
                   noise=0.005, seed=seed)
    det = Detector(camera, mount, env, correction=corr)
    xn, yn = pixel_rays(camera)
    cloud = np.stack([xn * depth, yn * depth, depth], axis=-1).astype(np.float32)
    a, p = det.scan(depth).column_nearest, det.scan_points(cloud).column_nearest
    differ = ~np.isclose(a, p, atol=1e-3, rtol=0) & ~(np.isinf(a) & np.isinf(p))
    assert not differ.any(), (a[differ], p[differ])
