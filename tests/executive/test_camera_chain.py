"""Recorded frames through the real detection to the safety guard: a stall, a dropped frame and an
all-invalid frame each stop the rover."""

from __future__ import annotations

import numpy as np

from aroa_bt.drivers.replay import ReplayCamera
from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.drivers.sim.render import DepthRenderer
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR
from aroa_bt.perception.detector import Detector
from aroa_bt.perception.geometry import Mount
from aroa_bt.perception.sensor import DepthObstacleSensor
from aroa_bt.testing import ManualClock, MockRover, blackboard_get, make_context, seed_route
from aroa_bt.app.tree import load_tree


def test_stall_drop_and_invalid_frame_stop_the_rover(tmp_path):
    params = Params()
    floor = DepthRenderer(Mount.from_params(params), np.random.default_rng(0)).render(Pose(0, 0, 0), [], noisy=False)
    frames = [floor] * 5 + [np.full_like(floor, np.nan)]
    for i, f in enumerate(frames):
        np.save(tmp_path / f"{i:04d}.npy", f)
    clock = ManualClock()
    camera = ReplayCamera(tmp_path, clock, KINECT2_IR, step=True, camera_timeout=params.camera_timeout)
    rover = MockRover(clock)
    ctx = make_context(clock, rover, DepthObstacleSensor(camera, Detector.from_params(KINECT2_IR, params)), params)
    root = load_tree("aroa", ctx)
    seed_route([(0.0, 3.0)])

    def tick(advance: int = 0, dt: float = 1 / 30) -> None:
        clock.advance(dt)
        if advance:
            camera.advance(advance)
        rover.drive(0.003) if rover.commands and rover.commands[-1] == Command.FORWARD else rover.report()
        root.tick_once()

    tick(advance=1)
    assert rover.last[0] == Command.FORWARD
    for _ in range(16):  # no new frame for 0.53 s
        tick()
    assert rover.last[0] == Command.STOP
    assert ctx.record.events[-1].text.startswith("stop: camera: no new frame for 0.5")
    tick(advance=1)
    tick(advance=1)
    assert rover.last[0] == Command.FORWARD
    tick(advance=2)  # one file skipped: a dropped frame
    assert rover.last[0] == Command.STOP and "1 frame(s) dropped" in ctx.record.events[-1].text
    tick(advance=1)  # the all-NaN frame
    assert rover.last[0] == Command.STOP
    assert blackboard_get("/unsafe_reason") == "camera: frame 5 has no valid depth"
