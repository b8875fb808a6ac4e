"""``aroa detect`` on recorded frames: summary, JSON, plot and input errors."""

from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import pytest

from aroa_bt.app.commands import detect
from aroa_bt.core.errors import InputError
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR
from aroa_bt.perception.geometry import Mount
from perception_synth import Box, render


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    detect.register(parser.add_subparsers())
    args = parser.parse_args(["detect", *argv])
    return args.func(args)


@pytest.fixture
def box_frame(tmp_path):
    """A Kinect v2 frame: a box 1.2 m ahead, right of centre."""
    depth = render(KINECT2_IR, Mount.from_params(Params()), [Box(0.02, 0.2, 1.2, 1.5, 0.3)])
    path = tmp_path / "box.npy"
    np.save(path, depth)
    return path


def test_json_result(box_frame, capsys):
    assert run([str(box_frame), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["obstacle"] is True and out["blind"] is False
    assert out["nearest_m"] == pytest.approx(1.2, abs=0.01)
    assert out["nearest_offset_m"] > 0
    assert out["turn"] == "LEFT"
    for key in ("valid_fraction", "weight_left", "weight_right"):
        assert key in out
    assert out["weight_right"] > out["weight_left"] == 1.0


def test_detection_depth_and_mission_params(box_frame, tmp_path, capsys):
    assert run([str(box_frame), "--json", "--depth", "1.0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["obstacle"] is False and out["nearest_m"] is None and out["turn"] is None
    # The mission's mount is used: the frame (taken 0.25 m above the floor) read as if the camera
    # were 1.0 m high puts everything it sees 0.75 m higher, above the envelope's top.
    mission = tmp_path / "m.yaml"
    mission.write_text("waypoints: [[0, 1]]\nparams:\n  camera_height: 1.0\n")
    assert run([str(box_frame), "--json", "--mission", str(mission)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["obstacle"] is False


def test_summary_and_plot(box_frame, tmp_path, capsys):
    png = tmp_path / "plot.png"
    assert run([str(box_frame), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "nearest 1.20" in text and "turn LEFT" in text
    img = cv2.imread(str(png))
    assert img is not None and img.shape[0] == 424 and img.shape[1] > 512
    # The hits are drawn in magenta on the depth image.
    assert np.count_nonzero(np.all(img[:, :512] == (255, 0, 255), axis=-1)) > 100


def test_errors_are_input_errors(box_frame, tmp_path):
    bad = tmp_path / "m.yaml"
    bad.write_text("waypoints: [[0, 1]]\nparams:\n  camera_hieght: 0.3\n")
    with pytest.raises(InputError) as e:
        run([str(box_frame), "--mission", str(bad)])
    assert e.value.key == "params.camera_hieght"
    big = tmp_path / "vga.npy"
    np.save(big, np.ones((480, 640), np.float32))
    with pytest.raises(InputError, match="--camera"):
        run([str(big)])
    with pytest.raises(InputError, match="not found"):
        run([str(tmp_path / "missing.png")])


def test_real_pcd_and_tiff(data_file, tmp_path, capsys):
    cam = tmp_path / "openni.yaml"
    cam.write_text("model: pinhole\nwidth: 640\nheight: 480\nfx: 525\nfy: 525\ncx: 320\ncy: 240\n")
    stem = "frame_20121214T142255.814212"
    outs = []
    for name in (stem + ".pcd", stem + "_depth.tiff"):
        png = tmp_path / (name + ".png")
        assert run([str(data_file("depth_pcl_openni", name)), "--camera", str(cam), "--json",
                    "--plot", str(png)]) == 0
        outs.append(json.loads(capsys.readouterr().out))
        img = cv2.imread(str(png))
        assert img.shape[0] == 480 and np.all(img[:, :640] == (255, 0, 255), axis=-1).sum() > 1000
    assert outs[0]["nearest_m"] == pytest.approx(outs[1]["nearest_m"], abs=1e-3)
    assert outs[0]["turn"] == outs[1]["turn"]


def test_mission_camera_calibration_is_used(tmp_path, capsys):
    """A 640x480 frame and a mission whose camera section names its calibration file."""
    from aroa_bt.perception.camera_model import CameraModel, save_camera_model

    cam = CameraModel(640, 480, 525.0, 525.0, 319.5, 239.5)
    save_camera_model(cam, tmp_path / "vga.yaml")
    mount = Mount.from_params(Params())
    np.save(tmp_path / "f.npy", render(cam, mount, [Box(-0.3, -0.05, 2.0, 2.2, 0.3)]))
    mission = tmp_path / "m.yaml"
    mission.write_text("waypoints: [[0, 1]]\nrover: {driver: arduino, port: /dev/ttyUSB0}\ncamera:\n  driver: replay\n  source: frames\n  calibration: vga.yaml\n")
    assert run([str(tmp_path / "f.npy"), "--mission", str(mission), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["nearest_m"] == pytest.approx(2.0, abs=0.01) and out["turn"] == "RIGHT"
