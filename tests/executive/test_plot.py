"""The plot of a run: axes numbered in metres, the start with its heading, the footprint at the
end, the mission's name in the title; checked on the pixels of a real simulated run."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest

from aroa_bt.drivers.rover import Pose
from aroa_bt.app.mission import load_mission
from aroa_bt.app.plot import _BG, _ROVER, _START, _TOP, final_pose, footprint, plot_image, plot_run, tick_step
from aroa_bt.app.rig import build_rig
from aroa_bt.app.runner import QuietView, Result, Run

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@pytest.fixture(scope="module")
def box():
    mission = load_mission(MISSIONS / "box_avoidance.yaml")
    run = Run(mission, build_rig(mission, fast=True, seed=1))
    result = run.execute(QuietView())
    assert result.arrived
    return run, result


def near(img, xy, colour, r: int = 2, tol: int = 40) -> bool:
    x, y = xy
    patch = img[max(0, y - r):y + r + 1, max(0, x - r):x + r + 1].reshape(-1, 3).astype(int)
    return bool((np.abs(patch - np.array(colour)).max(axis=1) <= tol).any())


def inked(img, x0, x1, y0, y1) -> bool:
    patch = img[y0:y1, x0:x1].reshape(-1, 3).astype(int)
    return bool((np.abs(patch - np.array(_BG)).max(axis=1) > 60).any())


def test_tick_steps():
    assert [tick_step(s) for s in (0.8, 2.6, 4.0, 9.0, 30.0)] == [0.1, 0.5, 0.5, 1.0, 5.0]


def test_axes_are_numbered_in_metres(box, tmp_path):
    run, result = box
    img, frame = plot_image(run, result)
    xs = np.arange(np.ceil(frame.lo[0] / frame.step) * frame.step, frame.hi[0], frame.step)
    assert frame.step == 0.5 and len(xs) >= 4
    bottom = frame.px(frame.lo[0], frame.lo[1])[1]
    for gx in xs:  # a number under every vertical grid line
        x = frame.px(gx, 0)[0]
        assert inked(img, x - 6, x + 6, bottom + 6, bottom + 20), gx
    left = frame.px(frame.lo[0], 0)[0]
    for gy in np.arange(np.ceil(frame.lo[1] / frame.step) * frame.step, frame.hi[1], frame.step):
        y = frame.px(0, gy)[1]
        assert inked(img, left - 30, left - 6, y - 5, y + 5), gy
    # Between two numbers, nothing
    x = frame.px(xs[0] + frame.step / 2, 0)[0]
    assert not inked(img, x - 3, x + 3, bottom + 6, bottom + 20)
    assert plot_run(run, result, tmp_path / "p.png").exists()
    assert cv2.imread(str(tmp_path / "p.png")).shape == img.shape


def test_the_title_names_the_mission(box):
    run, result = box
    img, _ = plot_image(run, result)
    other = dataclasses.replace(run.mission, name="Something else entirely")
    saved = run.mission  # the same run drawn again under another name
    try:
        run.mission = other
        img2, _ = plot_image(run, result)
    finally:
        run.mission = saved
    top = slice(0, _TOP - 12)
    assert inked(img, 0, img.shape[1], 0, _TOP - 12)
    assert (img[top] != img2[top]).any() and (img[_TOP:] == img2[_TOP:]).all()


def test_the_footprint_at_the_end(box):
    run, result = box
    img, frame = plot_image(run, result)
    end = final_pose(run)
    assert end == run.sim.true_pose and abs(end.y - 2.0) < 0.15
    corners = footprint(end, run.params.robot_length, run.params.robot_width)
    for a, b in zip(corners, np.roll(corners, -1, axis=0)):  # the middle of each side is drawn
        assert near(img, frame.px(*((a + b) / 2)), _ROVER), (a, b)
    # 0.30 m beside the footprint: not drawn
    assert not near(img, frame.px(end.x + 0.35, end.y), _ROVER, tol=20)


def test_the_start_marker_points_along_the_start_heading():
    mission = load_mission(MISSIONS / "nothing_in_front.yaml")
    mission = dataclasses.replace(mission, start=Pose(0.0, 0.0, 90.0))
    run = Run(mission, build_rig(mission, fast=True))
    result = Result(False, "not run", 0.0, 0.0, 0, 0.0, None, None, 0, None, [], 0, 0, {})
    img, frame = plot_image(run, result)
    # The triangle east of the start (beside the footprint's heading line, drawn along its axis)
    assert near(img, frame.px(0.05, 0.02), _START, r=0, tol=30) and near(img, frame.px(0.05, -0.02), _START, r=0, tol=30)
    assert not near(img, frame.px(-0.10, 0.0), _START, r=1, tol=30)
    assert not near(img, frame.px(0.02, 0.10), _START, r=1, tol=30)
    run.link.stop()
