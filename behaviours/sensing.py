"""Sensing: one snapshot of the rover and its camera onto the blackboard at the top of each tick,
and the local map folded from it.

Only the snapshot's nodes read the drivers (through the context); every other leaf reads their ports.
"""

from __future__ import annotations

import math

import numpy as np
from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.behaviours.path import MAP_PORT
from aroa_bt.drivers.link import SentCommand
from aroa_bt.drivers.rover import LinkHealth, Pose, Telemetry

from aroa_bt.core.frames import wrap_deg
from aroa_bt.perception.depth_camera import CameraHealth, DepthFrame
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.scan import ObstacleScan


class SenseRover(AroaBehaviour):
    """Publishes the rover's latest telemetry and pose, the link's health and the last command
    sent. Always SUCCESS: judging them is the guard's job."""

    OUTPUT_PORTS = {
        "pose": port(Pose, "estimated pose, mission frame"),
        "telemetry": port(Telemetry, "the latest telemetry as received"),
        "link": port(LinkHealth, "the rover link's health", required=False),
        "sent": port(SentCommand, "the last command sent to the rover", required=False),
        "winding": port(float, "net rotation of the heading since the first pose, deg, + clockwise", required=False),
    }

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        self._winding = 0.0
        self._last_heading: float | None = None

    def update(self) -> Status:
        link = self.ctx.link
        self._set_output("link", link.health())
        self._set_output("sent", link.sent)
        tel = link.telemetry()
        if tel is not None:
            self._set_output("telemetry", tel)
            self._set_output("pose", tel.pose)
            h = tel.pose.heading
            if self._last_heading is not None:
                # Telemetry comes at 20 Hz and a turn is under 40 deg/s: no step is near 180 deg.
                self._winding += wrap_deg(h - self._last_heading)
            self._last_heading = h
            self._set_output("winding", self._winding)
            self.feedback_message = f"({tel.pose.x:.2f}, {tel.pose.y:.2f}) {tel.pose.heading:.1f} deg {tel.state.name}"
        else:
            self.feedback_message = "no telemetry yet"
        return Status.SUCCESS


class SenseObstacles(AroaBehaviour):
    """Publishes the obstacle scan of the newest depth frame (detection runs once per frame) and
    the camera's health."""

    OUTPUT_PORTS = {
        "scan": port(ObstacleScan, "obstacle scan of the newest frame"),
        "camera": port(CameraHealth, "the depth camera's health", required=False),
        "depth": port(DepthFrame, "the depth frame of the scan (for the views and recorders)", required=False),
    }

    def update(self) -> Status:
        sensor = self.ctx.obstacles
        self._set_output("camera", sensor.health())
        scan = sensor.latest_scan()
        frame = sensor.latest_frame() if hasattr(sensor, "latest_frame") else None
        if frame is not None:
            self._set_output("depth", frame)
        if scan is not None:
            self._set_output("scan", scan)
            self.feedback_message = (f"frame {scan.seq}: valid {scan.valid_fraction:.0%}"
                                     + (" BLIND" if scan.blind else f", nearest {scan.nearest:.2f} m"))
        else:
            self.feedback_message = "no frame yet"
        return Status.SUCCESS


class UpdateMap(AroaBehaviour):
    """Sense: folds the newest scan and the front IR rangers into the local map at the pose (the
    scan at ``scan_pose``, the pose at its frame's time, when wired; not at all while that is not
    a number: the localisation is lost or suspects the rover was moved)."""

    INPUT_PORTS = {"pose": port(Pose, "estimated pose", required=False),
                   "scan_pose": port(Pose, "estimated pose at the scan's time", required=False),
                   "scan": port(ObstacleScan, "latest obstacle scan", required=False),
                   "telemetry": port(Telemetry, "latest telemetry (IR rangers)", required=False)}
    OUTPUT_PORTS = dict(MAP_PORT)

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        self.map = LocalMap(context.params)
        if context.prior_map is not None:
            self.map.load_prior(*context.prior_map)

    def update(self) -> Status:
        pose, tel = self.read("pose"), self.read("telemetry")
        finite = pose is not None and all(math.isfinite(v) for v in (pose.x, pose.y, pose.heading))
        if finite and tel is not None and tel.pose_valid:  # a pose not a number: the safety judge stops
            scan, scan_pose = self.read("scan"), self.read("scan_pose")
            if scan_pose is not None and not all(math.isfinite(v) for v in (scan_pose.x, scan_pose.y, scan_pose.heading)):
                scan = None  # the localisation does not vouch for where the scan was seen from
            self.map.update(pose, scan, tel.ir_ranges, self.ctx.clock.now(), scan_pose)
        self._set_output("local_map", self.map)
        self.feedback_message = f"{np.count_nonzero(self.map.occupied())} cells occupied"
        return Status.SUCCESS
