"""The live Kinect v2 depth camera through libfreenect2 (``pylibfreenect2``).

A background thread takes every depth frame from libfreenect2, converts millimetres to metres
(0 = no measurement -> NaN), stamps it with the executive's clock and keeps only the newest, so
``latest()`` never waits. The camera model is the device's own IR intrinsics
(``getIrCameraParams()``), unless a calibration is given.

libfreenect2 delivers the depth image mirrored left to right (kinect2_bridge flips it too, and
iai_kinect2 calibrates the flipped image). With ``mirror=True`` (the default) this driver flips
it so that image x points to the camera's right, as the camera frame says, and converts the
device intrinsics to the flipped image; a calibration file from iai_kinect2 then fits as it is.

libfreenect2 is not packaged by Debian: build it from source, then install the Python binding
with ``pip install 'aroa-bt[kinect2]'``.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from aroa_bt.core.clock import Clock
from aroa_bt.core.errors import InputError
from aroa_bt.perception.camera_model import KINECT2_IR_SIZE, CameraModel
from aroa_bt.perception.depth_camera import CameraHealth, DepthFrame, judge_frame

INSTALL_HINT = (
    "the live Kinect v2 needs libfreenect2 and its Python binding pylibfreenect2. libfreenect2 is not "
    "packaged by Debian: build and install it from source (https://github.com/OpenKinect/libfreenect2, "
    "cmake -DENABLE_CXX11=ON, make, make install; then set LIBFREENECT2_INSTALL_PREFIX if it is not "
    "/usr/local), then run: pip install 'aroa-bt[kinect2]'"
)

WIDTH, HEIGHT = KINECT2_IR_SIZE


class Kinect2Unavailable(InputError):
    """pylibfreenect2 (or libfreenect2 under it) cannot be loaded, or no device is connected.

    An input error: the mission asks for a camera this machine cannot open, and nothing moves.
    """

    def __init__(self, message: str) -> None:
        super().__init__(None, "camera.driver: kinect2", message)


def import_pylibfreenect2() -> Any:
    try:
        import pylibfreenect2  # type: ignore[import-not-found]
    except ImportError as e:  # the module, or libfreenect2.so under it
        raise Kinect2Unavailable(f"{INSTALL_HINT} (import failed: {e})") from None
    return pylibfreenect2


def camera_model_from_ir_params(ir: Any, mirror: bool = True, width: int = WIDTH,
                                height: int = HEIGHT) -> CameraModel:
    """The device's IR intrinsics (libfreenect2 convention, fx fy cx cy k1 k2 k3 p1 p2) as a
    CameraModel of the image this driver delivers.

    Flipping the image maps u -> W - 1 - u: cx becomes W - 1 - cx and, in the normalised
    distortion model, x -> -x, which flips the sign of p2 and leaves k1 k2 k3 p1 unchanged.
    """
    k1, k2, k3 = (float(getattr(ir, n, 0.0)) for n in ("k1", "k2", "k3"))
    p1, p2 = (float(getattr(ir, n, 0.0)) for n in ("p1", "p2"))
    dist = (k1, k2, p1, p2, k3) if any((k1, k2, k3, p1, p2)) else ()
    model = CameraModel.from_libfreenect2(width, height, float(ir.fx), float(ir.fy), float(ir.cx),
                                          float(ir.cy), dist)
    if not mirror:
        return model
    flipped_dist = (k1, k2, p1, -p2, k3) if dist else ()
    return CameraModel(width, height, model.fx, model.fy, (width - 1) - model.cx, model.cy, flipped_dist)


def depth_from_frame(frame: Any, mirror: bool = True) -> np.ndarray:
    """A libfreenect2 depth frame (float32 mm, 0 invalid) as HxW float32 metres, NaN invalid."""
    try:
        raw = frame.asarray(np.float32)   # pylibfreenect2: the dtype of the frame's bytes
    except TypeError:
        raw = frame.asarray()
    mm = np.asarray(raw, dtype=np.float32).reshape(int(frame.height), int(frame.width))
    if mirror:
        mm = mm[:, ::-1]
    depth = mm * np.float32(0.001)          # a new contiguous array: the frame can be released
    depth[~(depth > 0)] = np.nan
    return depth


class Kinect2Camera:
    """Live Kinect v2 depth (implements ``DepthCamera``)."""

    def __init__(self, clock: Clock, camera_model: CameraModel | None = None, serial: str | None = None,
                 pipeline: str = "auto", mirror: bool = True, camera_timeout: float = 0.5,
                 lib: Any = None) -> None:
        # A calibration of another camera is refused before the device is touched.
        if camera_model is not None and (camera_model.width, camera_model.height) != (WIDTH, HEIGHT):
            raise InputError(None, "camera.calibration", f"expected a model of the Kinect v2 depth image, "
                             f"{WIDTH}x{HEIGHT}, got {camera_model.width}x{camera_model.height}")
        self.clock, self.mirror, self.camera_timeout = clock, mirror, camera_timeout
        self._lib = lib if lib is not None else import_pylibfreenect2()
        self._lock = threading.Lock()
        self._frame: DepthFrame | None = None
        self._gap = 0
        self.dropped = 0
        self._any_valid = False
        self._last_device_seq: int | None = None
        self._error: str | None = None
        self._running = False
        self._device: Any = None
        try:
            self._open(serial, pipeline)
            self.camera = camera_model if camera_model is not None else camera_model_from_ir_params(
                self._device.getIrCameraParams(), mirror)
        except BaseException:
            self.close()  # a device opened but not streaming must not stay claimed
            raise
        self._thread = threading.Thread(target=self._run, name="kinect2-depth", daemon=True)
        self._thread.start()

    def _open(self, serial: str | None, pipeline: str) -> None:
        lib = self._lib
        names = {"opencl": "OpenCLPacketPipeline", "opengl": "OpenGLPacketPipeline", "cpu": "CpuPacketPipeline"}
        available = [k for k, v in names.items() if hasattr(lib, v)]
        if pipeline == "auto":
            # The GPU pipelines decode depth at full rate; the CPU one is the fallback.
            order = available
        elif pipeline in available:
            order = [pipeline]
        else:
            raise Kinect2Unavailable(f"depth pipeline {pipeline!r} is not available in this libfreenect2 "
                                     f"build (available: {', '.join(available) or 'none'}, or auto)")
        packet_pipeline, errors = None, []
        for name in order:
            try:
                packet_pipeline = getattr(lib, names[name])()
                self.pipeline = name
                break
            except Exception as e:  # noqa: BLE001 - e.g. no OpenCL device: try the next one
                errors.append(f"{name}: {e}")
        if packet_pipeline is None:
            raise Kinect2Unavailable("no libfreenect2 depth pipeline could start (" + "; ".join(errors) + ")")
        fn = lib.Freenect2()
        if fn.enumerateDevices() == 0:
            raise Kinect2Unavailable("no Kinect v2 found: is it plugged into a USB 3 port and powered (12 V)?")
        serial = serial if serial is not None else fn.getDeviceSerialNumber(0)
        self._fn = fn
        self._device = fn.openDevice(serial, pipeline=packet_pipeline)
        self._listener = lib.SyncMultiFrameListener(lib.FrameType.Ir | lib.FrameType.Depth)
        self._device.setIrAndDepthFrameListener(self._listener)
        self._device.startStreams(rgb=False, depth=True)
        self._running = True

    @property
    def model(self) -> CameraModel:
        """The camera model of the delivered frames (the same as ``camera``)."""
        return self.camera

    # ------------------------------------------------------------------ background thread
    def _run(self) -> None:
        try:
            while self._running:
                if not self._listener.hasNewFrame():
                    time.sleep(0.002)
                    continue
                frames = self._listener.waitForNewFrame()
                try:
                    self.handle_frame(frames["depth"])
                finally:
                    self._listener.release(frames)
        except Exception as e:  # noqa: BLE001 - reported through health(), the guard stops
            with self._lock:
                self._error = f"camera thread failed: {type(e).__name__}: {e}"

    def handle_frame(self, frame: Any) -> None:
        """One depth frame from the device: convert, stamp, count drops, keep as the newest."""
        depth = depth_from_frame(frame, self.mirror)
        depth.setflags(write=False)
        seq = int(getattr(frame, "sequence", -1))
        stamp = self.clock.now()
        with self._lock:
            if self._last_device_seq is not None and seq >= 0:
                self._gap = max(0, seq - self._last_device_seq - 1)
                self.dropped += self._gap
            if seq < 0:  # no device sequence: count frames ourselves
                seq = 0 if self._frame is None else self._frame.seq + 1
            self._last_device_seq = seq
            self._frame = DepthFrame(depth=depth, stamp=stamp, seq=seq, camera=self.camera)
            self._any_valid = bool(np.isfinite(depth).any())

    # ------------------------------------------------------------------ DepthCamera
    def latest(self) -> DepthFrame | None:
        with self._lock:
            return self._frame

    def health(self) -> CameraHealth:
        # One snapshot under the lock: the thread updates all of these together.
        with self._lock:
            frame, error, gap = self._frame, self._error, self._gap
            any_valid, dropped = self._any_valid, self.dropped
        if error:
            return CameraHealth(False, error, dropped)
        return judge_frame(closed=not self._running, stamp=None if frame is None else frame.stamp,
                           seq=0 if frame is None else frame.seq, now=self.clock.now(),
                           timeout=self.camera_timeout, gap=gap, any_valid=any_valid, dropped=dropped)

    def close(self) -> None:
        self._running = False
        thread = getattr(self, "_thread", None)
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=1.0)
        # Also reached from __init__ when opening failed half way: the device may not stream yet.
        device, self._device = self._device, None
        if device is None:
            return
        try:
            device.stop()
        except Exception:  # noqa: BLE001 - not streaming, or already gone
            pass
        try:
            device.close()
        except Exception:  # noqa: BLE001 - closing a device that already went away
            pass
