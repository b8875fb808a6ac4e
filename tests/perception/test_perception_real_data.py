"""The perception code against real recorded data (../shared/data, see its SOURCES.md)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from aroa_bt.drivers.frame_readers import read_depth_file
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import CameraModel, load_camera_model
from aroa_bt.perception.depth_correction import load_depth_correction
from aroa_bt.perception.detector import Detector, pixel_rays
from aroa_bt.perception.pointcloud import read_pcd

PCL = "depth_pcl_openni"
PCL_STEM = "frame_20121214T142255.814212"


def openni_camera(xml_path) -> tuple[CameraModel, float]:
    """The depth intrinsics and z factor from the grabber's XML (two top-level elements, <rgb>
    and <depth>, after the declaration: wrapped in one root to parse)."""
    root = ET.fromstring("<r>" + xml_path.read_text().split("?>", 1)[1] + "</r>")
    depth = root.find("depth")

    def get(key: str) -> float:
        return float(depth.find(key).text)

    cam = CameraModel(640, 480, get("focal_length_x"), get("focal_length_y"),
                      get("principal_point_x"), get("principal_point_y"))
    return cam, get("z_multiplication_factor")


def test_openni_tiff_back_projects_to_pcls_cloud(data_file):
    xml = data_file(PCL, PCL_STEM + ".xml")
    cam, zf = openni_camera(xml)
    assert (cam.fx, cam.fy, cam.cx, cam.cy, zf) == (525, 525, 320, 240, 0.001)
    depth = read_depth_file(data_file(PCL, PCL_STEM + "_depth.tiff"), zf)
    cloud = read_pcd(data_file(PCL, PCL_STEM + ".pcd"))
    assert cloud.shape == (480, 640, 3)
    xn, yn = pixel_rays(cam)
    ours = np.stack([xn * depth, yn * depth, depth], axis=-1)
    both = np.isfinite(depth) & np.isfinite(cloud[..., 2])
    # Both say the same pixels are valid, and most are.
    assert np.array_equal(np.isfinite(depth), np.isfinite(cloud[..., 2]))
    assert both.mean() > 0.8
    assert np.abs(ours[both] - cloud[both]).max() < 1e-4


def test_scan_of_the_tiff_and_of_the_cloud_agree(data_file):
    cam, zf = openni_camera(data_file(PCL, PCL_STEM + ".xml"))
    depth = read_depth_file(data_file(PCL, PCL_STEM + "_depth.tiff"), zf)
    cloud = read_pcd(data_file(PCL, PCL_STEM + ".pcd"))
    det = Detector.from_params(cam, Params())
    a, b = det.scan(depth), det.scan_points(cloud)
    assert np.array_equal(np.isfinite(a.column_nearest), np.isfinite(b.column_nearest))
    fin = np.isfinite(a.column_nearest)
    assert fin.any()
    np.testing.assert_allclose(a.column_nearest[fin], b.column_nearest[fin], atol=1e-3)
    assert a.valid_fraction == pytest.approx(b.valid_fraction, abs=1e-6)


def test_tum_office_frame_gives_a_plausible_scan(data_file):
    """The TUM frame (looked at with ``aroa detect --plot``): an office, a desk across the middle
    of the image about 2.0 m away, a chair in front of it on each side (left about 1.4-1.7 m,
    right about 1.75 m, both well off the image centre), the floor at the bottom, a shelf and a
    monitor above the desk. Read as if from the rover's level camera 0.25 m above the floor,
    the envelope's band of rays around the horizon meets the desk's front: with the rover's
    envelope (0.44 m wide) every column sees the desk at 1.95-2.1 m and no chair; widened to
    1.4 m it also sees both chairs, nearer than the desk, the nearest on the left, so the rover
    would turn right."""
    cam = CameraModel(640, 480, 525.0, 525.0, 319.5, 239.5)
    depth = read_depth_file(data_file("depth_tum_kinect1", "TUM_depth.png"), 1 / 5000)
    scan = Detector.from_params(cam, Params()).scan(depth)
    assert not scan.blind and scan.valid_fraction > 0.9
    assert np.isfinite(scan.column_nearest).all()
    assert np.all((scan.column_nearest > 1.95) & (scan.column_nearest < 2.1))
    a = scan.assess(4.5)
    assert a.obstacle and abs(a.nearest_offset_m) < 0.1
    assert not scan.assess(1.9).obstacle

    wide = Detector.from_params(cam, Params(robot_width=1.3)).scan(depth)
    off, near = wide.column_offsets, wide.column_nearest
    centre = np.abs(off) < 0.2
    assert np.all((near[centre] > 1.95) & (near[centre] < 2.1))
    assert near[off < -0.55].min() < 1.5                      # the left chair
    assert 1.6 < near[off > 0.4].min() < 1.85                 # the right chair
    w = wide.assess(4.5)
    assert w.nearest_offset_m < -0.5 and w.turn.value == "RIGHT"


def test_iai_kinect2_ir_calibration_loads(data_file):
    cam = load_camera_model(data_file("kinect2_calibration", "calib_ir.yaml"))
    assert (cam.width, cam.height) == (512, 424)
    assert cam.fx == pytest.approx(364.967, abs=1e-3)
    assert cam.fy == pytest.approx(365.517, abs=1e-3)
    assert cam.cx == pytest.approx(257.188, abs=1e-3)
    assert cam.cy == pytest.approx(210.766, abs=1e-3)
    assert len(cam.dist) == 5
    assert cam.dist[0] == pytest.approx(0.131306, abs=1e-6)


def test_iai_kinect2_depth_shift_loads(data_file):
    corr = load_depth_correction(data_file("kinect2_calibration", "calib_depth.yaml"))
    assert corr.shift_m * 1000 == pytest.approx(-23.75, abs=1e-3)
    assert (corr.a, corr.b, corr.c) == (0.0, 0.0, 0.0)


def _board_seen_through(cam: CameraModel, corners_cam: np.ndarray, depth_m: float,
                        background_m: float) -> np.ndarray:
    """Depth image of a flat board square to the optical axis, drawn by projecting its outline
    forward with OpenCV's distortion model (cv2.projectPoints), not with the Detector's rays."""
    import cv2

    outline = np.concatenate([np.linspace(a, b, 400) for a, b in zip(corners_cam, np.roll(corners_cam, -1, 0))])
    k = np.array([[cam.fx, 0.0, cam.cx], [0.0, cam.fy, cam.cy], [0.0, 0.0, 1.0]])
    uv, _ = cv2.projectPoints(outline, np.zeros(3), np.zeros(3), k, np.array(cam.dist))
    mask = np.zeros((cam.height, cam.width), np.uint8)
    cv2.fillPoly(mask, [np.round(uv.reshape(-1, 2) * 16).astype(np.int32)], 1, shift=4)
    return np.where(mask > 0, depth_m, background_m).astype(np.float32)


def test_real_calibration_undistorts_and_detects(data_file):
    """With the real Kinect v2 IR calibration, a board 1.2 m ahead whose left edge falls in the
    top-right corner of the image (where the Kinect's distortion is largest) is found with its
    edge where it is; the same frame read without the distortion puts the edge centimetres off."""
    from aroa_bt.perception.geometry import Mount

    cam = load_camera_model(data_file("kinect2_calibration", "calib_ir.yaml"))
    assert any(cam.dist)
    params = Params(robot_width=2.0, robot_height=1.0)  # an envelope that reaches the corner
    t = Mount.from_params(params).translation()         # level camera: rover = camera + t
    z, top, bottom = 1.2, 0.95, 0.85                    # board at camera depth z, from bottom to top
    x0, x1 = 0.62 * z, 1.0 * z                          # camera x of the board's left/right edges
    y0, y1 = t[2] - top, t[2] - bottom                  # camera y points down
    corners = np.array([[x0, y0, z], [x0, y1, z], [x1, y1, z], [x1, y0, z]])
    depth = _board_seen_through(cam, corners, z, 6.0)   # 6 m: a far wall beyond max_range
    rows, cols = np.flatnonzero((depth < 6).any(axis=1)), np.flatnonzero((depth < 6).any(axis=0))
    assert rows[0] == 0 and rows[-1] < 40 and cols[0] > 480  # the edge is in the corner
    edge = x0 + t[0]                                    # rover-frame lateral of the left edge

    def detected_edge(model: CameraModel) -> float:
        scan = Detector.from_params(model, params).scan(depth)
        hit = np.flatnonzero(np.isfinite(scan.column_nearest))
        np.testing.assert_allclose(scan.column_nearest[hit], z + t[1], atol=1e-5)
        width = scan.column_offsets[1] - scan.column_offsets[0]
        return float(scan.column_offsets[hit[0]] - width / 2)  # left side of the first column hit

    width = params.column_width
    assert abs(detected_edge(cam) - edge) <= width              # the column holding the edge
    assert detected_edge(cam.without_distortion()) - edge > 2.5 * width
