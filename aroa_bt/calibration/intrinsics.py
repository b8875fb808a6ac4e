"""Camera intrinsics from chessboard views (OpenCV, Brown-Conrady k1 k2 p1 p2 k3)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from aroa_bt.calibration.chessboard import Board, Detection, detect_files
from aroa_bt.core.errors import InputError
from aroa_bt.perception.camera_model import CameraModel

#: Fewer views than this leave the focal length and the principal point poorly determined.
MIN_VIEWS = 3

TERMS = (5, 4, 2)


def calibration_flags(fix_aspect: bool = False, terms: int = 5) -> int:
    """OpenCV flags: 5 terms = k1 k2 p1 p2 k3, 4 = no k3, 2 = k1 k2 only (no tangential)."""
    if terms not in TERMS:
        raise InputError(None, "--terms", f"expected one of {', '.join(map(str, TERMS))}, got {terms!r}")
    flags = 0
    if fix_aspect:
        flags |= cv2.CALIB_FIX_ASPECT_RATIO
    if terms <= 4:
        flags |= cv2.CALIB_FIX_K3
    if terms <= 2:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    return flags


@dataclass
class IntrinsicsResult:
    model: CameraModel
    rms: float  # px, over every corner of every used view
    per_image: dict[str, float]  # px RMS of each used view
    rejected: list[tuple[str, str]] = field(default_factory=list)
    detections: list[Detection] = field(default_factory=list)

    @property
    def used(self) -> list[str]:
        return list(self.per_image)

    def to_dict(self) -> dict:
        m = self.model
        return {
            "width": m.width, "height": m.height,
            "fx": m.fx, "fy": m.fy, "cx": m.cx, "cy": m.cy, "dist": list(m.dist),
            "rms": self.rms,
            "used": [Path(p).name for p in self.used],
            "rejected": [Path(p).name for p, _ in self.rejected],
            "rejected_reasons": {Path(p).name: r for p, r in self.rejected},
            "per_image_rms": {Path(p).name: e for p, e in self.per_image.items()},
        }


def calibrate_detections(detections: Sequence[Detection], board: Board, size: tuple[int, int],
                         fix_aspect: bool = False, terms: int = 5,
                         rejected: Sequence[tuple[str, str]] = ()) -> IntrinsicsResult:
    """cv2.calibrateCamera over the views; raises InputError with every rejection when too few."""
    if len(detections) < MIN_VIEWS:
        why = "; ".join(f"{Path(p).name}: {r}" for p, r in rejected) or "no images"
        what = "no chessboard found in any image" if not detections else \
            f"the board was found in only {len(detections)} image(s), expected at least {MIN_VIEWS}"
        raise InputError(None, "IMAGES", f"{what} (board {board} inner corners, --board counts the "
                         f"inner corners COLSxROWS); rejected: {why}")
    flags = calibration_flags(fix_aspect, terms)
    obj = [board.object_points() for _ in detections]
    img = [d.corners.reshape(-1, 1, 2) for d in detections]
    k0 = np.eye(3)  # only its fx/fy ratio (1) matters with CALIB_FIX_ASPECT_RATIO
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    rms, k, dist, _r, _t, _si, _se, per_view = cv2.calibrateCameraExtended(
        obj, img, size, k0, np.zeros(5), flags=flags, criteria=criteria)
    d = np.asarray(dist, dtype=float).ravel()[:5]
    model = CameraModel(width=int(size[0]), height=int(size[1]), fx=float(k[0, 0]), fy=float(k[1, 1]),
                        cx=float(k[0, 2]), cy=float(k[1, 2]), dist=tuple(float(x) for x in d))
    per_image = {det.path: float(e) for det, e in zip(detections, np.asarray(per_view).ravel())}
    return IntrinsicsResult(model, float(rms), per_image, list(rejected), list(detections))


def calibrate_images(paths: Sequence[str | Path], board: Board, fix_aspect: bool = False,
                     terms: int = 5) -> IntrinsicsResult:
    """Find the board in each image and calibrate from the views where it was found."""
    calibration_flags(fix_aspect, terms)  # bad options fail before any image is read
    detections, rejected, size = detect_files(paths, board)
    return calibrate_detections(detections, board, size, fix_aspect, terms, rejected)


def camera_matrix(model: CameraModel) -> np.ndarray:
    return model.matrix()


def dist_coeffs(model: CameraModel) -> np.ndarray:
    d = np.zeros(5)
    d[:len(model.dist[:5])] = model.dist[:5]
    return d
