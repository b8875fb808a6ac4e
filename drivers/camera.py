"""The depth-camera interface: the latest frame with its stamp, sequence number and intrinsics."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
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
    camera: "CameraModel"


@dataclass(frozen=True)
class CameraHealth:
    ok: bool
    reason: str = ""
    dropped: int = 0


class DepthCamera(Protocol):
    def latest(self) -> DepthFrame | None:
        """The newest frame, or None before the first. Never blocks."""
        ...

    def health(self) -> CameraHealth:
        ...

    def close(self) -> None:
        ...
