"""Stereo extrinsics between two rendered cameras with a known rotation and translation."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

import calib_synth as S
from calib_cli import run as _run
from aroa_bt.calibration.stereo import calibrate_pairs, load_stereo, save_stereo
from aroa_bt.core.errors import InputError
from aroa_bt.perception.camera_model import save_camera_model
from calib_data import BOARD

# The colour camera about 5 cm beside the IR camera, turned slightly (a Kinect v2 is similar).
R_TRUE = cv2.Rodrigues(np.array([0.01, -0.02, 0.005]))[0]
T_TRUE = np.array([-0.052, 0.0015, 0.002])


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    left = S.camera()
    right = S.camera(width=640, height=480, fx=600.0, fy=598.0, cx=330.0, cy=245.0,
                     dist=(0.05, -0.1, 0.0005, 0.0, 0.02))
    folder = tmp_path_factory.mktemp("stereo")
    outline = S.board_outline(BOARD)
    pairs = []
    for i, (rvec, tvec) in enumerate(S.random_poses(left, BOARD, 20, seed=5, dist_range=(0.4, 0.6),
                                                    max_tilt_deg=30, anchors=[(0, 0)])):
        rb = cv2.Rodrigues(rvec)[0]
        rvec_r = cv2.Rodrigues(R_TRUE @ rb)[0].ravel()
        tvec_r = R_TRUE @ tvec + T_TRUE
        if not S.in_view(right, outline, rvec_r, tvec_r, border=3):
            continue
        a, b = folder / f"ir{i:02d}.png", folder / f"colour{i:02d}.png"
        cv2.imwrite(str(a), S.render_board(left, BOARD, rvec, tvec, seed=i))
        cv2.imwrite(str(b), S.render_board(right, BOARD, rvec_r, tvec_r, seed=100 + i))
        pairs.append((a, b))
        if len(pairs) == 8:
            break
    assert len(pairs) >= 6
    la, ra = folder / "left.yaml", folder / "right.yaml"
    save_camera_model(left.model, la)
    save_camera_model(right.model, ra)
    return left, right, pairs, la, ra


def _angle_deg(r: np.ndarray) -> float:
    return math.degrees(np.linalg.norm(cv2.Rodrigues(r)[0]))


def test_rotation_and_translation_are_recovered(rig):
    left, right, pairs, _, _ = rig
    res = calibrate_pairs([(str(a), str(b)) for a, b in pairs], BOARD, left.model, right.model)
    assert len(res.used) == len(pairs)
    assert _angle_deg(res.rotation @ R_TRUE.T) < 0.05
    assert np.abs(res.translation - T_TRUE).max() < 0.001
    assert res.rms < 0.2


def test_command_writes_both_formats(rig, tmp_path, capsys):
    _, _, pairs, la, ra = rig
    flat = [str(p) for pair in pairs for p in pair]
    for fmt in ("aroa", "iai"):
        out = tmp_path / f"pose_{fmt}.yaml"
        code = _run(["calibrate", "stereo", "--left-camera", str(la), "--right-camera", str(ra), "--pairs",
                     *flat, "--board", "9x6", "--square", "0.025", "--out", str(out), "--format", fmt])
        assert code == 0
        r, t = load_stereo(out)
        assert _angle_deg(r @ R_TRUE.T) < 0.05 and np.abs(t - T_TRUE).max() < 0.001
    assert "translation" in capsys.readouterr().out


def test_odd_pair_list_and_missing_boards_write_nothing(rig, tmp_path):
    _, _, pairs, la, ra = rig
    out = tmp_path / "pose.yaml"
    base = ["calibrate", "stereo", "--left-camera", str(la), "--right-camera", str(ra), "--board", "9x6",
            "--square", "0.025", "--out", str(out), "--pairs"]
    assert _run(base + [str(pairs[0][0]), str(pairs[0][1]), str(pairs[1][0])]) == 2
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    assert _run(base + [str(pairs[0][0]), str(blank), str(blank), str(pairs[1][1])]) == 2
    assert not out.exists()


def test_pairs_with_a_board_in_one_picture_only_are_rejected(rig, tmp_path):
    left, right, pairs, _, _ = rig
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    use = [(str(a), str(b)) for a, b in pairs] + [(str(pairs[0][0]), str(blank))]
    res = calibrate_pairs(use, BOARD, left.model, right.model)
    assert len(res.used) == len(pairs) and len(res.rejected) == 1
    assert "no 9x6 board found in blank.png" in res.rejected[0][1]
    with pytest.raises(InputError, match="only 0 pair"):
        calibrate_pairs([(str(blank), str(blank))], BOARD, left.model, right.model)


def test_save_rejects_an_unknown_format(rig, tmp_path):
    left, right, pairs, _, _ = rig
    res = calibrate_pairs([(str(a), str(b)) for a, b in pairs[:3]], BOARD, left.model, right.model)
    with pytest.raises(ValueError):
        save_stereo(res, tmp_path / "x.yaml", format="json")


def test_malformed_or_missing_stereo_file_is_an_input_error(tmp_path):
    bad = tmp_path / "stereo.yaml"
    bad.write_text("%YAML:1.0\n---\nrotation: [1, 2\n  translation: : ]\n")
    with pytest.raises(InputError) as e:
        load_stereo(bad)
    assert e.value.file == str(bad)
    with pytest.raises(InputError) as e:
        load_stereo(tmp_path / "missing.yaml")
    assert e.value.file == str(tmp_path / "missing.yaml")
