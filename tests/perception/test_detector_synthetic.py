"""The detector against frames ray-cast from known geometry (a floor and boxes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR, CameraModel
from aroa_bt.perception.depth_correction import DepthCorrection
from aroa_bt.perception.detector import Detector, pixel_rays
from aroa_bt.perception.geometry import Envelope, Mount
from perception_synth import Box, render

PARAMS = Params()
ENV = Envelope.from_params(PARAMS)


def reference_scan(depth: np.ndarray, camera: CameraModel, mount: Mount, env: Envelope) -> np.ndarray:
    """Per-point reference: back-project, rotate with the angles written out here (not
    Mount.rotation), filter, bin. Slow and obvious on purpose."""
    xn, yn = pixel_rays(camera)
    z = depth.astype(np.float64)
    ok = np.isfinite(z) & (z > 0)
    xc, yc, zc = xn[ok] * z[ok], yn[ok] * z[ok], z[ok]
    # Level camera: right = x, forward = z, up = -y.
    right, fwd, up = xc, zc, -yc
    r = math.radians(mount.roll)
    # Roll clockwise seen from behind: the camera's right side goes down.
    right, up = right * math.cos(r) + up * math.sin(r), -right * math.sin(r) + up * math.cos(r)
    p = math.radians(mount.pitch)
    # Pitch down: the optical axis tips towards the floor.
    fwd, up = fwd * math.cos(p) + up * math.sin(p), -fwd * math.sin(p) + up * math.cos(p)
    lat = right + mount.offset_x
    fwd = fwd + mount.offset_y
    up = up + mount.height
    inside = ((np.abs(lat) <= env.half_width) & (up >= env.floor_clearance) & (up <= env.top)
              & (zc >= env.min_range) & (zc <= env.max_range))
    n = env.n_columns
    col = np.clip(np.floor((lat[inside] + env.half_width) / (2 * env.half_width / n)).astype(int), 0, n - 1)
    out = np.full(n, np.inf)
    for c, f in zip(col, fwd[inside]):
        out[c] = min(out[c], f)
    return out


def test_rotation_conventions():
    """Camera axes in the rover frame: pitch positive looks down, roll positive tips the camera's
    right side down (clockwise seen from behind)."""
    level = Mount(pitch=0, roll=0).rotation()
    np.testing.assert_allclose(level @ [0, 0, 1], [0, 1, 0], atol=1e-12)   # optical axis forward
    np.testing.assert_allclose(level @ [0, 1, 0], [0, 0, -1], atol=1e-12)  # image down is down
    np.testing.assert_allclose(level @ [1, 0, 0], [1, 0, 0], atol=1e-12)
    down = Mount(pitch=30).rotation() @ [0, 0, 1]
    np.testing.assert_allclose(down, [0, math.cos(math.radians(30)), -0.5], atol=1e-12)
    right = Mount(roll=20).rotation() @ [1, 0, 0]
    assert right[2] < 0 and right[0] > 0


def test_pitched_camera_sees_the_floor_where_geometry_says():
    """Looking down 30 deg from 0.25 m, the centre ray meets the floor after 0.5 m of ray, i.e. a
    camera depth of 0.5 m (the ray's z component is 1 per metre of depth along the axis)."""
    cam = CameraModel(101, 81, 100.0, 100.0, 50.0, 40.0)
    d = render(cam, Mount(offset_x=0, offset_y=0, height=0.25, pitch=30))
    assert d[40, 50] == pytest.approx(0.5, abs=1e-5)
    # Level at 0.25 m the lower image rows see the floor, the upper ones nothing.
    level = render(cam, Mount(height=0.25))
    assert np.isfinite(level[80, 50]) and np.isnan(level[0, 50])


@pytest.mark.parametrize("height,pitch,roll", [(0.25, 0.0, 0.0), (0.2, 10.0, 0.0), (0.4, 20.0, 0.0),
                                               (0.3, 5.0, 4.0), (0.25, -5.0, -3.0)])
def test_matches_the_per_point_reference(height, pitch, roll):
    mount = Mount(offset_x=-0.03, offset_y=-0.10, height=height, pitch=pitch, roll=roll)
    boxes = [Box(-0.15, 0.05, 1.2, 1.5, 0.3), Box(0.1, 0.4, 2.3, 2.6, 0.2), Box(-0.5, -0.18, 0.9, 1.0, 0.5)]
    depth = render(KINECT2_IR, mount, boxes, noise=0.01, seed=3)
    got = Detector(KINECT2_IR, mount, ENV).scan(depth).column_nearest
    want = reference_scan(depth, KINECT2_IR, mount, ENV)
    assert np.array_equal(np.isinf(got), np.isinf(want))
    np.testing.assert_allclose(got[np.isfinite(got)], want[np.isfinite(want)], atol=2e-4)


@pytest.mark.parametrize("distance", [0.8, 1.5, 2.5, 4.0])
@pytest.mark.parametrize("lateral", [-0.15, 0.0, 0.15])
@pytest.mark.parametrize("height,pitch", [(0.2, 0.0), (0.25, 10.0), (0.4, 20.0)])
def test_box_distance_and_side(distance, lateral, height, pitch):
    mount = Mount(height=height, pitch=pitch)
    box = Box(lateral - 0.05, lateral + 0.05, distance, distance + 0.3, 0.3)
    depth = render(KINECT2_IR, mount, [box])
    scan = Detector(KINECT2_IR, mount, ENV).scan(depth)
    a = scan.assess(4.5)
    assert not scan.blind
    assert a.obstacle
    assert a.nearest_m == pytest.approx(distance, abs=0.01)
    assert abs(a.nearest_offset_m - lateral) <= 0.05 + 0.01
    hit = np.isfinite(scan.column_nearest)
    # Columns over the box see it (beyond about 3.6 m a pixel is wider than a 1 cm column, so
    # some columns fall between pixels); columns clear of it by more than one column see nothing.
    off = scan.column_offsets
    over = hit[(off > box.x0 + 0.01) & (off < box.x1 - 0.01)]
    footprint = distance / KINECT2_IR.fx
    assert over.all() if footprint < ENV.column_width else over.mean() >= 0.7
    assert not hit[(off < box.x0 - 0.01) | (off > box.x1 + 0.01)].any()
    # The box is wholly on one side of the centre line, or straddles it.
    if lateral != 0.0:
        assert (a.turn.value == "RIGHT") == (lateral < 0) or a.nearest_m > PARAMS.near_threshold
    # Beyond the detection depth it is no obstacle.
    assert not scan.assess(distance - 0.05).obstacle


@pytest.mark.parametrize("height,pitch,roll", [(0.2, 0.0, 0.0), (0.25, 15.0, 0.0), (0.4, 30.0, 2.0),
                                               (0.3, -10.0, -2.0)])
def test_floor_alone_is_no_obstacle_and_not_blind(height, pitch, roll):
    mount = Mount(height=height, pitch=pitch, roll=roll)
    depth = render(KINECT2_IR, mount, [], noise=0.005, seed=1)
    scan = Detector(KINECT2_IR, mount, ENV).scan(depth)
    assert not scan.assess(4.5).obstacle
    assert not scan.blind


def test_all_invalid_is_blind():
    det = Detector.from_params(KINECT2_IR, PARAMS)
    nan = np.full((424, 512), np.nan, np.float32)
    for frame in (nan, np.zeros_like(nan)):
        scan = det.scan(frame)
        assert scan.blind and scan.valid_fraction == 0.0
        assert not scan.assess(4.5).obstacle


def test_valid_fraction_counts_envelope_pixels_only():
    mount = Mount.from_params(PARAMS)
    det = Detector(KINECT2_IR, mount, ENV, min_valid_fraction=0.3)
    depth = np.full((424, 512), 2.0, np.float32)
    assert det.scan(depth).valid_fraction == 1.0
    # Invalid pixels outside the envelope's rays do not count.
    outside = depth.copy()
    outside[~det.envelope_mask] = np.nan
    assert det.scan(outside).valid_fraction == 1.0
    # A quarter of the envelope's pixels valid: blind below 30 %.
    idx = np.flatnonzero(det.envelope_mask)
    sparse = np.full_like(depth, np.nan)
    sparse.ravel()[idx[::4]] = 2.0
    s = det.scan(sparse)
    assert s.valid_fraction == pytest.approx(0.25, abs=0.001)
    assert s.blind


def test_distorted_rays_reproject_to_their_pixels():
    """The undistorted ray of each pixel, projected with the distortion, lands on the pixel."""
    import cv2

    cam = CameraModel(512, 424, 364.967, 365.517, 257.188, 210.766,
                      (0.1313, -0.5654, -0.000805, 0.000898, 0.7451))
    xn, yn = pixel_rays(cam)
    pts = np.stack([xn.ravel(), yn.ravel(), np.ones(xn.size)], axis=1)
    k = np.array([[cam.fx, 0, cam.cx], [0, cam.fy, cam.cy], [0, 0, 1.0]])
    uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k, np.array(cam.dist))
    uv = uv.reshape(cam.height, cam.width, 2)
    u, v = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    err = np.hypot(uv[..., 0] - u, uv[..., 1] - v)
    assert np.median(err) < 1e-3
    assert np.percentile(err, 99) < 0.05


