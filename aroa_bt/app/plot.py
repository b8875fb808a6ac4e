"""The run seen from above, drawn with OpenCV: obstacles, waypoints, inserted waypoints, the true
and the estimated paths, the collisions, the start with its heading and the rover's footprint at
the end, on axes numbered in metres. Mission frame: x to the right, y up the image."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from aroa_bt.app.runner import Result, Run
from aroa_bt.core.frames import advance, rover_to_mission
from aroa_bt.core.zones import KEEPOUT, SLOW
from aroa_bt.drivers.rover import Pose

_BG, _GRID, _AXIS = (255, 255, 255), (235, 235, 235), (90, 90, 90)
_OBST, _WP, _INS = (90, 90, 90), (200, 80, 0), (200, 0, 200)
_TRUE, _EST, _COLL = (0, 150, 0), (0, 140, 255), (0, 0, 230)
_START, _ROVER = (0, 0, 0), (40, 40, 40)
_KEEPOUT, _SLOW = (60, 60, 220), (0, 170, 240)
_FONT = cv2.FONT_HERSHEY_SIMPLEX
#: Margins, px: the title above, the axis numbers left and below.
_TOP, _LEFT, _BOTTOM, _RIGHT = 44, 56, 44, 16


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


def footprint(pose: Pose, length: float, width: float) -> np.ndarray:
    """The rover's footprint (4 x 2, mission frame) at ``pose``, centred on its reference point."""
    corners = [(-width / 2, length / 2), (width / 2, length / 2), (width / 2, -length / 2), (-width / 2, -length / 2)]
    return np.array([rover_to_mission(pose.x, pose.y, pose.heading, o, f) for o, f in corners])


def tick_step(span: float) -> float:
    """A grid step, m, of 1, 2 or 5 times a power of ten, giving 4 to 10 lines over ``span``."""
    for step in (0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0):
        if span / step <= 10:
            return step
    return 10 ** math.ceil(math.log10(span / 10))


@dataclass(frozen=True)
class PlotFrame:
    """Where the mission frame lands in the image: ``px(x, y)`` in pixels."""

    lo: tuple[float, float]
    hi: tuple[float, float]
    scale: float  # px per m
    size: int
    step: float

    @classmethod
    def square(cls, lo: tuple[float, float], span: float, size: int) -> "PlotFrame":
        """A square ``span`` m wide from ``lo`` (m), drawn in an image ``size`` px wide within the
        margins, with grid steps to suit."""
        scale = (size - max(_LEFT + _RIGHT, _TOP + _BOTTOM)) / span
        return cls((float(lo[0]), float(lo[1])), (float(lo[0] + span), float(lo[1] + span)), scale, size,
                   tick_step(span))

    @property
    def title_at(self) -> tuple[int, int]:
        """Where a title goes, px: above the plot, at its left margin."""
        return _LEFT, 28

    def grid(self) -> tuple[np.ndarray, np.ndarray]:
        """The grid lines' x and y (m), at the frame's steps within it."""
        step, lo, hi = self.step, self.lo, self.hi
        return (np.arange(math.ceil(lo[0] / step) * step, hi[0] + 1e-9, step),
                np.arange(math.ceil(lo[1] / step) * step, hi[1] + 1e-9, step))

    def px(self, x: float, y: float) -> tuple[int, int]:
        return (int(round(_LEFT + (x - self.lo[0]) * self.scale)),
                int(round(self.size - _BOTTOM - (y - self.lo[1]) * self.scale)))


def final_pose(run: Run) -> Pose | None:
    """The rover at the end: the simulator's truth, else the pose it last reported."""
    if run.sim is not None:
        return run.sim.true_pose
    snap = run.snapshot
    return snap.pose if snap is not None else None


