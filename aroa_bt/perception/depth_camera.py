"""What a depth camera is to the rest of the executive: its frames, its health and how that is
judged, and the interface every camera driver (Kinect v2, replay, the simulator) implements.

With the camera model and the mount beside it in this package, this is the one home of the
sensor's descriptions: the drivers import them from here, perception imports no driver.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from aroa_bt.perception.camera_model import CameraModel


@dataclass(frozen=True)
class DepthFrame:
    """One depth image: ``depth`` in metres, float32, NaN (or 0) where invalid.

    ``stamp`` is the executive's clock time at capture; ``seq`` counts frames from the camera,
    so a gap means frames were dropped.
    """

    depth: np.ndarray
    stamp: float
    seq: int
    camera: CameraModel


@dataclass(frozen=True)
class CameraHealth:
    ok: bool
    reason: str = ""
    dropped: int = 0


def judge_frame(*, closed: bool, stamp: float | None, seq: int, now: float, timeout: float, gap: int,
                any_valid: bool, dropped: int) -> CameraHealth:
    """The health every depth camera reports of its newest frame, judged the same way for all:
    closed, no frame yet, stalled (older than ``timeout``), frames dropped just before it, or no
    valid depth in it."""
    if closed:
        return CameraHealth(False, "camera closed", dropped)
    if stamp is None:
        return CameraHealth(False, "no frame yet", dropped)
    age = now - stamp
    if age > timeout:
        return CameraHealth(False, f"no new frame for {age:.2f} s (timeout {timeout:g} s)", dropped)
    if gap:
        return CameraHealth(False, f"{gap} frame(s) dropped before frame {seq}", dropped)
    if not any_valid:
        return CameraHealth(False, f"frame {seq} has no valid depth", dropped)
    return CameraHealth(True, "", dropped)


class DepthCamera(Protocol):
    def latest(self) -> DepthFrame | None:
        """The newest frame, or None before the first. Never blocks."""
        ...

    def health(self) -> CameraHealth:
        ...

    def close(self) -> None:
        ...
