"""A depth camera that plays recorded frames: a folder of frames or a single file.

Frames are 16-bit PNG/TIFF images with a depth scale (metres per unit: TUM RGB-D 1/5000, PCL and
libfreenect2 millimetres 0.001), float TIFF in metres, or ``.npy`` / ``.npz`` float metres. They
are played at ``rate_hz`` on the executive's clock (``loop`` starts again at the end), or, with
``step=True``, one frame per ``advance()``. ``health()`` reports what a safety guard must stop on:
frames dropped (a gap in ``seq``: with ``seq_from_names`` the file names' trailing numbers are
the camera's sequence numbers, so a recording keeps its own drops; in step mode ``advance(n)``
skips n - 1 files; frames a slow reader never fetched are not the camera's drops), a stall (no new frame for longer than ``camera_timeout``) and a
frame with no valid depth at all.
"""

from __future__ import annotations

import bisect
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aroa_bt.clock import Clock
from aroa_bt.drivers.camera import CameraHealth, DepthFrame, judge_frame
from aroa_bt.errors import InputError
from aroa_bt.perception.camera_model import CameraModel

FRAME_SUFFIXES = (".png", ".tif", ".tiff", ".npy", ".npz")
#: libfreenect2 and PCL write depth in millimetres.
DEFAULT_DEPTH_SCALE = 0.001
#: The frame number at the end of a file name (``depth_000123``): it orders and counts the frames.
_TRAILING_NUMBER = re.compile(r"(\d+)$")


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
        except (ValueError, EOFError) as e:  # EOFError: an empty file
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


def _frame_order(f: Path) -> tuple[str, int, str]:
    """Names in recording order: depth_9 before depth_10, however the numbers are padded."""
    m = _TRAILING_NUMBER.search(f.stem)
    if m is None:
        return (f.stem, -1, f.name)
    return (f.stem[:m.start()], int(m.group(1)), f.name)


def list_frames(source: str | Path) -> list[Path]:
    """The frame files of a folder (in order of the names' trailing numbers) or the one file."""
    p = Path(source)
    if p.is_dir():
        files = sorted((f for f in p.iterdir() if f.suffix.lower() in FRAME_SUFFIXES and f.is_file()),
                       key=_frame_order)
        if not files:
            raise InputError(str(p), None, f"no depth frames ({', '.join(FRAME_SUFFIXES)}) in this folder")
        return files
    if not p.is_file():
        raise InputError(str(p), None, "depth recording not found (expected a frame file or a folder)")
    return [p]


def recorded_sequence(files: list[Path]) -> list[int]:
    """The camera's sequence number of each frame, from 0, read from the file names' trailing
    number (``depth_000123.png``, as a recorder that names frames by their sequence number
    writes them): a gap is frames the camera dropped."""
    nums = []
    for f in files:
        m = _TRAILING_NUMBER.search(f.stem)
        if m is None:
            raise InputError(str(f), None, "expected the frame's sequence number at the end of the file name")
        nums.append(int(m.group(1)))
    for f, a, b in zip(files[1:], nums, nums[1:]):
        if b <= a:
            raise InputError(str(f), None, f"sequence number {b} does not follow {a} of the frame before it")
    return [n - nums[0] for n in nums]


@dataclass(frozen=True)
class _Position:
    index: int      # file
    seq: int
    stamp: float
    gap: int        # frames dropped just before this one
    dropped: int    # frames dropped so far


class ReplayCamera:
    """Recorded frames as a live camera (implements ``DepthCamera``)."""

    def __init__(self, source: str | Path, clock: Clock, camera_model: CameraModel,
                 depth_scale: float | None = None, rate_hz: float = 30.0, loop: bool = False,
                 step: bool = False, camera_timeout: float = 0.5, seq_from_names: bool = False) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.files = list_frames(source)
        self.clock, self.camera, self.depth_scale = clock, camera_model, depth_scale
        self.period, self.loop, self.step = 1.0 / rate_hz, loop, step
        self.camera_timeout = camera_timeout
        self._start = clock.now()
        self._cache: tuple[int, np.ndarray, bool] | None = None
        self._rel = recorded_sequence(self.files) if seq_from_names else list(range(len(self.files)))
        #: Frame periods in one pass of the recording (a loop starts the next pass after it).
        self._span = self._rel[-1] + 1
        self._gaps = [0] + [b - a - 1 for a, b in zip(self._rel, self._rel[1:])]
        self._cum = list(np.cumsum(self._gaps))
        self._step_pos: _Position | None = None   # step mode: the frame shown
        self._closed = False
        self._load(0)  # a wrong file or size is an input error before anything moves

    @property
    def model(self) -> CameraModel:
        """The camera model of the frames (the same as ``camera``)."""
        return self.camera

    @property
    def dropped(self) -> int:
        pos = self._position()
        return 0 if pos is None else pos.dropped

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

    def _at(self, cycle: int, index: int, stamp: float, gap: int | None = None) -> _Position:
        per_cycle = self._cum[-1]
        g = self._gaps[index] if gap is None else gap
        dropped = cycle * per_cycle + self._cum[index] + (g - self._gaps[index])
        return _Position(index, cycle * self._span + self._rel[index], stamp, g, int(dropped))

    def _position(self) -> _Position | None:
        """The newest frame the camera has produced, None before the first."""
        if self.step:
            return self._step_pos
        k = int(math.floor((self.clock.now() - self._start) / self.period + 1e-9))
        if k < 0:
            return None
        cycle, slot = divmod(k, self._span)
        if not self.loop and cycle > 0:
            cycle, slot = 0, self._span - 1
        index = bisect.bisect_right(self._rel, slot) - 1
        seq = cycle * self._span + self._rel[index]
        return self._at(cycle, index, self._start + seq * self.period)

    def advance(self, frames: int = 1) -> bool:
        """Step mode: the next frame arrives now; ``frames`` > 1 skips files, dropping them.
        False at the end of a recording that does not loop."""
        if not self.step:
            raise RuntimeError("advance() is for a ReplayCamera made with step=True")
        if frames < 1:
            raise ValueError(f"frames must be at least 1, got {frames}")
        pos = self._step_pos
        n = len(self.files)
        flat = (-1 if pos is None else (pos.seq // self._span) * n + pos.index) + frames
        cycle, index = divmod(flat, n)
        if not self.loop and cycle > 0:
            return False
        new = self._at(cycle, index, self.clock.now())
        prev_seq = -1 if pos is None else pos.seq
        gap = new.seq - prev_seq - 1
        self._step_pos = _Position(index, new.seq, new.stamp, gap,
                                   (0 if pos is None else pos.dropped) + gap)
        return True

    def latest(self) -> DepthFrame | None:
        if self._closed:
            return None
        pos = self._position()
        if pos is None:
            return None
        depth, _ = self._load(pos.index)
        return DepthFrame(depth=depth, stamp=pos.stamp, seq=pos.seq, camera=self.camera)

    # -------------------------------------------------------------------------- health
    def health(self) -> CameraHealth:
        pos = self._position()
        any_valid = pos is not None and not self._closed and self._load(pos.index)[1]
        return judge_frame(closed=self._closed, stamp=None if pos is None else pos.stamp,
                           seq=0 if pos is None else pos.seq, now=self.clock.now(), timeout=self.camera_timeout,
                           gap=0 if pos is None else pos.gap, any_valid=any_valid,
                           dropped=0 if pos is None else pos.dropped)

    def close(self) -> None:
        self._closed = True
        self._cache = None
