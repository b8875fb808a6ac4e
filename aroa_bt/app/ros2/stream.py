"""The rover's ROS 2 topics from the tick's items: which message goes on which topic, and when.

One place for the live graph (``bridge_process``) and the recording (``aroa_bt.app.recording``),
so both carry the same topics (``topics.PUBLISHED``) with the same messages (``messages``). Pure
CDR: rosbags and numpy, no Zenoh (the recorder runs without the ros2 extra).

Items are ``aroa_bt.app.recording.items``' (``map_to_odom`` in each, ``lasting``, the map that lasts
the mission, when it changed) with ``health`` (``view.extras``) when it changed. Each
call gives ``(topic, run time s, CDR bytes)`` for every message due, the topic relative to the
namespace (``topics.Topic.name``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from aroa_bt.app.ros2.config import NODE_NAME
from aroa_bt.app.ros2.messages import MAP, OPTICAL_FRAME, Messages

#: At most this often: diagnostics, s (the map that lasts the mission is made again at most once
#: a second, ``snapshot.LASTING_PERIOD``).
DIAGNOSTICS_PERIOD = 1.0
DEPTH_IMAGE = "kinect2/sd/image_depth_rect"

Out = list[tuple[str, float, bytes]]


def logger_of(namespace: str) -> str:
    """The node's logger name on ``rosout``: ``/aroa`` is ``aroa.aroa``."""
    return ".".join(p for p in namespace.split("/") if p) + "." + NODE_NAME


def typestore_of(distro: str) -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE if distro == "humble" else Stores.ROS2_JAZZY)


class TopicStream:
    """The messages of one run, from its items; what it keeps between them (the last pose for the
    speed, where the scan's rays start for ``tf_static``, the camera model, the health, the route)."""

    def __init__(self, typestore: Any, logger: str, mount: dict[str, float], ranges: tuple[float, float],
                 checks: str) -> None:
        self.m = Messages(typestore, logger)
        self.mount, self.ranges, self.checks = mount, ranges, checks
        self._pose: dict[str, Any] | None = None
        self._scan_origin: tuple[float, float] | None = None
        self._camera: dict[str, Any] | None = None
        self._health: dict[str, Any] = {}
        self._route: list | None = None
        self._diagnostics_t = -math.inf

    def _cdr(self, out: Out, topic: str, t: float, msg: Any) -> None:
        out.append((topic, t, self.m.cdr(msg)))

    def _static(self, out: Out, t: float) -> None:
        self._cdr(out, "tf_static", t, self.m.tf(self.m.camera_mount(t, self.mount, self._scan_origin)))

    def run(self, t: float, epoch_offset: float) -> Out:
        """The run starts: its clock's UNIX time (stamps are ``t + epoch_offset``), the mount on ``tf_static``."""
        self.m.offset = epoch_offset
        out: Out = []
        self._static(out, t)
        return out

    def tick(self, item: dict[str, Any]) -> Out:
        out: Out = []
        t = item["t"]
        self._health.update(item.get("health", {}))
        pose = item.get("telemetry")  # the odometry's pose: odom -> base_link
        if pose is not None and pose["pose_valid"] and all(math.isfinite(pose[k]) for k in ("x", "y", "heading")):
            speed, turn = self._motion(pose)
            self._cdr(out, "odom", pose["stamp"], self.m.odometry(pose, speed, turn))
            self._cdr(out, "tf", pose["stamp"], self.m.tf([self.m.odom_to_base(pose),
                                                           self.m.map_to_odom(pose["stamp"], *item["map_to_odom"])]))
            self._pose = pose
        scan = item.get("scan")
        if scan is not None:
            wide = scan["wide"]
            if wide is not None:
                origin = tuple(np.frombuffer(wide["origin"], np.float64).tolist())
                if origin != self._scan_origin:  # where the rays start: on tf_static for every late joiner
                    self._scan_origin = origin
                    self._static(out, scan["stamp"])
            laser = self.m.laser_scan(scan, *self.ranges)
            if laser is not None:
                self._cdr(out, "scan", scan["stamp"], laser)
        grid = item.get("map")
        if grid is not None:  # both maps are in the mission frame, map
            self._cdr(out, "local_map", grid["stamp"], self.m.occupancy_grid(grid, MAP))
        lasting = item.get("lasting")
        if lasting is not None:
            self._cdr(out, "map", lasting["stamp"], self.m.occupancy_grid(lasting, MAP))
        if item["route"] != self._route:
            self._route = item["route"]
            self._cdr(out, "plan", t, self.m.path(t, None, item["route"]))
        if "camera" in item:
            self._camera = item["camera"]
        depth = item.get("depth")
        if depth is not None:
            from aroa_bt.drivers.cdr_image import image_cdr

            pixels = np.frombuffer(depth["pixels"], "<f4").reshape(depth["height"], depth["width"])
            out.append((DEPTH_IMAGE, depth["stamp"], image_cdr(pixels, depth["stamp"] + self.m.offset, OPTICAL_FRAME)))
            if self._camera is not None:
                self._cdr(out, "kinect2/sd/camera_info", depth["stamp"], self.m.camera_info(self._camera, depth["stamp"]))
        if t - self._diagnostics_t >= DIAGNOSTICS_PERIOD:
            self._diagnostics_t = t
            self._cdr(out, "diagnostics", t, self.m.diagnostics(t, self._health, self.checks))
        return out

    def _motion(self, tel: dict[str, Any]) -> tuple[float, float]:
        """Forward speed (m/s) and turn rate (rad/s, counter-clockwise) since the last pose."""
        last = self._pose
        if last is None or tel["stamp"] <= last["stamp"]:
            return 0.0, 0.0
        dt = tel["stamp"] - last["stamp"]
        h = math.radians(tel["heading"])
        forward = ((tel["x"] - last["x"]) * math.sin(h) + (tel["y"] - last["y"]) * math.cos(h)) / dt
        turn = -math.radians(((tel["heading"] - last["heading"] + 180.0) % 360.0) - 180.0) / dt
        return forward, turn

    def event(self, ev: dict[str, Any]) -> Out:
        return [("rosout", ev["t"], self.m.cdr(self.m.log(ev)))]
