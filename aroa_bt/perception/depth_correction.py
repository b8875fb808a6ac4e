"""Depth correction of the time-of-flight camera: a constant shift plus a linear bias across the image.

The model (all in metres), for the pixel (u, v) of a W x H image::

    depth_corrected = depth + shift_m + a + b * x_norm + c * y_norm
    x_norm = (u - (W - 1) / 2) / ((W - 1) / 2)      # -1 at the left edge, +1 at the right
    y_norm = (v - (H - 1) / 2) / ((H - 1) / 2)      # -1 at the top edge,  +1 at the bottom

``shift_m`` is iai_kinect2's ``depthShift`` (``calib_depth.yaml`` stores it in millimetres and
kinect2_bridge adds it to every depth). ``a, b, c`` are the bias the thesis measured against a
reference and kinect2_bridge does not correct (SPEC 8: about -0.024 m along x and 0.03 m along y,
with a drift): fitted by ``aroa_bt.calibration`` as the least-squares plane of
``reference - measured`` over ``(1, x_norm, y_norm)``. Normalised image coordinates keep the three
numbers in metres and independent of the intrinsics.

Files: the project's own YAML (``save`` writes it)::

    model: linear_depth_bias
    shift_m: -0.02375
    a: 0.0
    b: -0.024
    c: 0.03

``load`` also reads iai_kinect2's ``calib_depth.yaml`` (OpenCV FileStorage, ``depthShift`` in mm).
The detector applies the correction through its precomputed bounds, so it costs nothing per frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import known_keys, number, open_filestorage, read_calibration

MODEL_NAME = "linear_depth_bias"


@dataclass(frozen=True)
class DepthCorrection:
    shift_m: float = 0.0
    a: float = 0.0
    b: float = 0.0
    c: float = 0.0

    def pixel_map(self, camera: Any) -> np.ndarray:
        """HxW float64 additive map (metres) for a camera of ``camera.width`` x ``camera.height``."""
        return self.map_for_size(int(camera.width), int(camera.height))

    def map_for_size(self, width: int, height: int) -> np.ndarray:
        xn = _norm(width)[None, :]
        yn = _norm(height)[:, None]
        return (self.shift_m + self.a) + self.b * xn + self.c * yn

    def apply(self, depth: np.ndarray) -> np.ndarray:
        """A corrected copy of a depth image (float32; invalid pixels stay invalid)."""
        d = np.asarray(depth, dtype=np.float32)
        out = d + self.map_for_size(d.shape[1], d.shape[0]).astype(np.float32)
        out[~(d > 0)] = np.nan
        return out

    def to_mapping(self) -> dict[str, Any]:
        return {"model": MODEL_NAME, "shift_m": float(self.shift_m), "a": float(self.a),
                "b": float(self.b), "c": float(self.c)}

    def save(self, path: str | Path) -> None:
        header = ("# Depth correction (aroa_bt.perception.depth_correction): depth += shift_m + a\n"
                  "# + b * x_norm + c * y_norm, metres; x_norm, y_norm in [-1, 1] from the left/top edge.\n")
        Path(path).write_text(header + yaml.safe_dump(self.to_mapping(), sort_keys=False))

    @classmethod
    def load(cls, path: str | Path) -> "DepthCorrection":
        return load_depth_correction(path)


def _norm(n: int) -> np.ndarray:
    half = (n - 1) / 2.0
    return (np.arange(n, dtype=np.float64) - half) / (half if half > 0 else 1.0)


def load_depth_correction(path: str | Path) -> DepthCorrection:
    """Read the project's YAML or iai_kinect2's ``calib_depth.yaml``."""
    file = str(path)
    data = read_calibration(path, "depth correction file", f"model: {MODEL_NAME}, shift_m, a, b, c")
    if data is None:
        return _load_iai(file)
    if data.get("model", MODEL_NAME) != MODEL_NAME:
        raise InputError(file, "model", f"expected {MODEL_NAME!r}, got {data.get('model')!r}")
    known_keys(data, ("model", "shift_m", "a", "b", "c"), file, "")
    return DepthCorrection(*(number(data.get(k, 0.0), file, k, "metres") for k in ("shift_m", "a", "b", "c")))


def _load_iai(file: str) -> DepthCorrection:
    fs = open_filestorage(file)
    try:
        node = fs.getNode("depthShift")
        if node.empty() or not node.isReal() and not node.isInt():
            raise InputError(file, "depthShift", "expected the depth shift in millimetres (a number)")
        return DepthCorrection(shift_m=number(node.real(), file, "depthShift", "millimetres") / 1000.0)
    finally:
        fs.release()
