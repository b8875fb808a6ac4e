"""A depth camera that plays recorded frames: a folder of frames, a single file, or the depth topic
of a recording (the project's MCAP files, ROS 1 and ROS 2 bags: ``aroa_bt.drivers.recordings``).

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
from aroa_bt.drivers.frame_readers import FRAME_SUFFIXES, read_depth_file
from aroa_bt.drivers.recordings import is_recording, open_depth_recording

from aroa_bt.core.clock import Clock
from aroa_bt.core.errors import InputError
from aroa_bt.perception.camera_model import KINECT2_IR, CameraModel
from aroa_bt.perception.depth_camera import CameraHealth, DepthFrame, judge_frame

#: The frame number at the end of a file name (``depth_000123``): it orders and counts the frames.
_TRAILING_NUMBER = re.compile(r"(\d+)$")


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

    def __init__(self, source: str | Path, clock: Clock, camera_model: CameraModel | None,
                 depth_scale: float | None = None, rate_hz: float = 30.0, loop: bool = False,
                 step: bool = False, camera_timeout: float = 0.5, seq_from_names: bool = False,
                 topic: str | None = None) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        # A recording's own camera info stands in for a missing model; frames default to the Kinect v2's.
        self.recording = open_depth_recording(source, topic) if is_recording(source) else None
        self.files = [] if self.recording else list_frames(source)
        recorded_model = self.recording.camera if self.recording else None
        self.clock, self.depth_scale = clock, depth_scale
        self.camera = camera_model or recorded_model or KINECT2_IR
        self.period, self.loop, self.step = 1.0 / rate_hz, loop, step
        self.camera_timeout = camera_timeout
        self._start = clock.now()
        self._cache: tuple[int, np.ndarray, bool] | None = None
        self._count = len(self.recording) if self.recording else len(self.files)
        if self.recording:  # the camera's own sequence numbers, when the recording has them
            seqs = [f.seq for f in self.recording.frames]
            self._rel = [q - seqs[0] for q in seqs] if seqs[0] is not None else list(range(self._count))
        else:
            self._rel = recorded_sequence(self.files) if seq_from_names else list(range(self._count))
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
        if self.recording:
            path = f"{self.recording.path} ({self.recording.topic} frame {index})"
            depth = self.recording.depth(index)
        else:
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
        n = self._count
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
        if self.recording is not None:
            self.recording.close()


class StampedReplayCamera:
    """A recording's frames at the times they were taken (implements ``DepthCamera``): frame i
    arrives when the clock reaches its stamp less ``offset``, so a replay of a whole recording
    sees each frame when the recorded run did (``aroa replay``)."""

    def __init__(self, recording, clock: Clock, camera_model: CameraModel, offset: float = 0.0,
                 camera_timeout: float = 0.5, renumber: bool = False) -> None:
        self.recording, self.clock, self.camera, self.offset = recording, clock, camera_model, offset
        self.camera_timeout = camera_timeout
        self._stamps = [f.stamp - offset for f in recording.frames]
        seqs = [f.seq for f in recording.frames]
        # ``renumber``: frames recorded at a set rate skip frames on purpose; they are not drops.
        self._seqs = seqs if seqs and seqs[0] is not None and not renumber else list(range(len(seqs)))
        self._cache: tuple[int, np.ndarray, bool] | None = None
        self._closed = False

    @property
    def model(self) -> CameraModel:
        return self.camera

    def _index(self) -> int | None:
        i = bisect.bisect_right(self._stamps, self.clock.now() + 1e-9) - 1
        return None if i < 0 else i

    def _load(self, index: int) -> tuple[np.ndarray, bool]:
        if self._cache is None or self._cache[0] != index:
            depth = self.recording.depth(index)
            depth.setflags(write=False)
            self._cache = (index, depth, bool(np.isfinite(depth).any()))
        return self._cache[1], self._cache[2]

    def latest(self) -> DepthFrame | None:
        i = self._index()
        if self._closed or i is None:
            return None
        return DepthFrame(depth=self._load(i)[0], stamp=self._stamps[i], seq=self._seqs[i], camera=self.camera)

    def health(self) -> CameraHealth:
        i = self._index()
        if i is None or self._closed:
            return judge_frame(closed=self._closed, stamp=None, seq=0, now=self.clock.now(),
                               timeout=self.camera_timeout, gap=0, any_valid=False, dropped=0)
        gap = self._seqs[i] - self._seqs[i - 1] - 1 if i > 0 else 0
        return judge_frame(closed=False, stamp=self._stamps[i], seq=self._seqs[i], now=self.clock.now(),
                           timeout=self.camera_timeout, gap=gap, any_valid=self._load(i)[1],
                           dropped=self._seqs[i] - self._seqs[0] - i)

    def close(self) -> None:
        self._closed = True
        self._cache = None
        if self.recording is not None:
            self.recording.close()


class RecordedRover:
    """A rover that plays a recording's telemetry at the times it came (implements ``RoverDriver``),
    for re-running the tree open loop: commands are counted and acknowledged by nothing, the
    recorded rover moves as it did. ``telemetry`` holds ``aroa.Telemetry`` messages in order;
    stamps less ``offset`` are on the replay's clock."""

    def __init__(self, telemetry: list[dict], clock: Clock, offset: float = 0.0) -> None:
        from aroa_bt.drivers.rover import Command, LinkHealth, Pose, Telemetry

        def nan(v) -> float:
            return math.nan if v is None else float(v)

        self.clock = clock
        self._health = LinkHealth(True)
        self._tel = [Telemetry(pose=Pose(nan(m["x"]), nan(m["y"]), nan(m["heading"])), state=Command[m["state"]],
                               stamp=float(m["stamp"]) - offset, seq=int(m["seq"]),
                               command_seq=int(m["command_seq"]), pose_valid=bool(m["pose_valid"]),
                               faults=frozenset(m["faults"]), ir_ranges=tuple(nan(v) for v in m["ir_ranges"]))
                     for m in telemetry]
        self._stamps = [t.stamp for t in self._tel]
        self.sent: list[tuple[float, object, float]] = []

    @property
    def end(self) -> float:
        """The replay clock's time of the last telemetry."""
        return self._stamps[-1] if self._stamps else 0.0

    def send(self, command, parameter: float = 0.0) -> int:
        self.sent.append((self.clock.now(), command, parameter))
        return len(self.sent)

    def telemetry(self):
        i = bisect.bisect_right(self._stamps, self.clock.now() + 1e-9) - 1
        return None if i < 0 else self._tel[i]

    def health(self):
        return self._health

    def close(self) -> None:
        pass
