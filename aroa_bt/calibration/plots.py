"""Pictures of a calibration, drawn with OpenCV: where the board has been seen in the image."""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from aroa_bt.calibration.chessboard import Detection

#: The image area is split in GRID x GRID cells; a cell with fewer corners than this is "thin".
GRID = 6
ENOUGH = 20


def coverage_counts(detections: Sequence[Detection], size: tuple[int, int], grid: int = GRID) -> np.ndarray:
    """Number of detected corners in each cell, (grid rows, grid cols)."""
    w, h = size
    counts = np.zeros((grid, grid), int)
    for d in detections:
        c = np.clip((d.corners[:, 0] * grid / w).astype(int), 0, grid - 1)
        r = np.clip((d.corners[:, 1] * grid / h).astype(int), 0, grid - 1)
        np.add.at(counts, (r, c), 1)
    return counts


def coverage_image(detections: Sequence[Detection], size: tuple[int, int], grid: int = GRID,
                   enough: int = ENOUGH) -> np.ndarray:
    """BGR image of the sensor area: cells shaded red (no corners) to green (enough), the outline
    and corners of every view on top. Red cells are where more pictures are needed (the distortion
    is largest, and least constrained, at the edges)."""
    w, h = size
    scale = max(1.0, 640.0 / w)  # small sensors are drawn larger so the text stays legible
    W, H = int(round(w * scale)), int(round(h * scale))
    img = np.zeros((H, W, 3), np.uint8)
    counts = coverage_counts(detections, size, grid)
    for r in range(grid):
        for c in range(grid):
            f = min(counts[r, c] / float(enough), 1.0)
            colour = (40, int(60 + 120 * f), int(160 * (1.0 - f)) + 40)  # BGR: red -> green
            x0, x1 = int(c * W / grid), int((c + 1) * W / grid)
            y0, y1 = int(r * H / grid), int((r + 1) * H / grid)
            cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), colour, -1)
            cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), (90, 90, 90), 1)
            cv2.putText(img, str(counts[r, c]), (x0 + 4, y1 - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                        (230, 230, 230), 1, cv2.LINE_AA)
    rng = np.random.default_rng(0)
    for d in detections:
        colour = tuple(int(x) for x in rng.integers(120, 256, 3))
        pts = d.corners * scale
        hull = cv2.convexHull(pts.astype(np.float32)).astype(np.int32)
        cv2.polylines(img, [hull], True, colour, 1, cv2.LINE_AA)
        for x, y in pts:
            cv2.circle(img, (int(round(x)), int(round(y))), 2, colour, -1, cv2.LINE_AA)
    thin = int((counts < enough).sum())
    text = f"{len(detections)} views; {thin} of {grid * grid} cells with < {enough} corners (red: take more there)"
    cv2.putText(img, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def write_png(path: str, image: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write {path}")
