"""Pinhole camera model of a depth camera, in the OpenCV / PCL pixel convention.

The centre of the top-left pixel is (0, 0): ``x = (u - cx) z / fx``. libfreenect2 back-projects
with ``u + 0.5``; a model read from libfreenect2 is converted by subtracting 0.5 from cx and cy
(see ``CameraModel.from_libfreenect2``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import known_keys, number, open_filestorage, read_calibration


@dataclass(frozen=True)
class CameraModel:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    #: Brown-Conrady k1 k2 p1 p2 k3 (OpenCV order); empty when the image is already undistorted.
    dist: tuple[float, ...] = field(default=())

    @classmethod
    def from_libfreenect2(cls, width: int, height: int, fx: float, fy: float, cx: float, cy: float,
                          dist: tuple[float, ...] = ()) -> "CameraModel":
        """libfreenect2's (c + 0.5 - cx) becomes OpenCV's (c - (cx - 0.5))."""
        return cls(width, height, fx, fy, cx - 0.5, cy - 0.5, tuple(dist))

    def matrix(self) -> "np.ndarray":
        """The 3x3 camera matrix K, as OpenCV takes it."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def without_distortion(self) -> "CameraModel":
        return CameraModel(self.width, self.height, self.fx, self.fy, self.cx, self.cy, ())


#: The depth (IR) camera of one real Kinect v2 as calibrated by iai_kinect2 (serial 001530565347):
#: the simulator renders with it and it is the default when a mission names no calibration.
KINECT2_IR = CameraModel(
    width=512, height=424, fx=364.967, fy=365.517, cx=257.188, cy=210.766,
)


# ---------------------------------------------------------------------------------------------
# Files. Two forms are read and written:
#
# * iai_kinect2's ``calib_ir.yaml`` (OpenCV FileStorage, ``%YAML:1.0``): ``cameraMatrix`` (3x3),
#   ``distortionCoefficients`` (1x5, k1 k2 p1 p2 k3). OpenCV's pixel convention, as here. The
#   file has no image size: a Kinect v2 IR image is 512 x 424 unless ``width``/``height`` keys
#   say otherwise. OpenCV's calibration sample output (``camera_matrix``,
#   ``distortion_coefficients``, ``image_width``, ``image_height``) is read too.
# * the project's own plain YAML::
#
#       model: pinhole
#       pixel_centre: opencv      # the top-left pixel's centre is (0, 0): x = (u - cx) z / fx
#       width: 512
#       height: 424
#       fx: 364.967
#       fy: 365.517
#       cx: 257.188
#       cy: 210.766
#       dist: [k1, k2, p1, p2, k3]   # OpenCV order; [] when the image is undistorted
#
#   ``pixel_centre: libfreenect2`` (x = (u + 0.5 - cx) z / fx) is accepted and converted.

KINECT2_IR_SIZE = (512, 424)
_AROA_KEYS = ("model", "pixel_centre", "width", "height", "fx", "fy", "cx", "cy", "dist")


def load_camera_model(path: "str | Path") -> CameraModel:
    """A camera model from iai_kinect2's ``calib_ir.yaml`` or the project's YAML form."""

    file = str(path)
    data = read_calibration(path, "camera calibration file",
                            "model: pinhole, width, height, fx, fy, cx, cy, dist")
    if data is None:
        return _load_iai(file)
    return _from_mapping(data, file)


def _size(file: str, key: str, value: Any) -> int:

    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise InputError(file, key, f"expected a positive whole number of pixels, got {value!r}")
    return int(value)


def _dist(file: str, key: str, value: Any) -> tuple[float, ...]:

    if value is None:
        return ()
    if not isinstance(value, (list, tuple)) or len(value) not in (0, 4, 5, 8, 12, 14):
        raise InputError(file, key, f"expected a list of 0, 4, 5, 8, 12 or 14 distortion coefficients "
                                    f"(k1 k2 p1 p2 [k3 ...], OpenCV order), got {value!r}")

    return tuple(number(v, file, f"{key}[{i}]", "OpenCV's units") for i, v in enumerate(value))


