"""The depth calibrations on real frames: what they must refuse, and agreement with PCL."""

from __future__ import annotations

import numpy as np
import pytest

from aroa_bt.calibration.mount import fit_mount
from aroa_bt.calibration.planes import ransac_plane
from aroa_bt.perception.camera_model import CameraModel, save_camera_model
from calib_cli import run
from calib_data import DATA

TUM = DATA / "depth_tum_kinect1" / "TUM_depth.png"
PCL = DATA / "depth_pcl_openni"
PCL_DEPTH = PCL / "frame_20121214T142255.814212_depth.tiff"
PCL_CLOUD = PCL / "frame_20121214T142255.814212.pcd"


def _need(*paths):
    for p in paths:
        if not p.is_file():
            pytest.skip(f"shared real data absent: {p}")


def test_an_office_is_not_a_flat_wall(tmp_path, capsys):
    """A real Kinect frame of an office given as a calibration wall is refused, nothing written."""
    _need(TUM)
    cam = tmp_path / "tum.yaml"
    save_camera_model(CameraModel(640, 480, 525.0, 525.0, 319.5, 239.5), cam)
    out = tmp_path / "depth.yaml"
    code = run(["calibrate", "depth", str(TUM), str(TUM), "--distances", "2", "2", "--camera", str(cam),
                "--depth-scale", "0.0002", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "TUM_depth.png" in err and "not flat" in err
    assert not out.exists()


def test_dominant_plane_matches_pcls_own_cloud():
    """The plane found from PCL's depth TIFF (back-projected here) is the plane of the organized
    cloud PCL built from the same frame."""
    _need(PCL_DEPTH, PCL_CLOUD)
    from aroa_bt.drivers.frame_readers import read_depth_file
    from aroa_bt.perception.pointcloud import read_pcd

    cam = CameraModel(640, 480, 525.0, 525.0, 320.0, 240.0)
    result = fit_mount([read_depth_file(PCL_DEPTH, 0.001)], cam)
    cloud = read_pcd(PCL_CLOUD).reshape(-1, 3).astype(np.float64)
    cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
    plane, inliers = ransac_plane(cloud, 0.02)
    plane = plane.facing_origin()
    assert inliers.mean() > 0.5
    angle = np.degrees(np.arccos(np.clip(plane.normal @ result.plane.normal, -1, 1)))
    assert angle < 0.2
    assert abs(plane.offset - result.height) < 0.003
