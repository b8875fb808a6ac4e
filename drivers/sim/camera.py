"""The simulated Kinect v2: 30 fps depth frames of the world from the camera on the true rover.

The simulation calls :meth:`SimCamera.capture` at every frame time with the rover's true pose
and the obstacles' positions then. Random choices of the frame (which noise frame, a dropped
frame, a false positive) are drawn at capture, so a run is the same whoever reads it; the image
itself is rendered when the frame is first read (``latest``), so frames nobody looks at (while
the rover turns, say) cost nothing.

False positives: with probability ``FALSE_POSITIVE_RATE`` a frame carries a small cluster of
spurious points (``render.SPECKLE_SIZE`` px square) at a random point of the region ahead of the
rover (``SPECKLE_FORWARD`` m ahead of the reference point, within ``SPECKLE_OFFSET`` m of the
centre line, ``SPECKLE_UP`` m above the floor): the thesis saw a false positive in 1.2 % of frames.

Health is the shared judgement of every depth camera (``perception.depth_camera.judge_frame``) of the
newest frame on the simulation's clock: stalled after ``camera_timeout``, frames dropped just
before it, or no valid depth in it (a frame is rendered to be judged).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from aroa_bt.drivers.rover import Pose

from aroa_bt.core.clock import Clock
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR, CameraModel
from aroa_bt.perception.depth_camera import CameraHealth, DepthFrame, judge_frame
from aroa_bt.perception.geometry import Mount

from .faults import Faults
from .render import DepthRenderer, Speckle
from .settings import SensorSettings
from .world import Obstacle

FRAME_PERIOD = 1.0 / 30.0  # s
SPECKLE_FORWARD = (0.8, 2.0)  # m
SPECKLE_OFFSET = 0.12  # m
SPECKLE_UP = (0.10, 0.25)  # m


@dataclass(frozen=True)
class _Capture:
    stamp: float
    seq: int
    pose: Pose
    obstacles: tuple[tuple[Obstacle, tuple[float, float]], ...]
    noise_index: int
    speckle: Speckle | None
    blind: bool


class SimCamera:
    """Implements ``DepthCamera``. ``params`` gives the range and the timeout, ``sensors`` the
    world's false-positive rate, flying pixels and noise scale; ``clock`` is the simulation's
    (without one, health is judged at the newest capture's time)."""

    def __init__(self, mount: Mount, rng: np.random.Generator, fault_rng: np.random.Generator,
                 faults: Faults | None = None, model: CameraModel = KINECT2_IR,
                 false_positive_rate: float | None = None, t0: float = 0.0, params: Params | None = None,
                 sensors: SensorSettings | None = None, clock: Clock | None = None) -> None:
        self.model = model
        params = params or Params()
        sensors = sensors or SensorSettings()
        self.renderer = DepthRenderer(mount, rng, model, min_range=params.min_range, max_range=params.max_range,
                                      depth_noise=sensors.depth_noise, flying_pixels=sensors.flying_pixels)
        self._rng = rng
        self._fault_rng = fault_rng
        self.faults = faults or Faults()
        self.false_positive_rate = sensors.false_positive_rate if false_positive_rate is None else false_positive_rate
        self.timeout = params.camera_timeout
        self._clock = clock
        self._now = t0
        self._t0 = t0  # fault windows count from the start of the run
        self._seq = 0
        self._dropped = 0
        self._gap = 0  # frames dropped just before the newest frame, as the Kinect driver counts
        self._last_kept = 0
        self._pending: _Capture | None = None
        self._frame: DepthFrame | None = None
        self._any_valid = False
        self._closed = False
        self.rendered = 0
        self.false_positives: list[int] = []  # seq of the frames given a false positive

    def capture(self, stamp: float, pose: Pose,
                obstacles: Sequence[tuple[Obstacle, tuple[float, float]]], nominal: float | None = None) -> None:
        """A frame is taken now (called by the simulation at each frame time). Fault windows are
        judged at the frame's ``nominal`` time on the 30 fps grid (default ``stamp``)."""
        self._now = stamp
        if self._closed:
            return
        when = (stamp if nominal is None else nominal) - self._t0
        self._seq += 1
        drop = self.faults.camera_drop
        if drop is not None and drop.active(when) and self._fault_rng.random() < drop.rate:
            self._dropped += 1
            return
        self._gap, self._last_kept = self._seq - self._last_kept - 1, self._seq
        blind = self.faults.camera_blind is not None and self.faults.camera_blind.active(when)
        k = int(self._rng.integers(self.renderer.bank_size))
        speckle = None
        if self._rng.random() < self.false_positive_rate:
            speckle = Speckle(offset=float(self._rng.uniform(-SPECKLE_OFFSET, SPECKLE_OFFSET)),
                              forward=float(self._rng.uniform(*SPECKLE_FORWARD)),
                              up=float(self._rng.uniform(*SPECKLE_UP)))
            if not blind:
                self.false_positives.append(self._seq)
        self._pending = _Capture(stamp, self._seq, pose, tuple(obstacles), k, speckle, blind)

    def latest(self) -> DepthFrame | None:
        cap = self._pending
        if cap is not None:
            self._pending = None
            if cap.blind:
                depth = np.full((self.model.height, self.model.width), np.nan, dtype=np.float32)
                self._any_valid = False
            else:
                depth = self.renderer.render(cap.pose, cap.obstacles, cap.noise_index, cap.speckle)
                self.rendered += 1
                # A coarse look first: nearly every frame has valid floor there.
                self._any_valid = bool(np.isfinite(depth[::8, ::8]).any() or np.isfinite(depth).any())
            self._frame = DepthFrame(depth=depth, stamp=cap.stamp, seq=cap.seq, camera=self.model)
        return self._frame

    def health(self) -> CameraHealth:
        frame = None if self._closed else self.latest()
        now = self._clock.now() if self._clock is not None else self._now
        return judge_frame(closed=self._closed, stamp=None if frame is None else frame.stamp,
                           seq=0 if frame is None else frame.seq, now=now, timeout=self.timeout,
                           gap=self._gap, any_valid=self._any_valid, dropped=self._dropped)

    def close(self) -> None:
        self._closed = True

    @property
    def frames(self) -> int:
        """Frames taken so far (dropped ones included)."""
        return self._seq
