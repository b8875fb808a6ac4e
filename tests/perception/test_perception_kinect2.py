"""The Kinect v2 driver without the device: the install message, the conversions, and the
frame thread against a stand-in for the pylibfreenect2 module."""

from __future__ import annotations

import sys
import time
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from aroa_bt.core.clock import ManualClock
from aroa_bt.drivers.kinect2 import (Kinect2Camera, Kinect2Unavailable, camera_model_from_ir_params,
                                     depth_from_frame, import_pylibfreenect2)


def test_missing_module_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pylibfreenect2", None)   # import fails as when not installed
    with pytest.raises(Kinect2Unavailable) as e:
        import_pylibfreenect2()
    msg = str(e.value)
    assert "libfreenect2" in msg and "from source" in msg
    assert "pip install 'aroa-bt[kinect2]'" in msg
    with pytest.raises(Kinect2Unavailable):
        Kinect2Camera(ManualClock())


class FakeFrame:
    """What pylibfreenect2 hands over for a depth frame: float32 millimetres, 0 invalid."""

    def __init__(self, mm: np.ndarray, sequence: int) -> None:
        self._mm = mm.astype(np.float32)
        self.height, self.width = mm.shape
        self.bytes_per_pixel = 4
        self.sequence = sequence
        self.timestamp = sequence * 10

    def asarray(self, dtype=None):
        return self._mm


IR = SimpleNamespace(fx=365.0, fy=365.5, cx=256.5, cy=212.5, k1=0.09, k2=-0.27, k3=0.09, p1=0.001, p2=-0.002)


def test_ir_params_to_camera_model():
    raw = camera_model_from_ir_params(IR, mirror=False)
    assert (raw.cx, raw.cy) == (256.0, 212.0)                 # libfreenect2's +0.5 removed
    assert raw.dist == (0.09, -0.27, 0.001, -0.002, 0.09)    # OpenCV order k1 k2 p1 p2 k3
    flipped = camera_model_from_ir_params(IR)
    assert flipped.cx == 511 - 256.0 and flipped.cy == 212.0
    assert flipped.dist == (0.09, -0.27, 0.001, 0.002, 0.09)


def test_flipped_model_describes_the_flipped_image():
    """The raw image is a mirror image (a point at camera x lands where -x would in a true
    view). A point seen by the raw model at raw column u is seen by the flipped model, on the
    flipped image, at 511 - u, distortion included."""
    pts = np.array([[0.3, -0.2, 1.5], [-0.8, 0.4, 2.0], [0.05, 0.6, 1.0]])

    def project(m, p):
        k = np.array([[m.fx, 0, m.cx], [0, m.fy, m.cy], [0, 0, 1.0]])
        uv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), k, np.array(m.dist))
        return uv.reshape(-1, 2)

    raw = project(camera_model_from_ir_params(IR, mirror=False), pts * [-1, 1, 1])
    flipped = project(camera_model_from_ir_params(IR), pts)
    np.testing.assert_allclose(flipped[:, 0], 511 - raw[:, 0], atol=1e-9)
    np.testing.assert_allclose(flipped[:, 1], raw[:, 1], atol=1e-9)


def test_depth_frame_conversion():
    mm = np.zeros((424, 512), np.float32)
    mm[10, 0] = 1500.0
    mm[20, 511] = 800.0
    d = depth_from_frame(FakeFrame(mm, 1))
    assert d.dtype == np.float32 and d.shape == (424, 512) and d.flags.c_contiguous
    assert d[10, 511] == pytest.approx(1.5) and d[20, 0] == pytest.approx(0.8)   # mirrored
    assert np.isnan(d[0, 0])
    assert depth_from_frame(FakeFrame(mm, 1), mirror=False)[10, 0] == pytest.approx(1.5)


class FakeLib:
    """Stand-in for the pylibfreenect2 module: one device that streams the given frames."""

    FrameType = SimpleNamespace(Color=1, Ir=2, Depth=4)

    def __init__(self, frames: list[FakeFrame]) -> None:
        self.pending = list(frames)
        self.released = 0
        self.stopped = False
        self.closed = False
        self.opened = 0
        lib = self

        class Listener:
            def __init__(self, types):
                assert types == 6

            def hasNewFrame(self):
                return bool(lib.pending)

            def waitForNewFrame(self):
                return {"depth": lib.pending.pop(0)}

            def release(self, frames):
                lib.released += 1

        class Device:
            def setIrAndDepthFrameListener(self, listener):
                pass

            def startStreams(self, rgb, depth):
                assert (rgb, depth) == (False, True)

            def getIrCameraParams(self):
                return IR

            def stop(self):
                lib.stopped = True

            def close(self):
                lib.closed = True

        class Freenect2:
            def enumerateDevices(self):
                return 1

            def getDeviceSerialNumber(self, i):
                return "001530565347"

            def openDevice(self, serial, pipeline):
                lib.opened += 1
                return lib.Device()

        self.SyncMultiFrameListener = Listener
        self.Device = Device
        self.Freenect2 = Freenect2
        self.CpuPacketPipeline = lambda: object()


def _wait(pred, timeout=10.0):
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise AssertionError("timed out")
        time.sleep(0.002)