def _from_mapping(data: dict, file: str) -> CameraModel:

    known_keys(data, _AROA_KEYS, file, "")
    if data.get("model", "pinhole") != "pinhole":
        raise InputError(file, "model", f"expected 'pinhole', got {data.get('model')!r}")
    for k in ("width", "height", "fx", "fy", "cx", "cy"):
        if k not in data:
            raise InputError(file, k, "missing")
    w, h = _size(file, "width", data["width"]), _size(file, "height", data["height"])
    fx, fy = (number(data[k], file, k, "pixels", low=0, low_open=True) for k in ("fx", "fy"))
    cx, cy = (number(data[k], file, k, "pixels") for k in ("cx", "cy"))
    dist = _dist(file, "dist", data.get("dist", []))
    centre = data.get("pixel_centre", "opencv")
    if centre == "libfreenect2":
        return CameraModel.from_libfreenect2(w, h, fx, fy, cx, cy, dist)
    if centre != "opencv":
        raise InputError(file, "pixel_centre", f"expected 'opencv' or 'libfreenect2', got {centre!r}")
    return CameraModel(w, h, fx, fy, cx, cy, dist)


def _load_iai(file: str) -> CameraModel:


    fs = open_filestorage(file)
    try:
        # iai_kinect2 names (cameraMatrix...) or OpenCV's calibration sample (camera_matrix...).
        opencv = fs.getNode("cameraMatrix").empty() and not fs.getNode("camera_matrix").empty()
        k_key, d_key = ("camera_matrix", "distortion_coefficients") if opencv else ("cameraMatrix", "distortionCoefficients")
        k = fs.getNode(k_key).mat()
        if k is None or np.asarray(k).shape != (3, 3):
            raise InputError(file, k_key, "expected a 3x3 !!opencv-matrix")
        d_node = fs.getNode(d_key)
        d = d_node.mat() if not d_node.empty() else None
        dist: tuple[float, ...] = ()
        if d is not None:
            flat = np.asarray(d, dtype=np.float64).ravel()
            if flat.size not in (0, 4, 5, 8, 12, 14) or not np.all(np.isfinite(flat)):
                raise InputError(file, d_key,
                                 f"expected 4, 5, 8, 12 or 14 finite coefficients, got {flat.size}")
            dist = tuple(float(v) for v in flat)
        w, h = KINECT2_IR_SIZE
        for key in ("width", "height", "image_width", "image_height"):
            node = fs.getNode(key)
            if not node.empty():
                value = node.real()
                # .nan / .inf would pass the comparisons below and crash int().
                if not math.isfinite(value) or value <= 0 or value != int(value):
                    raise InputError(file, key, f"expected a positive whole number of pixels, got {value}")
                if key.endswith("width"):
                    w = int(value)
                else:
                    h = int(value)
        k = np.asarray(k, dtype=np.float64)
        if not np.all(np.isfinite(k)) or k[0, 0] <= 0 or k[1, 1] <= 0:
            raise InputError(file, k_key, "expected positive finite focal lengths fx, fy")
        return CameraModel(w, h, float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]), dist)
    finally:
        fs.release()


def save_camera_model(model: CameraModel, path: "str | Path", format: str = "aroa") -> None:
    """Write ``model`` as the project's YAML (``format="aroa"``) or iai_kinect2's ``calib_ir.yaml``
    form (``format="iai"``; width and height are added, kinect2_bridge ignores them)."""

    if format == "aroa":
        data = {"model": "pinhole", "pixel_centre": "opencv", "width": model.width, "height": model.height,
                "fx": float(model.fx), "fy": float(model.fy), "cx": float(model.cx), "cy": float(model.cy),
                "dist": [float(v) for v in model.dist]}
        header = ("# Pinhole depth camera (aroa_bt.perception.camera_model). pixel_centre opencv: the\n"
                  "# top-left pixel's centre is (0, 0), x = (u - cx) z / fx. dist: k1 k2 p1 p2 k3.\n")
        Path(path).write_text(header + yaml.safe_dump(data, sort_keys=False))
        return
    if format != "iai":
        raise ValueError(f"format must be 'aroa' or 'iai', got {format!r}")
    import cv2

    k = model.matrix()
    dist = np.array(model.dist if model.dist else (0.0,) * 5, dtype=np.float64).reshape(1, -1)
    proj = np.zeros((4, 4))
    proj[:3, :3] = k
    proj[3, 3] = 1.0
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
    try:
        fs.write("cameraMatrix", k)
        fs.write("distortionCoefficients", dist)
        fs.write("rotation", np.eye(3))
        fs.write("projection", proj)
        fs.write("width", int(model.width))
        fs.write("height", int(model.height))
    finally:
        fs.release()
    # kinect2_bridge's older OpenCV reads only the 1.0 header that it writes itself.
    text = Path(path).read_text()
    if text.startswith("%YAML") and not text.startswith("%YAML:1.0"):
        Path(path).write_text("%YAML:1.0" + text[text.index("\n"):])
