"""Synthetic calibration data with a known truth: chessboard pictures and depth frames.

Chessboard pictures are rendered per pixel through the distortion model: every pixel of the
(distorted) image is undistorted to its viewing ray, the ray meets the board plane, and the board
there is sampled with an edge ramp one pixel wide (a box filter), so corners land where the true
camera projects them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from aroa_bt.calibration.chessboard import Board
from aroa_bt.perception.camera_model import CameraModel
from aroa_bt.perception.geometry import Mount


@dataclass(frozen=True)
class TrueCamera:
    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray

    @property
    def model(self) -> CameraModel:
        return CameraModel(self.width, self.height, float(self.K[0, 0]), float(self.K[1, 1]),
                           float(self.K[0, 2]), float(self.K[1, 2]), tuple(float(x) for x in self.dist))


def camera(width=640, height=480, fx=525.0, fy=520.0, cx=322.0, cy=236.0,
           dist=(-0.25, 0.08, 0.001, -0.0015, -0.01)) -> TrueCamera:
    return TrueCamera(width, height, np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), np.array(dist, float))


def _ramp(d_px: np.ndarray) -> np.ndarray:
    """Fraction of a one-pixel box on the positive side of an edge d_px pixels away."""
    return np.clip(d_px + 0.5, 0.0, 1.0)


def undistort_points(pix: np.ndarray, K: np.ndarray, dist: np.ndarray, crit: tuple) -> np.ndarray:
    """cv2.undistortPoints with termination criteria: undistortPointsIter in OpenCV 4, folded into undistortPoints in 5."""
    if hasattr(cv2, "undistortPointsIter"):
        return cv2.undistortPointsIter(pix, K, dist, None, None, crit)
    return cv2.undistortPoints(pix, K, dist, None, None, None, crit)


@functools.lru_cache(maxsize=4)
def _ray_map(w: int, h: int, k: tuple, dist: tuple) -> np.ndarray:
    """Undistorted normalised coordinates of every pixel (the same for every pose)."""
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pix = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    K = np.array(k, float).reshape(3, 3)
    return undistort_points(pix, K, np.array(dist, float), crit).reshape(h, w, 2)


def render_board(cam: TrueCamera, board: Board, rvec, tvec, noise: float = 1.5, seed: int = 0,
                 margin: float = 0.6) -> np.ndarray:
    """8-bit picture of ``board`` at pose (rvec, tvec) (board -> camera), white border of
    ``margin`` squares, grey background."""
    w, h = cam.width, cam.height
    xy = _ray_map(w, h, tuple(cam.K.ravel()), tuple(cam.dist))
    R, _ = cv2.Rodrigues(np.asarray(rvec, float))
    H = np.column_stack([R[:, 0], R[:, 1], np.asarray(tvec, float).ravel()])
    Hi = np.linalg.inv(H)
    ray = np.stack([xy[..., 0], xy[..., 1], np.ones((h, w))], axis=-1)
    b = ray @ Hi.T
    sx = b[..., 0] / b[..., 2] / board.square  # board coordinates in squares
    sy = b[..., 1] / b[..., 2] / board.square
    # Board units per pixel, for one-pixel wide edges.
    fx_ = np.hypot(*np.gradient(sx)) + 1e-12
    fy_ = np.hypot(*np.gradient(sy)) + 1e-12
    gx = 2.0 * _ramp(np.sin(np.pi * sx) / np.pi / fx_) - 1.0
    gy = 2.0 * _ramp(np.sin(np.pi * sy) / np.pi / fy_) - 1.0
    checker = 0.5 - 0.5 * gx * gy  # 1 = white; the square at (0, 0)..(1, 1) is black

    def inside(lo_x, hi_x, lo_y, hi_y):
        ix = _ramp(np.minimum(sx - lo_x, hi_x - sx) / fx_)
        iy = _ramp(np.minimum(sy - lo_y, hi_y - sy) / fy_)
        return ix * iy

    sq = inside(-1.0, board.cols, -1.0, board.rows)
    pad = inside(-1.0 - margin, board.cols + margin, -1.0 - margin, board.rows + margin)
    img = sq * checker + (pad - sq) * 1.0 + (1.0 - pad) * 0.45
    img = 25.0 + 200.0 * img
    img = cv2.GaussianBlur(img, (0, 0), 0.5)
    img += np.random.default_rng(seed).normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def board_outline(board: Board, margin: float = 0.6) -> np.ndarray:
    s = board.square
    lo, hx, hy = -(1 + margin) * s, (board.cols + margin) * s, (board.rows + margin) * s
    return np.array([[lo, lo, 0], [hx, lo, 0], [hx, hy, 0], [lo, hy, 0]], float)


def random_poses(cam: TrueCamera, board: Board, n: int, seed: int = 1, dist_range=(0.45, 0.8),
                 max_tilt_deg: float = 40.0, anchors: list[tuple[int, int]] | None = None
                 ) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` board poses (rvec, tvec) with the whole board (and its border) in view, tilted up to
    ``max_tilt_deg``: each is pushed as far as it fits towards one of the ``anchors`` in turn
    (-1, 0, +1 in x and y: by default the image's corners, edge midpoints and centre), so the
    corners cover the image out to its edges."""
    rng = np.random.default_rng(seed)
    centre = np.array([(board.cols - 1) * board.square / 2, (board.rows - 1) * board.square / 2, 0.0])
    outline = board_outline(board)
    if anchors is None:
        anchors = [(-1, -1), (1, 1), (1, -1), (-1, 1), (0, -1), (0, 1), (-1, 0), (1, 0), (0, 0)]
    poses = []
    while len(poses) < n:
        ax, ay = anchors[len(poses) % len(anchors)]
        for _ in range(2000):
            tilt = np.radians(rng.uniform(-max_tilt_deg, max_tilt_deg, 2))
            spin = np.radians(rng.uniform(-30, 30))
            R = cv2.Rodrigues(np.array([tilt[0], tilt[1], 0.0]))[0] @ cv2.Rodrigues(np.array([0, 0, spin]))[0]
            z = rng.uniform(*dist_range)
            rvec = cv2.Rodrigues(R)[0].ravel()
            t = np.array([0.0, 0.0, z]) - R @ centre
            if not in_view(cam, outline, rvec, t, border=3):
                continue
            # Slide towards the anchor along x, then y, while the board stays in view.
            for axis, sign in ((0, ax), (1, ay)):
                step = np.zeros(3)
                step[axis] = sign * 0.005 * z
                while sign and in_view(cam, outline, rvec, t + step, border=3):
                    t = t + step
            poses.append((rvec, t))
            break
        else:
            raise AssertionError("could not place the board")
    return poses


