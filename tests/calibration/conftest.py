"""Shared data for the calibration tests: the real sample photos and rendered chessboards."""

from __future__ import annotations

from pathlib import Path

import cv2
import pytest

import calib_synth as S
from calib_data import BOARD, OPENCV_BOARDS


@pytest.fixture(scope="session")
def opencv_images() -> list[Path]:
    files = sorted(OPENCV_BOARDS.glob("left*.jpg"))
    if len(files) != 13:
        pytest.skip(f"OpenCV's sample chessboard photos are not in {OPENCV_BOARDS} (shared data absent)")
    return files


@pytest.fixture(scope="session")
def true_camera() -> S.TrueCamera:
    return S.camera()


@pytest.fixture(scope="session")
def synthetic_views(tmp_path_factory, true_camera):
    """27 rendered pictures of BOARD, written as PNG, with their true poses."""
    folder = tmp_path_factory.mktemp("boards")
    poses = S.random_poses(true_camera, BOARD, 27, seed=2, dist_range=(0.3, 0.55))
    paths = []
    for i, (rvec, tvec) in enumerate(poses):
        p = folder / f"view{i:02d}.png"
        cv2.imwrite(str(p), S.render_board(true_camera, BOARD, rvec, tvec, seed=i))
        paths.append(p)
    return paths, poses
