"""A depth camera that plays recorded frames: a folder of frames or a single file.

Frames are 16-bit PNG/TIFF images with a depth scale (metres per unit: TUM RGB-D 1/5000, PCL and
libfreenect2 millimetres 0.001), float TIFF in metres, or ``.npy`` / ``.npz`` float metres. They
are played at ``rate_hz`` on the executive's clock (``loop`` starts again at the end), or, with
``step=True``, one frame per ``advance()``. ``health()`` reports what a safety guard must stop on:
frames dropped (a gap in ``seq``: in step mode ``advance(n)`` drops n - 1; played at a rate,
frames a slow reader skips are not the camera's drops), a stall (no new frame for longer than ``camera_timeout``) and a
frame with no valid depth at all.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from aroa_bt.clock import Clock
from aroa_bt.drivers.camera import CameraHealth, DepthFrame
from aroa_bt.errors import InputError
from aroa_bt.perception.camera_model import CameraModel

FRAME_SUFFIXES = (".png", ".tif", ".tiff", ".npy", ".npz")
#: libfreenect2 and PCL write depth in millimetres.
DEFAULT_DEPTH_SCALE = 0.001


def read_depth_file(path: str | Path, depth_scale: float | None = None) -> np.ndarray:
    """One depth frame as HxW float32 metres, NaN where invalid (0, negative or not finite).

    Integer images are multiplied by ``depth_scale`` (default 0.001: millimetres); float images
    and arrays are metres unless a ``depth_scale`` is given. An ``.npz`` holds the frame under
    ``depth`` or as its only array.
    """
    import cv2

    file = str(path)
    p = Path(path)
    if not p.is_file():
        raise InputError(file, None, "depth frame not found")
    suffix = p.suffix.lower()
    if suffix == ".npy":
        try:
            arr = np.load(p, allow_pickle=False)
        except ValueError as e:
            raise InputError(file, None, f"not a numpy array file: {e}") from None
    elif suffix == ".npz":
        try:
            with np.load(p, allow_pickle=False) as z:
                keys = list(z.keys())
                if "depth" in keys:
                    arr = z["depth"]
                elif len(keys) == 1:
                    arr = z[keys[0]]
                else:
                    raise InputError(file, "depth", f"expected an array named depth (arrays: {', '.join(keys)})")
        except (ValueError, OSError) as e:
            raise InputError(file, None, f"not a numpy .npz file: {e}") from None
    elif suffix in (".png", ".tif", ".tiff"):
        arr = cv2.imread(file, cv2.IMREAD_UNCHANGED)
        if arr is None:
            raise InputError(file, None, "cannot decode the image")
    else:
        raise InputError(file, None, f"unknown depth frame type {suffix!r}; expected one of {', '.join(FRAME_SUFFIXES)}")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.ndim != 2:
        raise InputError(file, None, f"expected a single-channel depth image, got shape {arr.shape}")
    if np.issubdtype(arr.dtype, np.integer):
        if arr.dtype.itemsize == 1:
            raise InputError(file, None, "an 8-bit image holds no depth; expected 16-bit depth units")
        scale = DEFAULT_DEPTH_SCALE if depth_scale is None else depth_scale
    elif np.issubdtype(arr.dtype, np.floating):
        scale = 1.0 if depth_scale is None else depth_scale
    else:
        raise InputError(file, None, f"unsupported depth type {arr.dtype}")
    if not (scale > 0 and math.isfinite(scale)):
        raise InputError(file, "depth_scale", f"expected a positive number of metres per unit, got {scale}")
    depth = arr.astype(np.float32) * np.float32(scale)
    depth[~(depth > 0) | ~np.isfinite(depth)] = np.nan
    return depth


def list_frames(source: str | Path) -> list[Path]:
    """The frame files of a folder (sorted by name) or the one file."""
    p = Path(source)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in FRAME_SUFFIXES and f.is_file())
        if not files:
            raise InputError(str(p), None, f"no depth frames ({', '.join(FRAME_SUFFIXES)}) in this folder")
        return files
    if not p.is_file():
        raise InputError(str(p), None, "depth recording not found (expected a frame file or a folder)")
    return [p]


class ReplayCamera:
    """Recorded frames as a live camera (implements ``DepthCamera``)."""

    def __init__(self, source: str | Path, clock: Clock, camera_model: CameraModel,
                 depth_scale: float | None = None, rate_hz: float = 30.0, loop: bool = False,
                 step: bool = False, camera_timeout: float = 0.5) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.files = list_frames(source)
        self.clock, self.camera, self.depth_scale = clock, camera_model, depth_scale
        self.period, self.loop, self.step = 1.0 / rate_hz, loop, step
        self.camera_timeout = camera_timeout
        self._start = clock.now()
        self._cache: tuple[int, np.ndarray, bool] | None = None
        # Step mode: the frame shown and when it came.
        self._step_seq: int | None = None
        self._step_stamp = self._start
        self._gap = 0
        self.dropped = 0
        self._closed = False
        self._load(0)  # a wrong file or size is an input error before anything moves

    @property
    def model(self) -> CameraModel:
        """The camera model of the frames (the same as ``camera``)."""
        return self.camera

    # -------------------------------------------------------------------------- frames
    def _load(self, index: int) -> tuple[np.ndarray, bool]:
        if self._cache is not None and self._cache[0] == index:
            return self._cache[1], self._cache[2]
        path = self.files[index]
        depth = read_depth_file(path, self.depth_scale)
        if depth.shape != (self.camera.height, self.camera.width):
            raise InputError(str(path), None, f"frame is {depth.shape[1]}x{depth.shape[0]}, the camera model "
                                              f"is {self.camera.width}x{self.camera.height}")
        depth.setflags(write=False)
        any_valid = bool(np.isfinite(depth).any())
        self._cache = (index, depth, any_valid)
        return depth, any_valid

    def _current(self) -> tuple[int, float] | None:
        """(seq, stamp) of the newest frame the camera has produced, None before the first."""
        if self.step:
            return None if self._step_seq is None else (self._step_seq, self._step_stamp)
        k = int(math.floor((self.clock.now() - self._start) / self.period + 1e-9))
        if k < 0:
            return None
        if not self.loop:
            k = min(k, len(self.files) - 1)
        return k, self._start + k * self.period

    def advance(self, frames: int = 1) -> bool:
        """Step mode: the next frame arrives now (``frames`` > 1 drops the ones between).
        False at the end of a recording that does not loop."""
        if not self.step:
            raise RuntimeError("advance() is for a ReplayCamera made with step=True")
        seq = (-1 if self._step_seq is None else self._step_seq) + frames
        if not self.loop and seq >= len(self.files):
            return False
        self._step_seq, self._step_stamp = seq, self.clock.now()
        # The first frame's seq is frames - 1: what came before it was dropped too.
        self._gap = frames - 1
        self.dropped += self._gap
        return True

    def latest(self) -> DepthFrame | None:
        if self._closed:
            return None
        cur = self._current()
        if cur is None:
            return None
        seq, stamp = cur
        depth, _ = self._load(seq % len(self.files))
        return DepthFrame(depth=depth, stamp=stamp, seq=seq, camera=self.camera)

    # -------------------------------------------------------------------------- health
    def health(self) -> CameraHealth:
        if self._closed:
            return CameraHealth(False, "camera closed", self.dropped)
        cur = self._current()
        if cur is None:
            return CameraHealth(False, "no frame yet", self.dropped)
        seq, stamp = cur
        age = self.clock.now() - stamp
        if age > self.camera_timeout:
            return CameraHealth(False, f"no new frame for {age:.2f} s (timeout {self.camera_timeout:g} s)",
                                self.dropped)
        if self._gap:
            return CameraHealth(False, f"{self._gap} frame(s) dropped before frame {seq}", self.dropped)
        _, any_valid = self._load(seq % len(self.files))
        if not any_valid:
            return CameraHealth(False, f"frame {seq} has no valid depth", self.dropped)
        return CameraHealth(True, "", self.dropped)

    def close(self) -> None:
        self._closed = True
        self._cache = None