def test_thread_delivers_frames_and_health_follows():
    mm = np.full((424, 512), 2000.0, np.float32)
    lib = FakeLib([FakeFrame(mm, 5)])
    clock = ManualClock(10.0)
    cam = Kinect2Camera(clock, lib=lib, camera_timeout=0.5)
    try:
        assert cam.model.fx == 365.0 and cam.model.cx == 255.0 and cam.model is cam.camera
        _wait(lambda: cam.latest() is not None)
        f = cam.latest()
        assert (f.seq, f.stamp) == (5, 10.0) and float(f.depth[100, 100]) == pytest.approx(2.0)
        assert cam.health().ok
        # A gap in the device's sequence: dropped frames.
        lib.pending.append(FakeFrame(mm, 8))
        _wait(lambda: cam.latest().seq == 8)
        h = cam.health()
        assert not h.ok and h.dropped == 2 and "dropped" in h.reason
        # All invalid.
        lib.pending.append(FakeFrame(np.zeros_like(mm), 9))
        _wait(lambda: cam.latest().seq == 9)
        assert "no valid depth" in cam.health().reason
        # Silence.
        lib.pending.append(FakeFrame(mm, 10))
        _wait(lambda: cam.latest().seq == 10)
        assert cam.health().ok
        clock.advance(0.6)
        assert "no new frame" in cam.health().reason
        _wait(lambda: lib.released >= 4)  # the thread releases a frame just after it is the latest
        assert lib.released == 4
    finally:
        cam.close()
    assert lib.stopped and not cam.health().ok


def test_a_failing_device_shows_in_health():
    class Broken(FakeFrame):
        def asarray(self, dtype=None):
            raise RuntimeError("USB transfer failed")

    lib = FakeLib([Broken(np.zeros((424, 512)), 1)])
    cam = Kinect2Camera(ManualClock(), lib=lib)
    try:
        _wait(lambda: "failed" in cam.health().reason)
        assert not cam.health().ok and "USB transfer failed" in cam.health().reason
    finally:
        cam.close()


def test_no_device():
    lib = FakeLib([])
    lib.Freenect2 = lambda: SimpleNamespace(enumerateDevices=lambda: 0)
    with pytest.raises(Kinect2Unavailable, match="no Kinect v2"):
        Kinect2Camera(ManualClock(), lib=lib)


def test_unavailable_camera_is_an_input_error(monkeypatch):
    from aroa_bt.core.errors import InputError

    monkeypatch.setitem(sys.modules, "pylibfreenect2", None)
    with pytest.raises(InputError, match="camera.driver"):
        Kinect2Camera(ManualClock())


def test_pipeline_choice():
    lib = FakeLib([])

    def no_gpu():
        raise RuntimeError("no OpenCL device")

    lib.OpenCLPacketPipeline = no_gpu
    cam = Kinect2Camera(ManualClock(), lib=lib)
    try:
        assert cam.pipeline == "cpu"       # auto: OpenCL failed, CPU works
    finally:
        cam.close()
    with pytest.raises(Kinect2Unavailable, match="opengl"):
        Kinect2Camera(ManualClock(), lib=FakeLib([]), pipeline="opengl")


def test_a_calibration_of_another_size_is_refused_before_the_device_opens():
    from aroa_bt.core.errors import InputError
    from aroa_bt.perception.camera_model import CameraModel

    lib = FakeLib([])
    with pytest.raises(InputError) as e:
        Kinect2Camera(ManualClock(), CameraModel(640, 480, 525.0, 525.0, 319.5, 239.5), lib=lib)
    assert e.value.key == "camera.calibration" and "512x424" in str(e.value)
    assert lib.opened == 0


@pytest.mark.parametrize("failing", ["getIrCameraParams", "startStreams"])
def test_a_device_that_fails_while_opening_is_closed(failing):
    lib = FakeLib([])

    def fail(*args, **kwargs):
        raise RuntimeError(f"{failing} failed")

    setattr(lib.Device, failing, fail)
    with pytest.raises(RuntimeError, match=failing):
        Kinect2Camera(ManualClock(), lib=lib)
    assert lib.opened == 1 and lib.closed


def test_health_reports_the_drop_count_of_its_own_snapshot():
    """health() reads the count together with the frame it judges, under the thread's lock."""
    mm = np.full((424, 512), 2000.0, np.float32)
    lib = FakeLib([FakeFrame(mm, 5)])
    cam = Kinect2Camera(ManualClock(10.0), lib=lib)
    try:
        _wait(lambda: cam.latest() is not None)
        lib.pending.append(FakeFrame(mm, 8))
        _wait(lambda: cam.latest().seq == 8)
        real = cam._lock

        class Racing:
            """The lock, with the frame thread counting more drops the moment health() lets go."""

            def __enter__(self):
                return real.__enter__()

            def __exit__(self, *exc):
                real.__exit__(*exc)
                cam.dropped += 100

        cam._lock = Racing()
        h = cam.health()
        cam._lock = real
        assert h.reason.startswith("2 frame(s) dropped") and h.dropped == 2
    finally:
        cam.close()