def test_depth_correction_recovers_the_true_distance():
    """A camera that reads short by a shift and a tilt across the image: corrected, the box is
    where it is; uncorrected, it is off by about the bias."""
    mount = Mount.from_params(PARAMS)
    corr = DepthCorrection(shift_m=-0.02375, a=0.01, b=-0.024, c=0.03)
    true = render(KINECT2_IR, mount, [Box(-0.1, 0.1, 1.5, 1.8, 0.3)])
    raw = true - corr.pixel_map(KINECT2_IR).astype(np.float32)
    fixed = Detector(KINECT2_IR, mount, ENV, correction=corr).scan(raw)
    plain = Detector(KINECT2_IR, mount, ENV).scan(raw)
    assert fixed.nearest == pytest.approx(1.5, abs=0.002)
    assert abs(plain.nearest - 1.5) > 0.005
    # Same as correcting the image first.
    again = Detector(KINECT2_IR, mount, ENV).scan(corr.apply(raw))
    np.testing.assert_allclose(fixed.column_nearest, again.column_nearest, atol=1e-4)


def test_scan_points_matches_scan():
    mount = Mount(height=0.3, pitch=8.0, roll=1.0)
    depth = render(KINECT2_IR, mount, [Box(-0.2, 0.0, 1.0, 1.3, 0.25), Box(0.05, 0.3, 2.0, 2.2, 0.4)],
                   noise=0.005, seed=7)
    det = Detector(KINECT2_IR, mount, ENV)
    xn, yn = pixel_rays(KINECT2_IR)
    xyz = np.stack([xn * depth, yn * depth, depth], axis=-1).astype(np.float32)
    a, b = det.scan(depth), det.scan_points(xyz)
    assert a.valid_fraction == pytest.approx(b.valid_fraction, abs=1e-6)
    assert np.array_equal(np.isinf(a.column_nearest), np.isinf(b.column_nearest))
    fin = np.isfinite(a.column_nearest)
    np.testing.assert_allclose(a.column_nearest[fin], b.column_nearest[fin], atol=1e-3)


