"""Depth bias of the time-of-flight camera and its linear drift across the image (SPEC 8).

Each frame shows a flat wall square to the optical axis at a known distance D, so every pixel
should read z = D. The error ``D - z`` over all pixels of all frames is fitted by least squares
to ``a + b x_norm + c y_norm`` (the perception module's ``DepthCorrection``, normalised image
coordinates in [-1, 1]); adding it to a measured depth corrects it. Before the fit each frame is
checked: enough valid pixels, a wall that is flat (RMS distance to its least-squares plane) and
that faces the camera (a tilted wall would read as drift).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from aroa_bt.calibration.depth_io import back_project, ray_grids
from aroa_bt.calibration.planes import fit_plane
from aroa_bt.core.errors import InputError
from aroa_bt.perception.camera_model import CameraModel
from aroa_bt.perception.depth_correction import DepthCorrection

MIN_FRAMES = 2
#: Fraction of the image that must hold valid depth: the wall should fill the view.
MIN_VALID_FRACTION = 0.2
#: RMS distance of the wall's points to their plane beyond which the wall is not flat, m. The
#: Kinect v2's noise is a few millimetres at 1-4 m; furniture or a corner gives centimetres.
FLAT_TOLERANCE = 0.012
#: Largest angle between the wall's normal and the optical axis, deg. The drift the thesis saw
#: (a few cm across the image) tilts the apparent wall by about 3 deg.
MAX_TILT_DEG = 10.0


@dataclass
class DepthBiasResult:
    correction: DepthCorrection
    rms: float  # m, residual after correction, all pixels
    max_abs: float  # m
    n_points: int
    mean_error: list[float] = field(default_factory=list)  # per frame, D - mean(z) before, m
    flatness: list[float] = field(default_factory=list)  # per frame, plane-fit RMS, m
    tilt_deg: list[float] = field(default_factory=list)  # per frame, wall normal to optical axis
    rms_before: float = 0.0

    def to_dict(self) -> dict:
        c = self.correction
        return {"a": c.a, "b": c.b, "c": c.c, "shift_m": c.shift_m,
                "rms": self.rms, "max": self.max_abs, "rms_before": self.rms_before,
                "n_points": self.n_points, "mean_error": self.mean_error,
                "flatness": self.flatness, "tilt_deg": self.tilt_deg}


def check_wall(depth: np.ndarray, rays: tuple[np.ndarray, np.ndarray],
               name: str) -> tuple[float, float, np.ndarray]:
    """(plane-fit RMS, tilt deg, flat indices of the valid pixels) of one wall frame; InputError
    when it is no flat facing wall."""
    pts, idx = back_project(depth, rays)
    frac = len(pts) / depth.size
    if frac < MIN_VALID_FRACTION:
        raise InputError(name, None, f"only {frac:.0%} of the pixels have depth, expected at least "
                         f"{MIN_VALID_FRACTION:.0%}: the wall must fill the view within the camera's range")
    plane = fit_plane(pts)
    rms = float(np.sqrt(np.mean(plane.distances(pts) ** 2)))
    if rms > FLAT_TOLERANCE:
        raise InputError(name, None, f"the wall is not flat: its points lie {rms * 1000:.1f} mm RMS from "
                         f"their plane, expected at most {FLAT_TOLERANCE * 1000:.0f} mm (clear the view of "
                         "anything but the wall)")
    tilt = math.degrees(math.acos(min(1.0, abs(float(plane.normal[2])))))
    if tilt > MAX_TILT_DEG:
        raise InputError(name, None, f"the wall is turned {tilt:.1f} deg from facing the camera, expected at "
                         f"most {MAX_TILT_DEG:.0f} deg: face the camera square to the wall")
    return rms, tilt, idx


def fit_depth_bias(frames: Sequence[np.ndarray], distances: Sequence[float], camera: CameraModel,
                   names: Sequence[str | Path] | None = None) -> DepthBiasResult:
    """Least-squares depth correction from wall frames at known distances (m)."""
    names = [str(n) for n in names] if names is not None else [f"frame {i}" for i in range(len(frames))]
    if len(frames) != len(distances):
        raise InputError(None, "--distances", f"expected one distance per frame: {len(frames)} frames, "
                         f"{len(distances)} distances")
    if len(frames) < MIN_FRAMES:
        raise InputError(None, "FRAMES", f"expected at least {MIN_FRAMES} frames of the wall (better at "
                         f"several distances), got {len(frames)}")
    for i, d in enumerate(distances):
        if not (d > 0 and math.isfinite(d)):
            raise InputError(None, "--distances", f"expected distances > 0 m, got {d!r} (number {i + 1})")
    rays = ray_grids(camera)
    w, h = camera.width, camera.height
    # The correction model's own normalised coordinates, so the fit and its use agree.
    xn = DepthCorrection(b=1.0).map_for_size(w, h).ravel()
    yn = DepthCorrection(c=1.0).map_for_size(w, h).ravel()
    flat, tilts, means, cols, errs = [], [], [], [], []
    for depth, dist, name in zip(frames, distances, names):
        # The pixels the wall check kept (finite and > 0): a 0 is "no reading", not a depth.
        rms, tilt, valid = check_wall(depth, rays, name)
        flat.append(rms)
        tilts.append(tilt)
        err = dist - depth.ravel()[valid].astype(np.float64)
        means.append(float(err.mean()))
        cols.append(valid)
        errs.append(err)
    idx = np.concatenate(cols)
    e = np.concatenate(errs)
    design = np.column_stack([np.ones(len(idx)), xn[idx], yn[idx]])
    coef, *_ = np.linalg.lstsq(design, e, rcond=None)
    resid = e - design @ coef
    correction = DepthCorrection(shift_m=0.0, a=float(coef[0]), b=float(coef[1]), c=float(coef[2]))
    return DepthBiasResult(correction, rms=float(np.sqrt(np.mean(resid ** 2))), max_abs=float(np.max(np.abs(resid))),
                           n_points=int(len(e)), mean_error=means, flatness=flat, tilt_deg=tilts,
                           rms_before=float(np.sqrt(np.mean(e ** 2))))
