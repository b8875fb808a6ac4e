"""The replay camera and `aroa detect` on ROS 1 bags, ROS 2 bags (sqlite3 and MCAP storage) and
MCAP files: the same scans as the same frames saved as .npy; bad input is exit 2 naming file and topic."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aroa_bt.cli import main as aroa
from aroa_bt.core.clock import ManualClock
from aroa_bt.drivers.recordings import open_depth_recording
from aroa_bt.drivers.replay import ReplayCamera
from aroa_bt.core.errors import InputError
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR
from aroa_bt.perception.detector import Detector
from formats_bags import (CAMERA, DEPTH_TOPIC, INFO_TOPIC, as_metres, frames, write_foxglove_mcap,
                          write_ros1_bag, write_ros2_bag)

PARAMS = Params()


def _scans(source, model=None, topic=None):
    cam = ReplayCamera(source, ManualClock(), model, step=True, topic=topic)
    det = Detector.from_params(cam.model, PARAMS)
    out = []
    while cam.advance():
        f = cam.latest()
        out.append(det.scan(f.depth, stamp=0.0, seq=f.seq))
    return cam, out


def _same(a, b) -> None:
    assert len(a) == len(b) > 0
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.column_nearest, y.column_nearest)
        assert x.valid_fraction == y.valid_fraction and x.blind == y.blind


def _npy_folder(tmp_path, mm_frames, encoding):
    folder = tmp_path / "npy"
    folder.mkdir()
    for i, mm in enumerate(mm_frames):
        np.save(folder / f"depth_{i:04d}.npy", mm if encoding == "16UC1" else as_metres(mm))
    return folder


def _write(kind, tmp_path, mm, encoding):
    if kind == "ros1":
        return write_ros1_bag(tmp_path / "k.bag", mm, encoding)
    if kind == "ros2-sqlite3":
        return write_ros2_bag(tmp_path / "k2", mm, encoding, "sqlite3")
    if kind == "ros2-mcap":
        return write_ros2_bag(tmp_path / "k2", mm, encoding, "mcap")
    return write_foxglove_mcap(tmp_path / "k.mcap", mm, encoding, topic=DEPTH_TOPIC)


KINDS = ["ros1", "ros2-sqlite3", "ros2-mcap", "mcap"]


@pytest.mark.parametrize("encoding", ["16UC1", "32FC1"])
@pytest.mark.parametrize("kind", KINDS)
def test_recording_replays_to_the_scans_of_the_npy_frames(tmp_path, kind, encoding):
    mm = frames()
    bag = _write(kind, tmp_path, mm, encoding)
    cam, scans = _scans(bag, topic=DEPTH_TOPIC)
    _, reference = _scans(_npy_folder(tmp_path, mm, encoding), CAMERA if kind != "mcap" else KINECT2_IR)
    _same(scans, reference)
    assert any(np.isfinite(s.column_nearest).any() for s in scans)  # the box is seen: a real comparison
    # The camera info beside the depth topic gives the model (the MCAP file has none: the default).
    assert cam.model == (CAMERA if kind != "mcap" else KINECT2_IR)


@pytest.mark.parametrize("kind", ["ros1", "ros2-sqlite3"])
def test_the_folder_and_its_file_both_open(tmp_path, kind):
    bag = _write(kind, tmp_path, frames(2), "16UC1")
    if kind == "ros2-sqlite3":  # a ROS 2 bag is a folder; its .db3 alone opens too
        [db3] = bag.glob("*.db3")
        assert len(open_depth_recording(db3)) == 2
    rec = open_depth_recording(bag)  # the one image topic there is, without --topic
    assert rec.topic == DEPTH_TOPIC and len(rec) == 2
    assert INFO_TOPIC in rec.topics


def test_ros1_sequence_numbers_are_the_cameras(tmp_path):
    rec = open_depth_recording(write_ros1_bag(tmp_path / "k.bag", frames(3)))
    assert [f.seq for f in rec.frames] == [0, 1, 2]
    assert rec.frames[1].stamp == pytest.approx(100.1)


@pytest.mark.parametrize("kind", KINDS)
def test_detect_reads_recordings_frame_by_frame(tmp_path, kind, capsys):
    mm = frames(3)
    bag = _write(kind, tmp_path, mm, "16UC1")
    extra = [] if kind != "mcap" else ["--camera", str(_aroa_camera(tmp_path))]
    assert aroa(["detect", str(bag), "--topic", DEPTH_TOPIC, "--json", *extra]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["frame"] for r in lines] == [0, 1, 2]
    npy = _npy_folder(tmp_path, mm, "16UC1")
    assert aroa(["detect", str(npy / "depth_0001.npy"), "--json", "--camera", str(_aroa_camera(tmp_path))]) == 0
    single = json.loads(capsys.readouterr().out)
    assert {k: lines[1][k] for k in single} == single
    assert lines[0]["nearest_m"] < lines[1]["nearest_m"] < lines[2]["nearest_m"]  # the box moves away
    assert aroa(["detect", str(bag), "--topic", DEPTH_TOPIC, "--frame", "1", "--json", *extra]) == 0
    assert json.loads(capsys.readouterr().out) == lines[1]


def _aroa_camera(tmp_path):
    from aroa_bt.perception.camera_model import save_camera_model

    p = tmp_path / "cam.yaml"
    save_camera_model(CAMERA, p)
    return p


# ------------------------------------------------------------------------------------- bad input
def _fails(capsys, *argv) -> str:
    assert aroa(["detect", *argv]) == 2
    return capsys.readouterr().err


@pytest.mark.parametrize("kind", KINDS)
def test_a_missing_topic_lists_the_topics_there_are(tmp_path, kind, capsys):
    bag = _write(kind, tmp_path, frames(1), "16UC1")
    err = _fails(capsys, str(bag), "--topic", "/kinect2/qhd/image_depth_rect")
    assert str(bag) in err and "/kinect2/qhd/image_depth_rect" in err and "no such topic" in err
    assert DEPTH_TOPIC in err


@pytest.mark.parametrize("kind", ["ros1", "ros2-sqlite3", "mcap"])
def test_a_wrong_encoding_is_named(tmp_path, kind, capsys):
    bag = _write(kind, tmp_path, frames(1), "rgb")
    err = _fails(capsys, str(bag), "--topic", DEPTH_TOPIC)
    assert str(bag) in err and DEPTH_TOPIC in err and "'rgb8' is not depth" in err and "16UC1" in err


def test_a_topic_that_is_not_an_image_is_named(tmp_path, capsys):
    bag = write_ros1_bag(tmp_path / "k.bag", frames(1))
    err = _fails(capsys, str(bag), "--topic", INFO_TOPIC)
    assert INFO_TOPIC in err and "not an image" in err and DEPTH_TOPIC in err


@pytest.mark.parametrize("kind", ["ros1", "ros2-sqlite3", "ros2-mcap", "mcap"])
def test_a_truncated_file_is_an_input_error(tmp_path, kind, capsys):
    bag = _write(kind, tmp_path, frames(3), "16UC1")
    files = sorted(bag.glob("*.db3")) + sorted(bag.glob("*.mcap")) if bag.is_dir() else [bag]
    data = files[0].read_bytes()
    files[0].write_bytes(data[: len(data) * 2 // 3])
    err = _fails(capsys, str(bag), "--topic", DEPTH_TOPIC)
    assert str(bag) in err and ("truncated" in err or "damaged" in err)
    assert "Traceback" not in err


def test_the_replay_driver_raises_input_errors_too(tmp_path):
    bag = write_ros1_bag(tmp_path / "k.bag", frames(1))
    with pytest.raises(InputError, match="no such topic"):
        ReplayCamera(bag, ManualClock(), None, topic="/nope")
    with pytest.raises(InputError, match="camera model is 512x424"):  # a frame of another size
        ReplayCamera(write_ros1_bag(tmp_path / "s.bag", [f[:200, :300] for f in frames(1)], camera=None),
                     ManualClock(), KINECT2_IR)