def plot_image(run: Run, result: Result, size: int = 800) -> tuple[np.ndarray, PlotFrame]:
    """The plot as a BGR image and where the mission frame lies in it."""
    sim = run.sim
    p = run.params
    start = run.mission.start
    end = final_pose(run)
    pts = [(w.x, w.y) for w in run.mission.waypoints] + [(w.x, w.y) for w in run.route.inserted]
    pts += [(q[1], q[2]) for q in run.estimated_path] + [(start.x, start.y)]
    polys = []
    if sim is not None:
        pts += [(q[1], q[2]) for q in sim.true_path]
        polys = [_obstacle_outline(ob) for ob in sim.world.obstacles]
        for poly in polys:
            pts += [tuple(q) for q in poly]
    zones = run.mission.zones
    pts += [q for z in zones for q in z.polygon]
    rover = footprint(end, p.robot_length, p.robot_width) if end is not None else None
    if rover is not None:
        pts += [tuple(q) for q in rover]
    xy = np.array(pts, dtype=float)
    lo, hi = xy.min(axis=0) - 0.3, xy.max(axis=0) + 0.3
    span = float(max(hi - lo))
    centre = (lo + hi) / 2
    lo, hi = centre - span / 2, centre + span / 2  # square, content centred
    frame = PlotFrame.square((lo[0], lo[1]), span, size)
    px = frame.px
    img = np.full((size, size, 3), _BG, np.uint8)

    xs, ys = frame.grid()
    for gx in xs:
        cv2.line(img, px(gx, lo[1]), px(gx, hi[1]), _GRID, 1)
    for gy in ys:
        cv2.line(img, px(lo[0], gy), px(hi[0], gy), _GRID, 1)
    draw_axes(img, frame, xs, ys)
    if zones:  # under everything else, half shaded: keepout red, slow orange
        shade = img.copy()
        for z in zones:
            cv2.fillPoly(shade, [np.array([px(*q) for q in z.polygon], np.int32)], _KEEPOUT if z.type == KEEPOUT else _SLOW)
        img = cv2.addWeighted(shade, 0.35, img, 0.65, 0.0)
        for z in zones:
            cv2.polylines(img, [np.array([px(*q) for q in z.polygon], np.int32)], True,
                          _KEEPOUT if z.type == KEEPOUT else _SLOW, 2, cv2.LINE_AA)
    for poly in polys:
        cv2.fillPoly(img, [np.array([px(*q) for q in poly], np.int32)], _OBST)
    for series, colour in ((sim.true_path if sim is not None else [], _TRUE), (run.estimated_path, _EST)):
        if len(series) > 1:
            cv2.polylines(img, [np.array([px(q[1], q[2]) for q in series], np.int32)], False, colour, 2, cv2.LINE_AA)
    route = [(start.x, start.y)] + [(w.x, w.y) for w in run.mission.waypoints]
    cv2.polylines(img, [np.array([px(*q) for q in route], np.int32)], False, _WP, 1, cv2.LINE_AA)
    for w in run.mission.waypoints:
        cv2.circle(img, px(w.x, w.y), 6, _WP, 2, cv2.LINE_AA)
    for w in run.route.inserted:
        cv2.drawMarker(img, px(w.x, w.y), _INS, cv2.MARKER_DIAMOND, 14, 2)
    for c in getattr(sim, "collision_points", []) or []:
        cv2.drawMarker(img, px(c[0], c[1]), _COLL, cv2.MARKER_TILTED_CROSS, 16, 3)
    # The start: a filled triangle pointing along the start heading.
    tip = advance(start.x, start.y, start.heading, 0.14)
    left = rover_to_mission(start.x, start.y, start.heading, -0.05, -0.04)
    right = rover_to_mission(start.x, start.y, start.heading, 0.05, -0.04)
    cv2.fillPoly(img, [np.array([px(*tip), px(*left), px(*right)], np.int32)], _START, cv2.LINE_AA)
    # The rover where it ended: its footprint and a line from its centre to its front.
    if rover is not None:
        cv2.polylines(img, [np.array([px(*q) for q in rover], np.int32)], True, _ROVER, 2, cv2.LINE_AA)
        cv2.line(img, px(end.x, end.y), px(*advance(end.x, end.y, end.heading, p.robot_length / 2)), _ROVER, 2,
                 cv2.LINE_AA)
    status = ("arrived" if result.arrived else "not arrived") + f" in {result.sim_time_s:.1f} s"
    cv2.putText(img, f"{run.mission.name}: {status}", frame.title_at, _FONT, 0.65, (0, 0, 0), 1, cv2.LINE_AA)
    legend = [("waypoints", _WP), ("inserted", _INS), ("true path", _TRUE), ("estimated path", _EST),
              (f"collisions: {result.collisions}", _COLL), ("obstacles", _OBST), ("start, end", _START)]
    legend += [(name, colour) for name, colour, kind in (("keepout", _KEEPOUT, KEEPOUT), ("slow", _SLOW, SLOW))
               if any(z.type == kind for z in zones)]
    for i, (text, colour) in enumerate(legend):
        cv2.putText(img, text, (_LEFT + 8, _TOP + 18 + 18 * i), _FONT, 0.45, colour, 1, cv2.LINE_AA)
    return img, frame


def draw_axes(img: np.ndarray, frame: PlotFrame, xs: np.ndarray, ys: np.ndarray) -> None:
    """The plot's border, numbers in metres at every grid line, and the axis names."""
    px, lo, hi = frame.px, frame.lo, frame.hi
    cv2.rectangle(img, px(lo[0], hi[1]), px(hi[0], lo[1]), _AXIS, 1)
    digits = 0 if frame.step >= 1 else 1 if frame.step * 10 == round(frame.step * 10) else 2
    bottom = px(lo[0], lo[1])[1]
    for gx in xs:
        label = f"{gx:.{digits}f}"
        (w, _), _ = cv2.getTextSize(label, _FONT, 0.4, 1)
        x = px(gx, lo[1])[0]
        cv2.line(img, (x, bottom), (x, bottom + 4), _AXIS, 1)
        cv2.putText(img, label, (x - w // 2, bottom + 17), _FONT, 0.4, _AXIS, 1, cv2.LINE_AA)
    left = px(lo[0], lo[1])[0]
    for gy in ys:
        label = f"{gy:.{digits}f}"
        (w, h), _ = cv2.getTextSize(label, _FONT, 0.4, 1)
        y = px(lo[0], gy)[1]
        cv2.line(img, (left - 4, y), (left, y), _AXIS, 1)
        cv2.putText(img, label, (left - 7 - w, y + h // 2), _FONT, 0.4, _AXIS, 1, cv2.LINE_AA)
    size = frame.size
    cv2.putText(img, "x (m), right", (size // 2 - 40, size - 10), _FONT, 0.45, _AXIS, 1, cv2.LINE_AA)
    cv2.putText(img, "y (m)", (6, _TOP - 8), _FONT, 0.45, _AXIS, 1, cv2.LINE_AA)


def plot_run(run: Run, result: Result, path: str | Path, size: int = 800) -> Path:
    img, _ = plot_image(run, result, size)
    out = Path(path)
    if not cv2.imwrite(str(out), img):
        raise OSError(f"cannot write the plot to {out}")
    return out
