"""The drivers a mission names, assembled: the rover, the obstacle sensor and, in the simulator,
the simulation that owns both."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from aroa_bt.app.mission import Mission
from aroa_bt.core.clock import Clock, ManualClock, WallClock
from aroa_bt.core.errors import InputError
from aroa_bt.drivers.rover import RoverDriver
from aroa_bt.perception.detector import Detector
from aroa_bt.perception.sensor import DepthObstacleSensor, ObstacleSensor


@dataclass
class Rig:
    clock: Clock
    rover: RoverDriver
    obstacles: ObstacleSensor
    sim: Any = None
    _closers: list[Callable[[], None]] = field(default_factory=list)

    def close(self) -> None:
        for close in self._closers:
            try:
                close()
            except Exception:  # closing is best effort; STOP was already sent
                pass


def build_rig(mission: Mission, fast: bool = False, seed: int = 0) -> Rig:
    params = mission.params
    if mission.uses_sim:
        from aroa_bt.drivers.sim.simulation import Simulation
        from aroa_bt.drivers.sim.world import World, load_world

        clock = ManualClock(pace=0.0 if fast else 1.0)
        world = load_world(mission.world) if mission.world else World()
        sim = Simulation(world, clock, params, seed=seed, start=mission.start)
        sensor = DepthObstacleSensor(sim.camera, Detector.from_params(sim.camera.model, params))
        return Rig(clock, sim.rover, sensor, sim, [sim.rover.close, sim.camera.close])

    clock = WallClock()
    # Every file is read before any device opens: a bad one must not leave a camera streaming.
    model, correction = _camera_files(mission)
    camera, model = _hardware_camera(mission, clock, model)
    sensor = DepthObstacleSensor(camera, Detector.from_params(model, params, correction))
    try:
        rover = _hardware_rover(mission, clock)  # opened last: every file is checked before the link
    except BaseException:
        camera.close()  # a rover that cannot be reached must not leave the camera streaming
        raise
    return Rig(clock, rover, sensor, None, [rover.close, camera.close])


def _hardware_rover(mission: Mission, clock: Clock) -> RoverDriver:
    cfg = mission.rover
    from aroa_bt.drivers.arduino import ArduinoRover

    p = mission.params
    link = {"connect_timeout": p.connect_timeout, "resend_period": p.command_resend_period,
            "missing_ack_limit": int(p.missing_ack_limit)}
    if "baud" in cfg:
        return ArduinoRover(cfg["port"], cfg["baud"], clock, **link)
    return ArduinoRover(cfg["port"], clock=clock, **link)


def _camera_files(mission: Mission):
    """(camera model or None, depth correction or None) from the files the mission names."""
    from aroa_bt.perception.camera_model import load_camera_model
    from aroa_bt.perception.depth_correction import load_depth_correction

    cfg, base = mission.camera, mission.file.parent
    # A calibration file, when the mission names one, overrides the device's own intrinsics.
    model = load_camera_model(base / cfg["calibration"]) if "calibration" in cfg else None
    correction = load_depth_correction(base / cfg["depth_correction"]) if "depth_correction" in cfg else None
    return model, correction


def _hardware_camera(mission: Mission, clock: Clock, model):
    cfg, f = mission.camera, str(mission.file)
    if cfg["driver"] == "kinect2":
        from aroa_bt.drivers.kinect2 import Kinect2Camera

        cam = Kinect2Camera(clock, model, serial=cfg.get("serial"), camera_timeout=mission.params.camera_timeout)
        return cam, cam.model
    if cfg["driver"] == "replay":
        from aroa_bt.drivers.replay import ReplayCamera

        if "source" not in cfg:
            raise InputError(f, "camera.source", "missing; expected a folder or file of depth frames")
        scale = cfg.get("depth_scale")
        # Without a calibration file, a recording's own camera_info gives the model (else the Kinect v2's).
        cam = ReplayCamera(mission.file.parent / cfg["source"], clock, model,
                           depth_scale=float(scale) if scale is not None else None,
                           rate_hz=float(cfg.get("rate", 30.0)), loop=bool(cfg.get("loop", True)),
                           camera_timeout=mission.params.camera_timeout, topic=cfg.get("topic"))
        return cam, cam.camera
    raise InputError(f, "camera.driver", f"no hardware camera driver {cfg['driver']!r}")
