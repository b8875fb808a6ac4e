"""The chessboard target: its geometry and finding its inner corners in images."""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from aroa_bt.core.errors import InputError


@dataclass(frozen=True)
class Board:
    """A chessboard with ``cols`` x ``rows`` inner corners and squares of ``square`` metres."""

    cols: int
    rows: int
    square: float

    @classmethod
    def parse(cls, text: str, square: float, key: str = "--board") -> "Board":
        m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
        if not m:
            raise InputError(None, key, f"expected COLSxROWS inner corners such as 9x6, got {text!r}")
        cols, rows = int(m.group(1)), int(m.group(2))
        if cols < 2 or rows < 2:
            raise InputError(None, key, f"expected at least 2x2 inner corners, got {cols}x{rows}")
        if not (square > 0.0 and np.isfinite(square)):
            raise InputError(None, "--square", f"expected a square size > 0 in metres, got {square!r}")
        return cls(cols, rows, float(square))

    @property
    def pattern_size(self) -> tuple[int, int]:
        return (self.cols, self.rows)

    @property
    def n_corners(self) -> int:
        return self.cols * self.rows

    def object_points(self) -> np.ndarray:
        """Corner positions on the board plane (z = 0), metres, in the row-major order
        ``cv2.findChessboardCorners`` returns them."""
        grid = np.mgrid[0:self.cols, 0:self.rows].T.reshape(-1, 2)
        pts = np.zeros((self.n_corners, 3), np.float32)
        pts[:, :2] = grid * self.square
        return pts

    def __str__(self) -> str:
        return f"{self.cols}x{self.rows}"


@dataclass(frozen=True)
class Detection:
    """The board's inner corners found in one image, pixels (OpenCV convention)."""

    path: str
    corners: np.ndarray  # (n_corners, 2) float32
    size: tuple[int, int]  # (width, height)


def find_corners(image: np.ndarray, board: Board) -> np.ndarray | None:
    """Inner corners to sub-pixel accuracy, or None when the whole board is not in view."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if gray.dtype != np.uint8:
        # IR images come as 16-bit: stretch to 8 bits for the detector.
        g = gray.astype(np.float64)
        lo, hi = np.percentile(g, (1, 99))
        gray = np.clip((g - lo) * 255.0 / max(hi - lo, 1e-9), 0, 255).astype(np.uint8)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, board.pattern_size, flags=flags)
    if not found or corners is None or len(corners) != board.n_corners:
        return None
    # OpenCV's calibration sample refines in an 11 px half-window (the published calibration of
    # its sample photos is made so). Where the board is small or seen at a slant the window
    # shrinks, corner by corner, to half the distance to the nearest neighbouring corner (the
    # diagonals included) so it never reaches into the next corner.
    half = np.clip((0.5 * _neighbour_distance(corners.reshape(board.rows, board.cols, 2))).astype(int), 2, 11)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-4)
    refined = corners.reshape(-1, 1, 2).copy()
    for h in np.unique(half):
        sel = np.flatnonzero(half.ravel() == h)
        pts = np.ascontiguousarray(refined[sel])
        refined[sel] = cv2.cornerSubPix(gray, pts, (int(h), int(h)), (-1, -1), criteria)
    corners = refined
    return corners.reshape(-1, 2).astype(np.float32)


def _neighbour_distance(grid: np.ndarray) -> np.ndarray:
    """For each corner of a (rows, cols, 2) grid, the distance to its nearest of the 8 neighbours."""
    rows, cols = grid.shape[:2]
    padded = np.full((rows + 2, cols + 2, 2), np.nan)
    padded[1:-1, 1:-1] = grid
    best = np.full((rows, cols), np.inf)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr or dc:
                other = padded[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
                d = np.linalg.norm(other - grid, axis=2)
                best = np.fmin(best, d)  # fmin ignores the NaN of the missing neighbours
    return best


def read_image(path: str | Path) -> np.ndarray | None:
    """The image as stored (8 or 16 bit, grey or colour), or None when it cannot be read."""
    p = Path(path)
    if not p.is_file():
        return None
    return cv2.imread(str(p), cv2.IMREAD_UNCHANGED)


def detect_files(paths: Sequence[str | Path], board: Board,
                 size: tuple[int, int] | None = None) -> tuple[list[Detection], list[tuple[str, str]], tuple[int, int]]:
    """Find the board in every image.

    Returns (detections, rejected as (path, reason), image size (w, h)). Images of another size
    than ``size`` (or than most of the images when not given) are rejected, not mixed in: one
    calibration describes one camera. Raises InputError when no image is readable or the sizes
    split evenly so that no camera can be chosen.
    """
    images: list[tuple[str, np.ndarray | None]] = [(str(p), read_image(p)) for p in paths]
    missing = {str(p) for p in paths if not Path(p).is_file()}
    sizes = Counter((img.shape[1], img.shape[0]) for _, img in images if img is not None)
    if not sizes:
        raise InputError(None, "IMAGES", f"none of the {len(images)} images could be read as an image: "
                         + ", ".join(p for p, _ in images[:5]) + (" ..." if len(images) > 5 else ""))
    if size is None:
        ranked = sizes.most_common()
        if len(ranked) > 1 and ranked[0][1] == ranked[1][1]:
            listing = ", ".join(f"{w}x{h} ({n})" for (w, h), n in ranked)
            raise InputError(None, "IMAGES", f"images of different sizes: {listing}; "
                             "expected the pictures of one camera, all of one size")
        size = ranked[0][0]
    detections: list[Detection] = []
    rejected: list[tuple[str, str]] = []
    for path, img in images:
        if img is None:
            rejected.append((path, "not found" if path in missing else "unreadable"))
            continue
        wh = (img.shape[1], img.shape[0])
        if wh != size:
            rejected.append((path, f"different size {wh[0]}x{wh[1]}, expected {size[0]}x{size[1]}"))
            continue
        corners = find_corners(img, board)
        if corners is None:
            rejected.append((path, f"no {board} board found"))
            continue
        detections.append(Detection(path, corners, wh))
    return detections, rejected, size
