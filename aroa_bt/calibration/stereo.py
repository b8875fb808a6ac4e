"""Extrinsics between two calibrated cameras (the Kinect's IR and colour cameras).

Both cameras photograph the same chessboard at once; with their intrinsics held fixed
(CALIB_FIX_INTRINSIC) cv2.stereoCalibrate finds R and T with ``x_right = R x_left + T``
(metres, camera frames as in ``aroa_bt.core.frames``). kinect2_calibration calls it with the IR camera
first and the colour camera second, so for kinect2_bridge's ``calib_pose.yaml`` give the IR camera
as the left one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import yaml

from aroa_bt.calibration.chessboard import Board, find_corners, read_image
from aroa_bt.calibration.intrinsics import camera_matrix, dist_coeffs
from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import open_filestorage, parse_yaml, read_text
from aroa_bt.perception.camera_model import CameraModel

MIN_PAIRS = 3


@dataclass
class StereoResult:
    rotation: np.ndarray  # 3x3, left camera -> right camera
    translation: np.ndarray  # 3, m
    essential: np.ndarray
    fundamental: np.ndarray
    rms: float  # px, both cameras
    used: list[tuple[str, str]] = field(default_factory=list)
    rejected: list[tuple[tuple[str, str], str]] = field(default_factory=list)

    @property
    def baseline(self) -> float:
        return float(np.linalg.norm(self.translation))

    def to_dict(self) -> dict:
        return {"rotation": self.rotation.tolist(), "translation": self.translation.tolist(),
                "baseline": self.baseline, "rms": self.rms,
                "used": [[Path(a).name, Path(b).name] for a, b in self.used],
                "rejected": [[Path(a).name, Path(b).name] for (a, b), _ in self.rejected],
                "rejected_reasons": [f"{Path(a).name} {Path(b).name}: {r}" for (a, b), r in self.rejected]}


def _corners(path: str, board: Board, camera: CameraModel) -> tuple[np.ndarray | None, str]:
    img = read_image(path)
    if img is None:
        return None, f"{Path(path).name} unreadable"
    if (img.shape[1], img.shape[0]) != (camera.width, camera.height):
        return None, (f"{Path(path).name} is {img.shape[1]}x{img.shape[0]}, its camera "
                      f"{camera.width}x{camera.height}")
    c = find_corners(img, board)
    return (c, "") if c is not None else (None, f"no {board} board found in {Path(path).name}")


def _same_order(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """``right`` in the same corner order as ``left``. A chessboard seen by two cameras side by side
    has the same orientation in both; the detector may number it from the opposite corner."""
    dl, dr = left[-1] - left[0], right[-1] - right[0]
    return right if float(dl @ dr) >= 0 else right[::-1].copy()


def calibrate_pairs(pairs: Sequence[tuple[str, str]], board: Board, left: CameraModel,
                    right: CameraModel) -> StereoResult:
    used, rejected, pts_l, pts_r = [], [], [], []
    for a, b in pairs:
        cl, why_l = _corners(str(a), board, left)
        cr, why_r = _corners(str(b), board, right)
        if cl is None or cr is None:
            rejected.append(((str(a), str(b)), "; ".join(w for w in (why_l, why_r) if w)))
            continue
        used.append((str(a), str(b)))
        pts_l.append(cl.reshape(-1, 1, 2))
        pts_r.append(_same_order(cl, cr).reshape(-1, 1, 2))
    if len(used) < MIN_PAIRS:
        why = "; ".join(r for _, r in rejected) or "no pairs"
        raise InputError(None, "--pairs", f"the board was found in both pictures of only {len(used)} pair(s), "
                         f"expected at least {MIN_PAIRS}; rejected: {why}")
    obj = [board.object_points() for _ in used]
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)
    k1, d1, k2, d2 = camera_matrix(left), dist_coeffs(left), camera_matrix(right), dist_coeffs(right)
    # The image size only matters to OpenCV when intrinsics are estimated; they are fixed here.
    out = cv2.stereoCalibrate(obj, pts_l, pts_r, k1, d1, k2, d2, (left.width, left.height),
                              flags=cv2.CALIB_FIX_INTRINSIC, criteria=criteria)
    rms, _, _, _, _, r, t, e, f = out[:9]
    return StereoResult(np.asarray(r, float), np.asarray(t, float).ravel(), np.asarray(e, float),
                        np.asarray(f, float), float(rms), used, rejected)


def save_stereo(result: StereoResult, path: str | Path, format: str = "aroa") -> None:
    """The project's YAML, or iai_kinect2's ``calib_pose.yaml`` (OpenCV FileStorage)."""
    if format == "iai":
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        try:
            fs.write("rotation", result.rotation)
            fs.write("translation", result.translation.reshape(3, 1))
            fs.write("essential", result.essential)
            fs.write("fundamental", result.fundamental)
        finally:
            fs.release()
        return
    if format != "aroa":
        raise ValueError(f"format must be 'aroa' or 'iai', got {format!r}")
    data = {"model": "stereo_extrinsics",
            "rotation": [[float(x) for x in row] for row in result.rotation],
            "translation": [float(x) for x in result.translation],
            "rms": float(result.rms), "pairs": len(result.used)}
    header = ("# Extrinsics from `aroa calibrate stereo`: x_right = rotation @ x_left + translation\n"
              "# (camera frames x right, y down, z forward; metres). rms: reprojection error, px.\n")
    Path(path).write_text(header + yaml.safe_dump(data, sort_keys=False))


def load_stereo(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(R, T) from a file written by ``save_stereo`` (either format)."""
    file = str(path)
    text = read_text(path, "stereo calibration file")
    if text.lstrip().startswith("%YAML"):
        fs = open_filestorage(file)
        try:
            r, t = fs.getNode("rotation").mat(), fs.getNode("translation").mat()
        finally:
            fs.release()
        if r is None or t is None:
            raise InputError(file, "rotation", "expected rotation and translation matrices")
        return np.asarray(r, float), np.asarray(t, float).ravel()
    data = parse_yaml(text, file)
    try:
        r, t = np.array(data["rotation"], float), np.array(data["translation"], float)
    except (TypeError, KeyError, ValueError) as e:
        raise InputError(file, "rotation", f"expected rotation (3x3) and translation (3): {e}") from None
    if r.shape != (3, 3) or t.shape != (3,):
        raise InputError(file, "rotation", f"expected a 3x3 rotation and 3 translation values")
    return r, t
