"""The wide scan (the whole view as a 2D laser scan) on synthetic frames and on the simulator's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aroa_bt.drivers.rover import Pose
from aroa_bt.drivers.sim.render import DepthRenderer
from aroa_bt.drivers.sim.world import Box as SimBox, Cylinder
from aroa_bt.core.frames import rover_to_mission
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR
from aroa_bt.perception.depth_correction import DepthCorrection
from aroa_bt.perception.detector import Detector
from aroa_bt.perception.geometry import Mount
from perception_synth import Box, render

PARAMS = Params()
MOUNT = Mount.from_params(PARAMS)
ORIGIN = (MOUNT.offset_x, MOUNT.offset_y)


@pytest.fixture(scope="module")
def det() -> Detector:
    return Detector.from_params(KINECT2_IR, PARAMS)


def _bin(wide, bearing: float) -> int:
    i = int(np.argmin(np.abs(wide.bearings - bearing)))
    assert abs(wide.bearings[i] - bearing) <= PARAMS.wide_scan_bin / 2 + 1e-9
    return i


def test_bins_cover_the_field_of_view(det):
    w = det.scan(render(KINECT2_IR, MOUNT, [])).wide
    half_fov = math.degrees(math.atan2(KINECT2_IR.cx, KINECT2_IR.fx))
    assert w.bearings[0] <= -half_fov + 1 and w.bearings[-1] >= half_fov - 1
    assert np.all(np.diff(w.bearings) == pytest.approx(PARAMS.wide_scan_bin))
    assert w.origin == pytest.approx(ORIGIN)
    # Nothing is measured nearer than the camera's minimum range.
    assert np.all(w.near_range >= PARAMS.min_range - 1e-6)
    assert np.all(w.near_range < PARAMS.min_range * 1.3)


def test_box_at_known_bearing_and_range(det):
    # A box right of the centre line, its near face 1.5 m ahead of the reference point.
    box = Box(0.40, 0.80, 1.5, 1.8, 0.30)
    w = det.scan(render(KINECT2_IR, MOUNT, [box])).wide
    dx0, dx1, dy = box.x0 - ORIGIN[0], box.x1 - ORIGIN[0], box.y0 - ORIGIN[1]
    b0, b1 = math.degrees(math.atan2(dx0, dy)), math.degrees(math.atan2(dx1, dy))
    inside = (w.bearings > b0 + 0.5) & (w.bearings < b1 - 0.5)
    # The box's left side faces the camera too: its silhouette starts at the far left corner.
    b_side = math.degrees(math.atan2(dx0, box.y1 - ORIGIN[1]))
    outside = (w.bearings < b_side - 0.5) | (w.bearings > b1 + 0.5)
    assert inside.sum() >= 8
    # In each bin the face's surface: the range of the face at the hit's own bearing, which lies
    # within the bin.
    hb = w.hit_bearing[inside]
    assert np.all(np.abs(hb - w.bearings[inside]) <= PARAMS.wide_scan_bin / 2)
    np.testing.assert_allclose(w.hit_range[inside], dy / np.cos(np.radians(hb)), atol=0.003)
    assert np.all(np.isinf(w.hit_range[outside]))
    # Free up to the face's nearest point in the bin (its nearer edge) where the box is, far
    # beyond it elsewhere.
    near_edge = dy / np.cos(np.radians(np.abs(w.bearings[inside]) - 0.5))
    np.testing.assert_allclose(w.free_range[inside], near_edge, atol=0.01)
    assert np.all(w.free_range[inside] <= w.hit_range[inside])
    assert np.all(w.free_range[outside] > 3.0)
    # The hit points lie on the box: on the face, to the noise.
    off, fwd = w.hit_points()
    arc = 2.0 * math.radians(PARAMS.wide_scan_bin) / 2
    assert off.size == inside.sum() + np.count_nonzero(~inside & ~outside & np.isfinite(w.hit_range))
    assert np.all((off >= box.x0 - arc) & (off <= box.x1 + arc))
    assert np.all((fwd >= box.y0 - arc) & (fwd <= box.y1 + arc))
    face = (off > box.x0 + 0.05) & (off < box.x1 - 0.05)
    np.testing.assert_allclose(fwd[face], box.y0, atol=0.003)


def test_floor_only_is_free_and_never_hit(det):
    w = det.scan(render(KINECT2_IR, MOUNT, [], noise=0.004, seed=3)).wide
    assert np.all(np.isinf(w.hit_range))
    assert np.all(w.free_range > 2.0)


def test_invalid_depth_is_unknown_not_free(det):
    d = render(KINECT2_IR, MOUNT, [])
    d[:, KINECT2_IR.width // 2:] = np.nan  # the right half of the image sees nothing
    w = det.scan(d).wide
    right = w.bearings > 2.0
    left = w.bearings < -2.0
    assert np.all(w.free_range[right] == 0.0) and np.all(np.isinf(w.hit_range[right]))
    assert np.all(w.free_range[left] > 2.0)
    # Zeros (the Kinect's "no depth") and +inf are no measurement either, with a correction too.
    corrected = Detector.from_params(KINECT2_IR, PARAMS, DepthCorrection(-0.05, 0.0, 0.0, 0.0))
    for value in (0.0, np.inf):
        for detector in (det, corrected):
            w0 = detector.scan(np.full_like(d, value)).wide
            assert np.all(w0.free_range == 0.0) and np.all(np.isinf(w0.hit_range))


def test_above_the_band_is_not_a_hit_and_not_free(det):
    # A table top: from 0.40 m (above the 0.35 m band) up; the floor under it stays visible.
    w = det.scan(render(KINECT2_IR, MOUNT, [Box(-1.0, 1.0, 1.0, 1.6, 0.45, bottom=0.40)])).wide
    assert np.all(np.isinf(w.hit_range))
    assert np.all(w.free_range > 0.9)
    # A wall entirely above the band, with no floor visible under it: nothing known.
    d = render(KINECT2_IR, MOUNT, [Box(-3.0, 3.0, 1.0, 1.2, 3.0, bottom=0.40)], floor=False)
    w = det.scan(d).wide
    assert np.all(np.isinf(w.hit_range)) and np.all(w.free_range == 0.0)


def test_too_near_gives_no_hit(det):
    # A box 0.35 m in front of the camera: under the Kinect's minimum range, not measured.
    w = det.scan(render(KINECT2_IR, MOUNT, [Box(-1.0, 1.0, 0.25, 0.5, 0.30)])).wide
    assert np.all(np.isinf(w.hit_range))


def test_depth_correction_is_folded_in():
    corr = DepthCorrection(-0.02, 0.0, -0.03, 0.04)
    det_c = Detector.from_params(KINECT2_IR, PARAMS, corr)
    det = Detector.from_params(KINECT2_IR, PARAMS)
    raw = render(KINECT2_IR, MOUNT, [Box(-0.2, 0.3, 1.2, 1.5, 0.3)])
    corrected = (raw + corr.pixel_map(KINECT2_IR)).astype(np.float32)
    a, b = det_c.scan(raw).wide, det.scan(corrected).wide
    np.testing.assert_allclose(a.hit_range, b.hit_range, atol=2e-3)
    np.testing.assert_allclose(a.free_range, b.free_range, atol=2e-3)


def test_no_wide_scan_when_switched_off():
    det = Detector(KINECT2_IR, MOUNT, Detector.from_params(KINECT2_IR, PARAMS).envelope, wide_bin=None)
    assert det.scan(render(KINECT2_IR, MOUNT, [])).wide is None


# ---------------------------------------------------------------- the simulator's camera
@pytest.mark.parametrize("heading,bearing,distance", [(0.0, 0.0, 1.5), (30.0, 20.0, 2.0),
                                                      (-75.0, -28.0, 1.0), (170.0, 10.0, 3.0)])
@pytest.mark.parametrize("noisy", [False, True])
def test_simulated_cylinder_in_the_right_bin_at_the_right_range(det, heading, bearing, distance, noisy):
    pose = Pose(0.4, -0.3, heading)
    radius = 0.10
    # Centre of the cylinder at `distance` from the camera's floor point along `bearing`.
    cx, cy = rover_to_mission(pose.x, pose.y, pose.heading,
                              ORIGIN[0] + (distance + radius) * math.sin(math.radians(bearing)),
                              ORIGIN[1] + (distance + radius) * math.cos(math.radians(bearing)))
    cyl = Cylinder(center=(cx, cy), height=0.5, radius=radius)
    r = DepthRenderer(MOUNT, np.random.default_rng(1))
    w = det.scan(r.render(pose, [(cyl, cyl.center)], noise_index=2, noisy=noisy)).wide
    i = _bin(w, bearing)
    # Noisy: the nearest of many pixels, each with the simulator's sigma 1.5 mm + 1.5 mm/m^2.
    tol = 0.01 + (4 * (0.0015 + 0.0015 * distance ** 2) if noisy else 0.0)
    assert w.hit_range[i] == pytest.approx(distance, abs=tol)
    half = math.degrees(math.asin(radius / (distance + radius))) + PARAMS.wide_scan_bin
    far = np.abs(w.bearings - bearing) > half
    assert np.all(np.isinf(w.hit_range[far]))
    assert np.all(w.free_range[far & (np.abs(w.bearings) < 30)] > distance)


def test_simulated_floor_only_and_blind(det):
    r = DepthRenderer(MOUNT, np.random.default_rng(2))
    for k in range(r.bank_size):
        w = det.scan(r.render(Pose(0.0, 0.0, 12.0), [], noise_index=k)).wide
        assert np.all(np.isinf(w.hit_range))
        assert np.all(w.free_range > 0.0)
    blind = np.full((KINECT2_IR.height, KINECT2_IR.width), np.nan, np.float32)
    w = det.scan(blind).wide
    assert np.all(w.free_range == 0.0) and np.all(np.isinf(w.hit_range))


def test_simulated_box_edge_on(det):
    # A box turned 45 deg: its nearest point is the corner pointing at the camera.
    pose = Pose(0.0, 0.0, 0.0)
    half_diag = 0.2 * math.sqrt(2) / 2
    box = SimBox(center=(ORIGIN[0], ORIGIN[1] + 1.5 + half_diag), height=0.3, size=(0.2, 0.2), yaw=45.0)
    r = DepthRenderer(MOUNT, np.random.default_rng(0))
    w = det.scan(r.render(pose, [(box, box.center)], noisy=False)).wide
    # The corner's bin holds both faces as they recede from it (the bin is 2.6 cm wide there):
    # their mean lies a little behind the corner, never in front of it.
    assert 1.5 - 0.002 <= float(np.min(w.hit_range)) <= 1.5 + 0.015
    assert abs(w.bearings[int(np.argmin(w.hit_range))]) <= 1.0


# ---------------------------------------------------------------- organized clouds
@pytest.mark.parametrize("corrected", [False, True])
def test_cloud_gives_the_same_wide_scan(corrected):
    from aroa_bt.perception.detector import pixel_rays

    corr = DepthCorrection(-0.02, 0.0, -0.03, 0.04) if corrected else None
    det = Detector.from_params(KINECT2_IR, PARAMS, corr)
    depth = render(KINECT2_IR, MOUNT, [Box(0.40, 0.80, 1.5, 1.8, 0.30), Box(-0.9, -0.5, 0.9, 1.1, 0.2)],
                   noise=0.003, seed=5)
    depth[100:200, 300:400] = np.nan
    xn, yn = pixel_rays(KINECT2_IR)
    cloud = np.stack([xn * depth, yn * depth, depth], axis=-1).astype(np.float32)
    a, b = det.scan(depth).wide, det.scan_points(cloud).wide
    np.testing.assert_array_equal(np.isinf(a.hit_range), np.isinf(b.hit_range))
    finite = np.isfinite(a.hit_range)
    # The cloud's ranges are rounded down to 5 mm: nearer, never farther.
    assert np.all(b.hit_range[finite] <= a.hit_range[finite] + 1e-4)
    np.testing.assert_allclose(b.hit_range[finite], a.hit_range[finite], atol=0.0051)
    np.testing.assert_allclose(b.free_range, a.free_range, atol=0.0051)
    assert np.all(b.free_range <= a.free_range + 1e-4)


@pytest.mark.parametrize("distance", [1.0, 2.0, 3.0, 4.0])
@pytest.mark.parametrize("slant", [0.0, 30.0, 60.0])
def test_the_hits_of_a_noisy_wall_lie_on_it(det, distance, slant):
    """A wall ``distance`` ahead, turned by ``slant``, in the simulator's noisy frames (flying
    pixels too): the hit points lie on its face to a few mm, at every range. The nearest pixel
    of each bin, the hit before, lay 1 cm short at 1 m and 6 cm at 4 m (the nearest of a hundred
    depths with the noise's sigma), more the farther: the map and the matches were drawn in."""
    r = DepthRenderer(MOUNT, np.random.default_rng(1), flying_pixels=True)
    b = np.array([[math.cos(math.radians(slant)), math.sin(math.radians(slant))],
                  [-math.sin(math.radians(slant)), math.cos(math.radians(slant))]])  # the box's frame -> mission
    centre = np.array([0.0, distance]) + b @ np.array([0.0, 0.05])
    wall = SimBox(center=(float(centre[0]), float(centre[1])), size=(12.0, 0.1), height=1.0, yaw=slant)
    offsets = []
    for k in range(4):
        off, fwd = det.scan(r.render(Pose(0.0, 0.0, 0.0), [(wall, wall.center)], noise_index=k)).wide.hit_points()
        local = (np.stack([off, fwd], axis=1) - centre) @ b  # rows: points in the box's frame
        offsets.append(local[np.abs(local[:, 0]) < 5.5, 1] + 0.05)  # + behind the face, - in front
    d = np.concatenate(offsets)
    assert d.size > 100
    assert abs(float(np.median(d))) < 0.003
    assert float(np.percentile(np.abs(d), 90)) < 0.012
