"""The run seen from above, drawn with OpenCV: obstacles, waypoints, inserted waypoints, the true
and the estimated paths and the collisions. Mission frame: x to the right, y up the image."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from aroa_bt.runner import Result, Run

_BG, _GRID = (255, 255, 255), (235, 235, 235)
_OBST, _WP, _INS = (90, 90, 90), (200, 80, 0), (200, 0, 200)
_TRUE, _EST, _COLL = (0, 150, 0), (0, 140, 255), (0, 0, 230)


def _obstacle_outline(ob) -> np.ndarray:
    """A closed polygon (N x 2, mission frame) of an obstacle's footprint at its start position."""
    cx, cy = ob.position(0.0) if hasattr(ob, "position") else ob.center
    if hasattr(ob, "radius"):
        a = np.linspace(0, 2 * math.pi, 32, endpoint=False)
        return np.stack([cx + ob.radius * np.cos(a), cy + ob.radius * np.sin(a)], axis=1)
    sx, sy = ob.size
    yaw = math.radians(getattr(ob, "yaw", 0.0))
    corners = np.array([[-sx / 2, -sy / 2], [sx / 2, -sy / 2], [sx / 2, sy / 2], [-sx / 2, sy / 2]])
    # Yaw is clockwise (as headings): rotate by -yaw in the usual x-y sense.
    c, s = math.cos(-yaw), math.sin(-yaw)
    return corners @ np.array([[c, s], [-s, c]]) + [cx, cy]


def plot_run(run: Run, result: Result, path: str | Path, size: int = 800) -> Path:
    sim = run.sim
    pts = [(w.x, w.y) for w in run.mission.waypoints] + [(w.x, w.y) for w in run.route.inserted]
    pts += [(p[1], p[2]) for p in run.estimated_path] + [(run.mission.start.x, run.mission.start.y)]
    polys = []
    if sim is not None:
        pts += [(p[1], p[2]) for p in sim.true_path]
        polys = [_obstacle_outline(ob) for ob in sim.world.obstacles]
        for poly in polys:
            pts += [tuple(p) for p in poly]
    xy = np.array(pts, dtype=float)
    lo, hi = xy.min(axis=0) - 0.3, xy.max(axis=0) + 0.3
    span = max(hi - lo)
    centre = (lo + hi) / 2
    lo, hi = centre - span / 2, centre + span / 2  # square, content centred
    scale = (size - 80) / span
    img = np.full((size, size, 3), _BG, np.uint8)

    def px(x: float, y: float) -> tuple[int, int]:
        return int(40 + (x - lo[0]) * scale), int(size - 40 - (y - lo[1]) * scale)

    step = 0.5
    for gx in np.arange(math.floor(lo[0] / step) * step, hi[0] + step, step):
        cv2.line(img, px(gx, lo[1]), px(gx, hi[1]), _GRID, 1)
    for gy in np.arange(math.floor(lo[1] / step) * step, hi[1] + step, step):
        cv2.line(img, px(lo[0], gy), px(hi[0], gy), _GRID, 1)
    for poly in polys:
        cv2.fillPoly(img, [np.array([px(*p) for p in poly], np.int32)], _OBST)
    for series, colour in ((sim.true_path if sim is not None else [], _TRUE), (run.estimated_path, _EST)):
        if len(series) > 1:
            cv2.polylines(img, [np.array([px(p[1], p[2]) for p in series], np.int32)], False, colour, 2, cv2.LINE_AA)
    route = [(run.mission.start.x, run.mission.start.y)] + [(w.x, w.y) for w in run.mission.waypoints]
    cv2.polylines(img, [np.array([px(*p) for p in route], np.int32)], False, _WP, 1, cv2.LINE_AA)
    for w in run.mission.waypoints:
        cv2.circle(img, px(w.x, w.y), 6, _WP, 2, cv2.LINE_AA)
    for w in run.route.inserted:
        cv2.drawMarker(img, px(w.x, w.y), _INS, cv2.MARKER_DIAMOND, 14, 2)
    for c in getattr(sim, "collision_points", []) or []:
        cv2.drawMarker(img, px(c[0], c[1]), _COLL, cv2.MARKER_TILTED_CROSS, 16, 3)
    legend = [("waypoints", _WP), ("inserted", _INS), ("true path", _TRUE), ("estimated path", _EST),
              (f"collisions: {result.collisions}", _COLL), ("obstacles", _OBST)]
    for i, (text, colour) in enumerate(legend):
        cv2.putText(img, text, (10, 20 + 18 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)
    status = ("arrived" if result.arrived else "not arrived") + f"  {result.sim_time_s:.1f} s"
    cv2.putText(img, status, (size - 260, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, f"grid {step} m, x right, y forward", (10, size - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                (120, 120, 120), 1, cv2.LINE_AA)
    out = Path(path)
    if not cv2.imwrite(str(out), img):
        raise OSError(f"cannot write the plot to {out}")
    return out
