"""Obstacle sensors: where the behaviours get the latest obstacle scan from.

``DepthObstacleSensor`` runs the detection once per new camera frame, however often the tree
ticks. The test kit has a scripted sensor with the same interface.
"""

from __future__ import annotations

from typing import Protocol

from aroa_bt.perception.depth_camera import CameraHealth, DepthCamera
from aroa_bt.perception.scan import ObstacleScan


class ObstacleSensor(Protocol):
    def latest_scan(self) -> ObstacleScan | None:
        ...

    def health(self) -> CameraHealth:
        ...


class DepthObstacleSensor:
    """A depth camera plus the detection core."""

    def __init__(self, camera: DepthCamera, detector) -> None:
        self.camera = camera
        self.detector = detector
        self._scan: ObstacleScan | None = None
        self._frame = None
        self._seq: int | None = None

    def latest_scan(self) -> ObstacleScan | None:
        frame = self.camera.latest()
        if frame is None:
            return self._scan
        if frame.seq != self._seq:
            self._scan = self.detector.scan(frame.depth, stamp=frame.stamp, seq=frame.seq)
            self._frame, self._seq = frame, frame.seq
        return self._scan

    def latest_frame(self):
        """The depth frame of the latest scan (for the views and recorders), or None."""
        return self._frame

    def health(self) -> CameraHealth:
        return self.camera.health()
