"""Intrinsics: OpenCV's real sample photos against its published calibration, and rendered
pictures against the camera that rendered them."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import calib_synth as S
from aroa_bt.calibration.chessboard import Board, detect_files, find_corners
from aroa_bt.calibration.intrinsics import calibrate_detections, calibrate_images
from aroa_bt.core.errors import InputError
from calib_data import BOARD

# OpenCV samples/data/left_intrinsics.yml: 13 views, flags = CALIB_FIX_ASPECT_RATIO.
PUBLISHED = {"fx": 535.916, "fy": 535.916, "cx": 342.283, "cy": 235.571}


def test_opencv_sample_photos_match_the_published_calibration(opencv_images):
    r = calibrate_images(opencv_images, Board.parse("9x6", 0.025), fix_aspect=True)
    assert len(r.used) == 13 and r.rejected == []
    m = r.model
    for key, want in PUBLISHED.items():
        got = getattr(m, key)
        assert abs(got / want - 1) < 0.005, f"{key} = {got:.3f}, published {want}"
    assert m.fx == m.fy
    assert r.rms < 0.45
    assert (m.width, m.height) == (640, 480)
    # The published distortion's effect at the image corners, about 50 px, is found too.
    truth = S.TrueCamera(640, 480, np.array([[535.916, 0, 342.283], [0, 535.916, 235.571], [0, 0, 1]]),
                         np.array([-0.26637, -0.038589, 0.0017832, -0.00028122, 0.23839]))
    assert S.projection_difference(truth, m, margin=40) < 2.0


def test_rendered_corners_are_found_where_the_camera_projects_them(true_camera, synthetic_views):
    paths, poses = synthetic_views
    worst = 0.0
    for p, (rvec, tvec) in zip(paths[:6], poses[:6]):
        found = find_corners(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE), BOARD)
        truth = S.true_corners(true_camera, BOARD, rvec, tvec)
        # The board is symmetric under a half turn: the detector may number it from either end.
        err = min(np.abs(found - truth).max(), np.abs(found[::-1] - truth).max())
        worst = max(worst, err)
    assert worst < 0.3


def test_synthetic_camera_is_recovered(true_camera, synthetic_views):
    paths, _ = synthetic_views
    r = calibrate_images(paths, BOARD)
    # OpenCV 4.6 (Debian bookworm's) misses two of the most oblique boards, near 50 deg; 5 finds all.
    missed = 2 if cv2.__version__.startswith("4.6.") else 0
    assert len(r.used) == len(paths) - missed and len(r.rejected) == missed
    m = r.model
    t = true_camera.model
    for key in ("fx", "fy", "cx", "cy"):
        assert abs(getattr(m, key) / getattr(t, key) - 1) < 0.005, key
    # The distortion's effect (distorted minus pinhole position of the same ray) across the
    # whole image, corners included, and the whole projection.
    assert S.distortion_difference(true_camera, m) < 0.2
    assert S.projection_difference(true_camera, m) < 0.5
    assert r.rms < 0.15


def _detections(paths):
    dets, rejected, size = detect_files(paths, BOARD)
    assert not rejected
    return dets, size


def test_options_fix_the_terms_they_name(synthetic_views):
    dets, size = _detections(synthetic_views[0][:11])  # views every supported OpenCV finds
    four = calibrate_detections(dets, BOARD, size, terms=4).model
    assert len(four.dist) == 5 and four.dist[4] == 0.0 and four.dist[2] != 0.0
    two = calibrate_detections(dets, BOARD, size, terms=2).model
    assert two.dist[2:] == (0.0, 0.0, 0.0) and two.dist[0] != 0.0
    fixed = calibrate_detections(dets, BOARD, size, fix_aspect=True).model
    assert fixed.fx == fixed.fy
    free = calibrate_detections(dets, BOARD, size).model
    assert free.fx != free.fy  # the rendered camera has fx 525, fy 520
    with pytest.raises(InputError, match="--terms"):
        calibrate_detections(dets, BOARD, size, terms=3)


def test_rejected_images_are_named_with_their_reason(tmp_path, synthetic_views):
    paths = list(synthetic_views[0][:5])
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), cv2.resize(cv2.imread(str(paths[0])), (320, 240)))
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"not an image")
    r = calibrate_images(paths + [blank, small, broken], BOARD)
    reasons = {p.split("/")[-1]: why for p, why in r.rejected}
    assert set(reasons) == {"blank.png", "small.png", "broken.png"}
    assert "no 9x6 board" in reasons["blank.png"]
    assert "different size 320x240" in reasons["small.png"]
    assert reasons["broken.png"] == "unreadable"
    assert len(r.used) == 5
    d = r.to_dict()
    assert d["rejected"] == ["blank.png", "small.png", "broken.png"]
    assert d["used"] == [p.name for p in paths]


def test_no_board_anywhere_is_an_input_error(tmp_path):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 200, np.uint8))
    with pytest.raises(InputError, match="no chessboard found in any image"):
        calibrate_images([blank, blank], BOARD)


def test_wrong_board_size_finds_nothing(synthetic_views):
    with pytest.raises(InputError, match="no chessboard found"):
        calibrate_images(synthetic_views[0][:3], Board(8, 6, 0.025))


def test_images_of_two_sizes_are_an_input_error(tmp_path, synthetic_views):
    a = synthetic_views[0][0]
    b = tmp_path / "b.png"
    cv2.imwrite(str(b), cv2.resize(cv2.imread(str(a)), (800, 600)))
    with pytest.raises(InputError, match="different sizes"):
        calibrate_images([a, b], BOARD)


@pytest.mark.parametrize("text", ["9by6", "9x", "1x6", "x6"])
def test_board_text_is_checked(text):
    with pytest.raises(InputError, match="--board"):
        Board.parse(text, 0.025)


def test_square_must_be_positive():
    with pytest.raises(InputError, match="--square"):
        Board.parse("9x6", 0.0)


def test_object_points_follow_the_detector_order():
    b = Board(4, 3, 0.1)
    pts = b.object_points()
    assert pts.shape == (12, 3)
    assert np.allclose(pts[1], [0.1, 0, 0]) and np.allclose(pts[4], [0, 0.1, 0])


def test_16_bit_ir_pictures_are_stretched_for_the_detector(true_camera, synthetic_views):
    """The Kinect's IR images are 16-bit and dark: the board is still found, at the same corners."""
    paths, poses = synthetic_views
    img8 = cv2.imread(str(paths[0]), cv2.IMREAD_GRAYSCALE)
    img16 = (img8.astype(np.uint16) * 12 + 300).astype(np.uint16)
    a, b = find_corners(img8, BOARD), find_corners(img16, BOARD)
    assert b is not None and np.abs(a - b).max() < 0.05
