"""Depth bias: synthetic wall frames with a known bias and drift, through the fit and the CLI."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

import calib_synth as S
from aroa_bt.calibration.depth_bias import FLAT_TOLERANCE, fit_depth_bias
from aroa_bt.core.errors import InputError
from aroa_bt.perception.camera_model import KINECT2_IR, save_camera_model
from aroa_bt.perception.depth_correction import load_depth_correction
from calib_cli import run

# What the camera adds to the true depth: the thesis's order of magnitude (SPEC 8).
BIAS = (0.024, -0.012, 0.03)
DISTANCES = (0.8, 1.5, 2.5)


def _frames(camera=KINECT2_IR, noise=0.003):
    return [S.wall_depth(camera, d, BIAS, noise=noise, seed=i) for i, d in enumerate(DISTANCES)]


def test_bias_and_drift_are_recovered():
    r = fit_depth_bias(_frames(), DISTANCES, KINECT2_IR)
    c = r.correction
    # The correction undoes the bias.
    assert abs(c.a + BIAS[0]) < 0.002 and abs(c.b + BIAS[1]) < 0.002 and abs(c.c + BIAS[2]) < 0.002
    assert r.rms == pytest.approx(0.003, rel=0.05)  # what is left is the noise
    assert r.rms_before > 0.02
    assert all(f < FLAT_TOLERANCE for f in r.flatness)
    # Applying it to a new frame gives the true distance.
    corrected = c.apply(S.wall_depth(KINECT2_IR, 2.0, BIAS))
    assert np.nanmax(np.abs(corrected - 2.0)) < 0.002


def test_a_camera_with_distortion_is_handled():
    from aroa_bt.perception.camera_model import CameraModel

    cam = CameraModel(512, 424, 364.967, 365.517, 257.188, 210.766, (0.131, -0.565, -0.0008, 0.0009, 0.745))
    r = fit_depth_bias(_frames(cam), DISTANCES, cam)
    assert abs(r.correction.c + BIAS[2]) < 0.002


def _write_png_mm(path, depth):
    mm = np.where(np.isfinite(depth), np.round(depth * 1000), 0).astype(np.uint16)
    assert cv2.imwrite(str(path), mm)


def test_command_writes_the_correction(tmp_path, capsys):
    paths = []
    for i, f in enumerate(_frames()):
        p = tmp_path / f"wall{i}.png"
        _write_png_mm(p, f)
        paths.append(str(p))
    cam = tmp_path / "ir.yaml"
    save_camera_model(KINECT2_IR, cam)
    out = tmp_path / "depth.yaml"
    code = run(["calibrate", "depth", *paths, "--distances", *map(str, DISTANCES), "--camera", str(cam),
                "--depth-scale", "0.001", "--out", str(out), "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert {"a", "b", "c", "rms", "max"} <= set(report)
    c = load_depth_correction(out)
    assert abs(c.a + BIAS[0]) < 0.002 and abs(c.b + BIAS[1]) < 0.002 and abs(c.c + BIAS[2]) < 0.002
    assert report["max"] < 0.03


def test_frames_as_numpy_arrays_and_the_default_camera(tmp_path, capsys):
    paths = []
    for i, f in enumerate(_frames(noise=0.0)):
        p = tmp_path / f"wall{i}.npy"
        np.save(p, f)
        paths.append(str(p))
    assert run(["calibrate", "depth", *paths, "--distances", *map(str, DISTANCES)]) == 0
    text = capsys.readouterr().out
    assert "RMS" in text and "wall0.npy" in text


def _bad(tmp_path, frames, distances, extra=()):
    paths = []
    for i, f in enumerate(frames):
        p = tmp_path / f"f{i}.npy"
        np.save(p, f)
        paths.append(str(p))
    out = tmp_path / "depth.yaml"
    code = run(["calibrate", "depth", *paths, "--distances", *map(str, distances), "--out", str(out), *extra])
    assert not out.exists()
    return code


def test_counts_that_differ_are_refused(tmp_path, capsys):
    assert _bad(tmp_path, _frames(), DISTANCES[:2]) == 2
    assert "3 frames, 2 distances" in capsys.readouterr().err


def test_too_few_frames_are_refused(tmp_path, capsys):
    assert _bad(tmp_path, _frames()[:1], DISTANCES[:1]) == 2
    assert "at least 2 frames" in capsys.readouterr().err


def test_a_wall_that_is_not_flat_is_refused(tmp_path, capsys):
    frames = _frames()
    frames[1][150:300, 180:340] -= 0.4  # a box in front of the wall
    assert _bad(tmp_path, frames, DISTANCES) == 2
    err = capsys.readouterr().err
    assert "f1.npy" in err and "not flat" in err


def test_a_wall_seen_at_a_slant_is_refused(tmp_path, capsys):
    frames = _frames()
    r = S.rays(KINECT2_IR)
    n = np.array([np.sin(np.radians(20)), 0.0, np.cos(np.radians(20))])
    frames[0] = (1.0 / (r @ n)).astype(np.float32)  # a plane turned 20 deg about the vertical
    assert _bad(tmp_path, frames, DISTANCES) == 2
    assert "turned 20.0 deg" in capsys.readouterr().err


def test_an_empty_frame_is_refused(tmp_path, capsys):
    frames = _frames()
    frames[2][:] = np.nan
    assert _bad(tmp_path, frames, DISTANCES) == 2
    assert "have depth" in capsys.readouterr().err


def test_a_frame_of_another_camera_is_refused(tmp_path, capsys):
    frames = _frames()
    frames[0] = frames[0][:240, :320].copy()
    assert _bad(tmp_path, frames, DISTANCES) == 2
    assert "frame is 320x240 but the camera is 512x424" in capsys.readouterr().err


def test_a_distance_must_be_positive():
    with pytest.raises(InputError, match="--distances"):
        fit_depth_bias(_frames(), (0.8, -1.0, 2.5), KINECT2_IR)


def test_zero_depth_pixels_are_left_out_of_the_fit():
    # Sensors write 0 for "no reading": those pixels must not be fitted as an error of D - 0.
    frames = _frames()
    for f in frames:
        f[:40, :] = 0.0
    r = fit_depth_bias(frames, DISTANCES, KINECT2_IR)
    c = r.correction
    assert abs(c.a + BIAS[0]) < 0.002 and abs(c.b + BIAS[1]) < 0.002 and abs(c.c + BIAS[2]) < 0.002
    assert r.rms == pytest.approx(0.003, rel=0.05)
    assert r.n_points == sum(int(np.count_nonzero(np.isfinite(f) & (f > 0))) for f in frames)
