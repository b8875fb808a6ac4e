"""Camera mount from synthetic frames of the floor seen from a known mount."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

import calib_synth as S
from aroa_bt.calibration.mount import fit_mount
from aroa_bt.core.errors import InputError
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR, CameraModel, save_camera_model
from aroa_bt.perception.geometry import Mount
from calib_cli import run

MOUNT = Mount(height=0.27, pitch=14.0, roll=-2.5)


def _cluttered_floor(camera=KINECT2_IR, mount=MOUNT, seed=0):
    """The floor with a wall 3 m ahead filling the top of the view and a box on the floor."""
    depth = S.floor_depth(camera, mount, noise=0.004, seed=seed)
    depth[:60, :] = 3.0
    depth[250:300, 300:380] = np.minimum(depth[250:300, 300:380], 0.9)
    return depth


@pytest.mark.parametrize("mount", [MOUNT, Mount(height=0.45, pitch=30.0, roll=6.0), Mount(height=0.2, pitch=0.0, roll=0.0)])
def test_height_pitch_and_roll_are_recovered(mount):
    frames = [_cluttered_floor(mount=mount, seed=i) for i in range(2)]
    r = fit_mount(frames, KINECT2_IR)
    assert abs(r.height - mount.height) < 0.01
    assert abs(r.pitch - mount.pitch) < 0.5
    assert abs(r.roll - mount.roll) < 0.5
    assert r.rms < 0.01


def test_with_the_kinects_distortion():
    cam = CameraModel(512, 424, 364.967, 365.517, 257.188, 210.766, (0.131, -0.565, -0.0008, 0.0009, 0.745))
    r = fit_mount([_cluttered_floor(camera=cam)], cam)
    assert abs(r.height - MOUNT.height) < 0.01 and abs(r.pitch - MOUNT.pitch) < 0.5 and abs(r.roll - MOUNT.roll) < 0.5


def test_the_synthetic_floor_follows_the_mount_conventions():
    """Independent of the fit: looking down shows more floor; rolling clockwise (seen from behind)
    tips the camera's right side down, so the floor reaches higher on the image's right."""
    def first_floor_row(depth, col):
        rows = np.flatnonzero(depth[:, col] > 0)
        return rows[0]

    level = S.floor_depth(KINECT2_IR, Mount(height=0.25, pitch=0.0, roll=0.0))
    down = S.floor_depth(KINECT2_IR, Mount(height=0.25, pitch=15.0, roll=0.0))
    assert first_floor_row(down, 256) < first_floor_row(level, 256)
    rolled = S.floor_depth(KINECT2_IR, Mount(height=0.25, pitch=15.0, roll=5.0))
    assert first_floor_row(rolled, 500) < first_floor_row(rolled, 10)


def test_command_writes_a_params_block(tmp_path, capsys):
    paths = []
    for i in range(2):
        p = tmp_path / f"floor{i}.npy"
        np.save(p, _cluttered_floor(seed=i))
        paths.append(str(p))
    cam = tmp_path / "ir.yaml"
    save_camera_model(KINECT2_IR, cam, format="iai")
    out = tmp_path / "mount.yaml"
    assert run(["calibrate", "mount", *paths, "--camera", str(cam), "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert abs(report["camera_height"] - MOUNT.height) < 0.01
    block = yaml.safe_load(out.read_text())["params"]
    assert set(block) == {"camera_height", "camera_pitch", "camera_roll"}
    p = Params.from_mapping(block)  # a mission accepts it as it is
    assert abs(p.camera_pitch - MOUNT.pitch) < 0.5 and abs(p.camera_roll - MOUNT.roll) < 0.5


def _bad(tmp_path, frames):
    paths = []
    for i, f in enumerate(frames):
        p = tmp_path / f"f{i}.npy"
        np.save(p, f)
        paths.append(str(p))
    out = tmp_path / "mount.yaml"
    code = run(["calibrate", "mount", *paths, "--out", str(out)])
    assert not out.exists()
    return code


def test_a_wall_is_not_a_floor(tmp_path, capsys):
    assert _bad(tmp_path, [S.wall_depth(KINECT2_IR, 1.2)]) == 2
    assert "not the floor" in capsys.readouterr().err


def test_a_frame_without_depth_is_refused(tmp_path, capsys):
    assert _bad(tmp_path, [np.full((424, 512), np.nan, np.float32)]) == 2
    assert "have depth" in capsys.readouterr().err


def test_clutter_hiding_the_floor_is_refused(tmp_path, capsys):
    depth = S.floor_depth(KINECT2_IR, MOUNT)
    rng = np.random.default_rng(3)
    depth = np.where(rng.random(depth.shape) < 0.8, rng.uniform(0.5, 4.0, depth.shape), depth).astype(np.float32)
    assert _bad(tmp_path, [depth]) == 2
    assert "no floor" in capsys.readouterr().err


def test_a_mount_outside_the_parameter_ranges_is_refused():
    # Pitched 70 deg down: steeper than the parameter schema allows (60 deg).
    frames = [S.floor_depth(KINECT2_IR, Mount(height=0.25, pitch=70.0, roll=0.0))]
    with pytest.raises(InputError, match="params.camera_pitch: the measured mount .* expected <= 60"):
        fit_mount(frames, KINECT2_IR)
