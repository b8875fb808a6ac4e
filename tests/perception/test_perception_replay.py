"""The replay camera, tick by tick on a manual clock, with frames written as real files."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from aroa_bt.core.clock import ManualClock
from aroa_bt.drivers.frame_readers import read_depth_file
from aroa_bt.drivers.replay import ReplayCamera
from aroa_bt.core.errors import InputError
from aroa_bt.perception.camera_model import CameraModel

CAM = CameraModel(8, 6, 5.0, 5.0, 3.5, 2.5)


def _frames(folder, values, kind="npy"):
    folder.mkdir(exist_ok=True)
    for i, v in enumerate(values):
        d = np.full((6, 8), v, np.float32)
        if kind == "npy":
            np.save(folder / f"f{i:03d}.npy", d)
        else:
            cv2.imwrite(str(folder / f"f{i:03d}.png"), np.nan_to_num(d * 1000).astype(np.uint16))
    return folder


def test_read_depth_file_formats_and_scales(tmp_path):
    mm = np.array([[0, 1000, 2500], [65535, 1, 0]], np.uint16)
    cv2.imwrite(str(tmp_path / "d.png"), mm)
    cv2.imwrite(str(tmp_path / "d.tiff"), mm)
    for name in ("d.png", "d.tiff"):
        d = read_depth_file(tmp_path / name)  # default: millimetres
        assert d.dtype == np.float32
        np.testing.assert_allclose(d[0, 1:], [1.0, 2.5])
        assert np.isnan(d[0, 0]) and np.isnan(d[1, 2])
    tum = read_depth_file(tmp_path / "d.png", 1 / 5000)
    assert tum[0, 2] == pytest.approx(0.5)
    np.save(tmp_path / "m.npy", np.array([[1.5, -1.0], [np.inf, 0.0]]))
    m = read_depth_file(tmp_path / "m.npy")
    assert m[0, 0] == 1.5 and np.isnan(m[0, 1]) and np.isnan(m[1, 0]) and np.isnan(m[1, 1])
    np.savez(tmp_path / "z.npz", depth=np.ones((2, 2)), other=np.zeros(3))
    assert read_depth_file(tmp_path / "z.npz").shape == (2, 2)


@pytest.mark.parametrize("name,content,match", [("a.txt", b"x", "unknown depth frame type"),
                                                ("b.png", b"not a png", "cannot decode"),
                                                ("c.npy", b"garbage", "numpy"),
                                                ("d.npy", b"", "numpy")])
def test_read_depth_file_bad_files(tmp_path, name, content, match):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(InputError, match=match) as e:
        read_depth_file(tmp_path / name)
    assert e.value.file == str(tmp_path / name)


def test_plays_at_its_rate_on_the_clock(tmp_path):
    clock = ManualClock()
    cam = ReplayCamera(_frames(tmp_path / "rec", [1.0, 2.0, 3.0]), clock, CAM, rate_hz=10.0)
    f = cam.latest()
    assert (f.seq, f.stamp, float(f.depth[0, 0])) == (0, 0.0, 1.0)
    clock.advance(0.05)
    assert cam.latest().seq == 0
    clock.advance(0.06)
    f = cam.latest()
    assert (f.seq, float(f.depth[0, 0])) == (1, 2.0) and f.stamp == pytest.approx(0.1)
    assert cam.health().ok
    clock.advance(0.1)
    assert cam.latest().seq == 2
    # The end of a recording that does not loop: the last frame stays and goes stale.
    clock.advance(0.3)
    assert cam.latest().seq == 2
    clock.advance(0.4)
    h = cam.health()
    assert not h.ok and "no new frame" in h.reason


def test_loops(tmp_path):
    clock = ManualClock()
    cam = ReplayCamera(_frames(tmp_path / "rec", [1.0, 2.0]), clock, CAM, rate_hz=10.0, loop=True)
    clock.advance(0.25)
    f = cam.latest()
    assert f.seq == 2 and float(f.depth[0, 0]) == 1.0
    clock.advance(10.0)
    assert cam.health().ok and cam.latest().seq == 102


def test_step_mode_drops_stall_and_invalid_frames(tmp_path):
    clock = ManualClock()
    cam = ReplayCamera(_frames(tmp_path / "rec", [1.0, 2.0, np.nan, 4.0, 5.0], kind="png"), clock, CAM,
                       step=True, camera_timeout=0.5)
    assert cam.latest() is None and not cam.health().ok
    assert cam.advance()
    f = cam.latest()
    assert (f.seq, f.stamp, float(f.depth[0, 0])) == (0, 0.0, 1.0)
    assert cam.health().ok
    # No new frame for longer than the timeout: stale.
    clock.advance(0.6)
    assert cam.latest().seq == 0
    assert "no new frame" in cam.health().reason
    cam.advance()
    assert cam.health().ok and cam.latest().stamp == pytest.approx(0.6)
    # The all-invalid frame.
    cam.advance()
    h = cam.health()
    assert not h.ok and "no valid depth" in h.reason
    assert np.isnan(cam.latest().depth).all()
    # Two frames at once: one dropped.
    cam.advance(2)
    h = cam.health()
    assert not h.ok and "dropped" in h.reason and h.dropped == 1
    assert cam.latest().seq == 4
    assert not cam.advance()           # the end
    cam.close()
    assert cam.latest() is None and not cam.health().ok


def test_latest_never_waits_and_frames_are_read_only(tmp_path):
    clock = ManualClock()
    cam = ReplayCamera(_frames(tmp_path / "rec", [1.0]), clock, CAM)
    f = cam.latest()
    with pytest.raises(ValueError):
        f.depth[0, 0] = 3.0


def test_single_file_and_bad_sources(tmp_path):
    _frames(tmp_path / "rec", [1.5])
    clock = ManualClock()
    cam = ReplayCamera(tmp_path / "rec" / "f000.npy", clock, CAM)
    assert float(cam.latest().depth[0, 0]) == 1.5
    with pytest.raises(InputError, match="not found"):
        ReplayCamera(tmp_path / "nothing", clock, CAM)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no depth frames"):
        ReplayCamera(tmp_path / "empty", clock, CAM)
    other = CameraModel(10, 6, 5.0, 5.0, 3.5, 2.5)
    with pytest.raises(InputError, match="8x6"):
        ReplayCamera(tmp_path / "rec", clock, other)


def test_obstacle_sensor_scans_each_new_frame_once(tmp_path):
    from aroa_bt.core.params import Params
    from aroa_bt.perception.camera_model import KINECT2_IR
    from aroa_bt.perception.detector import Detector
    from aroa_bt.perception.geometry import Mount
    from aroa_bt.perception.sensor import DepthObstacleSensor
    from perception_synth import Box, render

    rec = tmp_path / "rec"
    rec.mkdir()
    mount = Mount.from_params(Params())
    np.save(rec / "a.npy", render(KINECT2_IR, mount, []))
    np.save(rec / "b.npy", render(KINECT2_IR, mount, [Box(-0.1, 0.1, 1.0, 1.2, 0.3)]))
    clock = ManualClock()
    cam = ReplayCamera(rec, clock, KINECT2_IR, step=True)
    sensor = DepthObstacleSensor(cam, Detector.from_params(KINECT2_IR, Params()))
    assert sensor.latest_scan() is None
    cam.advance()
    s0 = sensor.latest_scan()
    assert s0.seq == 0 and not s0.assess(4.5).obstacle
    assert sensor.latest_scan() is s0      # the same frame is not scanned again
    clock.advance(1 / 30)
    cam.advance()
    s1 = sensor.latest_scan()
    assert s1.seq == 1 and s1.assess(4.5).nearest_m == pytest.approx(1.0, abs=0.01)
    assert s1.stamp == pytest.approx(1 / 30)


def test_recorded_drops_from_sequence_numbers_in_names(tmp_path):
    """Frames 0, 1 and 3 recorded (2 was dropped by the camera), played at 10 Hz, looping."""
    rec = tmp_path / "rec"
    rec.mkdir()
    for n, v in ((0, 1.0), (1, 2.0), (3, 4.0)):
        np.save(rec / f"depth_{n:06d}.npy", np.full((6, 8), v, np.float32))
    clock = ManualClock()
    cam = ReplayCamera(rec, clock, CAM, rate_hz=10.0, loop=True, seq_from_names=True)
    clock.advance(0.1)
    assert cam.latest().seq == 1 and cam.health().ok
    clock.advance(0.1)                        # frame 2 never came: frame 1 is still the newest
    f = cam.latest()
    assert f.seq == 1 and f.stamp == pytest.approx(0.1) and cam.health().ok
    clock.advance(0.1)
    f = cam.latest()
    assert f.seq == 3 and float(f.depth[0, 0]) == 4.0
    h = cam.health()
    assert not h.ok and h.dropped == 1 and "1 frame(s) dropped before frame 3" in h.reason
    clock.advance(0.1)                        # the next pass of the loop
    f = cam.latest()
    assert f.seq == 4 and float(f.depth[0, 0]) == 1.0
    assert cam.health().ok and cam.health().dropped == 1
    # Without sequence numbers in the names the files play in order, seq 0, 1, 2.
    plain = ReplayCamera(rec, ManualClock(0.0), CAM, rate_hz=10.0, step=True)
    for _ in range(3):
        plain.advance()
    assert plain.latest().seq == 2 and plain.health().ok


def test_names_without_sequence_numbers_are_refused(tmp_path):
    rec = tmp_path / "rec"
    rec.mkdir()
    np.save(rec / "a.npy", np.ones((6, 8), np.float32))
    with pytest.raises(InputError, match="sequence number"):
        ReplayCamera(rec, ManualClock(), CAM, seq_from_names=True)


def test_step_mode_loops_without_drops(tmp_path):
    clock = ManualClock()
    cam = ReplayCamera(_frames(tmp_path / "rec", [1.0, 2.0]), clock, CAM, step=True, loop=True)
    seqs = []
    for _ in range(5):
        assert cam.advance()
        seqs.append(cam.latest().seq)
        assert cam.health().ok
    assert seqs == [0, 1, 2, 3, 4] and float(cam.latest().depth[0, 0]) == 1.0


def test_frames_play_in_the_order_of_their_unpadded_numbers(tmp_path):
    rec = tmp_path / "rec"
    rec.mkdir()
    for n in (8, 9, 10, 11):
        np.save(rec / f"depth_{n}.npy", np.full((6, 8), float(n), np.float32))
    cam = ReplayCamera(rec, ManualClock(0.0), CAM, step=True, seq_from_names=True)
    played = []
    for _ in range(4):
        cam.advance()
        f = cam.latest()
        played.append((f.seq, float(f.depth[0, 0])))
        assert cam.health().ok
    assert played == [(0, 8.0), (1, 9.0), (2, 10.0), (3, 11.0)]