def in_view(cam: TrueCamera, pts: np.ndarray, rvec, tvec, border: float = 0.0) -> bool:
    R = cv2.Rodrigues(np.asarray(rvec, float))[0]
    if np.any((pts @ R.T + tvec)[:, 2] <= 0.05):
        return False
    # Densely sampled outline: the distortion bends straight edges.
    dense = np.concatenate([np.linspace(pts[i], pts[(i + 1) % 4], 20) for i in range(4)])
    uv = cv2.projectPoints(dense, np.asarray(rvec, float), np.asarray(tvec, float), cam.K, cam.dist)[0].reshape(-1, 2)
    return bool(np.all((uv[:, 0] >= border) & (uv[:, 0] <= cam.width - 1 - border)
                       & (uv[:, 1] >= border) & (uv[:, 1] <= cam.height - 1 - border)))


def true_corners(cam: TrueCamera, board: Board, rvec, tvec) -> np.ndarray:
    return cv2.projectPoints(board.object_points().astype(float), np.asarray(rvec, float),
                             np.asarray(tvec, float), cam.K, cam.dist)[0].reshape(-1, 2)


def _grid_rays(true: TrueCamera, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Pixels on a grid over the true image and their undistorted viewing rays (z = 1)."""
    u, v = np.meshgrid(np.linspace(margin, true.width - 1 - margin, 33),
                       np.linspace(margin, true.height - 1 - margin, 25))
    pix = np.stack([u.ravel(), v.ravel()], axis=1)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    xy = undistort_points(pix.reshape(-1, 1, 2), true.K, true.dist, crit).reshape(-1, 2)
    return pix, np.column_stack([xy, np.ones(len(xy))])


def _project(model_k: np.ndarray, dist, rays: np.ndarray) -> np.ndarray:
    d = np.zeros(5)
    d[:len(dist)] = dist
    return cv2.projectPoints(rays, np.zeros(3), np.zeros(3), model_k, d)[0].reshape(-1, 2)


def model_k(model: CameraModel) -> np.ndarray:
    return np.array([[model.fx, 0, model.cx], [0, model.fy, model.cy], [0, 0, 1.0]])


def projection_difference(true: TrueCamera, model: CameraModel, margin: float = 0.0) -> float:
    """Largest distance, px, between where the true camera and ``model`` project the same viewing
    rays, over a grid covering the true image (intrinsics and distortion together)."""
    pix, r = _grid_rays(true, margin)
    est = _project(model_k(model), model.dist, r)
    return float(np.max(np.linalg.norm(est - pix, axis=1)))


def distortion_difference(true: TrueCamera, model: CameraModel, margin: float = 0.0) -> float:
    """Largest difference, px, between the displacement the true distortion and ``model``'s give
    the same viewing rays (distorted minus pinhole projection), over the whole image."""
    pix, r = _grid_rays(true, margin)
    k = model_k(model)
    shift_true = pix - _project(true.K, (), r)
    shift_est = _project(k, model.dist, r) - _project(k, (), r)
    return float(np.max(np.linalg.norm(shift_est - shift_true, axis=1)))


# --- depth frames ---------------------------------------------------------------------------

def rays(model: CameraModel) -> np.ndarray:
    """HxWx3 viewing rays (z = 1) of every pixel, through the model's distortion."""
    k = (model.fx, 0.0, model.cx, 0.0, model.fy, model.cy, 0.0, 0.0, 1.0)
    xy = _ray_map(model.width, model.height, k, tuple(model.dist) or (0.0,) * 5)
    return np.concatenate([xy, np.ones(xy.shape[:2] + (1,))], axis=-1)


def norm_coords(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    xn = (np.arange(width) - (width - 1) / 2) / ((width - 1) / 2)
    yn = (np.arange(height) - (height - 1) / 2) / ((height - 1) / 2)
    return np.meshgrid(xn, yn)


def wall_depth(model: CameraModel, distance: float, bias: tuple[float, float, float] = (0.0, 0.0, 0.0),
               noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """Measured depth (m, float32) of a wall square to the optical axis at ``distance``: the
    camera reads ``distance + a + b x_norm + c y_norm`` (plus noise)."""
    xn, yn = norm_coords(model.width, model.height)
    a, b, c = bias
    d = distance + a + b * xn + c * yn
    d = d + np.random.default_rng(seed).normal(0.0, noise, d.shape)
    return d.astype(np.float32)


def floor_depth(model: CameraModel, mount: Mount, noise: float = 0.0, seed: int = 0,
                max_range: float = 4.5) -> np.ndarray:
    """Depth (m, float32, 0 = no return) of the empty floor seen by a camera on ``mount``."""
    up_cam = mount.rotation()[2]  # the floor normal (rover +z) in the camera frame
    r = rays(model)
    denom = r @ up_cam
    with np.errstate(divide="ignore", invalid="ignore"):
        z = -mount.height / denom
    z = np.where((denom < -1e-9) & (z > 0) & (z < max_range), z, 0.0)
    z = z + np.where(z > 0, np.random.default_rng(seed).normal(0.0, noise, z.shape), 0.0)
    return z.astype(np.float32)