def test_frame_of_the_wrong_size_is_refused():
    det = Detector.from_params(KINECT2_IR, PARAMS)
    with pytest.raises(ValueError, match="640x480"):
        det.scan(np.zeros((480, 640), np.float32))


def test_stamp_and_seq_are_kept():
    det = Detector.from_params(KINECT2_IR, PARAMS)
    s = det.scan(np.full((424, 512), 3.0, np.float32), stamp=12.5, seq=42)
    assert (s.stamp, s.seq) == (12.5, 42)


def test_infinite_depth_is_no_measurement():
    det = Detector.from_params(KINECT2_IR, PARAMS)
    s = det.scan(np.full((424, 512), np.inf, np.float32))
    assert s.valid_fraction == 0.0 and s.blind


def test_raw_sensor_units_are_refused():
    det = Detector.from_params(KINECT2_IR, PARAMS)
    with pytest.raises(TypeError, match="metres"):
        det.scan(np.full((424, 512), 1500, np.uint16))


def test_mount_offsets_by_hand():
    """A hand-made frame, no renderer: the camera 0.1 m right of and 0.1 m behind the reference
    point sees a wall at 1.1 m camera depth with its right half only. The wall is 1.0 m ahead of
    the reference point, and only lateral offsets right of the camera (> +0.1 m) see it."""
    cam = KINECT2_IR
    depth = np.full((cam.height, cam.width), np.nan, np.float32)
    u = np.arange(cam.width)
    depth[:, u > cam.cx + 1] = 1.1
    mount = Mount(offset_x=0.1, offset_y=-0.1, height=0.25)
    scan = Detector(cam, mount, ENV).scan(depth)
    off, near = scan.column_offsets, scan.column_nearest
    np.testing.assert_allclose(near[off > 0.1 + 0.01], 1.0, atol=1e-5)
    assert np.isinf(near[off < 0.1 - 0.01]).all()


def test_depth_with_a_channel_axis_is_refused():
    det = Detector.from_params(KINECT2_IR, PARAMS)
    with pytest.raises(ValueError, match="HxW"):
        det.scan(np.ones((424, 512, 1), np.float32))


def test_something_nearer_than_the_camera_measures_makes_it_blind():
    """A box 0.3 m from the camera (below the 0.5 m minimum range) fills the view: the depths
    it returns are not free space, the camera is blind. At 0.7 m it is an obstacle."""
    mount = Mount.from_params(PARAMS)
    det = Detector(KINECT2_IR, mount, ENV)
    wall = Box(-2.0, 2.0, mount.offset_y + 0.3, mount.offset_y + 0.5, 2.0)
    near = det.scan(render(KINECT2_IR, mount, [wall]))
    assert near.blind and not near.assess(4.5).obstacle
    wall = Box(-2.0, 2.0, mount.offset_y + 0.7, mount.offset_y + 0.9, 2.0)
    ok = det.scan(render(KINECT2_IR, mount, [wall]))
    assert not ok.blind and ok.assess(4.5).nearest_m == pytest.approx(0.6, abs=0.005)


def test_scan_points_uses_what_the_detector_precomputed(monkeypatch):
    """Per cloud nothing is recomputed from the camera or the mount: the correction map and the
    rotation are worked out once, in the constructor."""
    mount = Mount(height=0.3, pitch=8.0, roll=1.0)
    corr = DepthCorrection(shift_m=-0.02, b=-0.024, c=0.03)
    depth = render(KINECT2_IR, mount, [Box(-0.2, 0.1, 1.0, 1.3, 0.25)], noise=0.005, seed=3)
    raw = depth - corr.pixel_map(KINECT2_IR).astype(np.float32)
    xn, yn = pixel_rays(KINECT2_IR)
    xyz = np.stack([xn * raw, yn * raw, raw], axis=-1).astype(np.float32)
    det = Detector(KINECT2_IR, mount, ENV, correction=corr)
    expected = det.scan(raw)

    def recomputed(*args, **kwargs):
        raise AssertionError("recomputed per cloud")

    monkeypatch.setattr(DepthCorrection, "pixel_map", recomputed)
    monkeypatch.setattr(Mount, "rotation", recomputed)
    got = det.scan_points(xyz)
    fin = np.isfinite(expected.column_nearest)
    assert fin.any() and np.array_equal(fin, np.isfinite(got.column_nearest))
    np.testing.assert_allclose(got.column_nearest[fin], expected.column_nearest[fin], atol=1e-3)
