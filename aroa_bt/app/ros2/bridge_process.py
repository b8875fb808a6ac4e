"""The ROS 2 bridge's process: frames from the tick on stdin, the rover's topics out on Zenoh.

``Ros2View`` starts it as ``python -m aroa_bt.app.ros2.bridge_process RING_FD ACK_FD``, as the
recorder starts its writer (``aroa_bt.app.recording.writer_process``: the same pipe, ring and
signals): the CDR encoding and the network get an interpreter of their own and the lowest CPU
priority, so nothing here can hold or slow the tick.

Frames: ``("start", {...})`` (the configuration, the mount, the ranges: it joins the graph),
``("run", {t, epoch_offset})`` (the run's clock: the mount goes on ``tf_static``), ``("tick", item)``
(``aroa_bt.app.recording.items`` and ``view.extras``), ``("event", {t, kind, text})``,
``("stop", {dropped})``. Its stdout carries JSON lines: ``{"ready": zid}`` once on the graph (or
``{"error": ...}``), ``{"control": decision}`` for every control sample (``control.Decision``), and
at the end the samples published per topic.
"""

from __future__ import annotations

import json
import math
import mmap
import os
import signal
import sys
import threading
import time
from typing import Any

import numpy as np

from aroa_bt.app.recording.pipe import read_frames
from aroa_bt.app.recording.writer_process import ENDING
from aroa_bt.app.ros2 import topics
from aroa_bt.app.ros2.config import NODE_NAME, Ros2Config
from aroa_bt.app.ros2.control import ControlChecks
from aroa_bt.app.ros2.messages import MAP, OPTICAL_FRAME, Messages
from aroa_bt.app.ros2.node import Node, NoRouter, open_session

#: At most this often: diagnostics, s (the map that lasts the mission is made again at most once
#: a second, ``snapshot.LASTING_PERIOD``).
DIAGNOSTICS_PERIOD = 1.0

_out = threading.Lock()


def say(message: dict[str, Any]) -> None:
    with _out:
        sys.stdout.write(json.dumps(message) + "\n")
        sys.stdout.flush()


def typestore_of(distro: str) -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE if distro == "humble" else Stores.ROS2_JAZZY)


class Bridge:
    """The node, its publishers and what it keeps between ticks."""

    def __init__(self, start: dict[str, Any]) -> None:
        self.config = Ros2Config(**start["config"])
        self.ts = typestore_of(self.config.distro)
        self.session = open_session(self.config)
        self.node = Node(self.session, self.config, NODE_NAME, self.ts)
        self.logger = ".".join(p for p in self.config.namespace.split("/") if p) + "." + NODE_NAME
        self.m = Messages(self.ts, self.logger)
        self.mount, self.ranges, self.checks = start["mount"], start["ranges"], start["checks"]
        self.pubs = {t.name: self.node.publisher(t) for t in topics.PUBLISHED}
        self._pose: dict[str, Any] | None = None
        self._scan_origin: tuple[float, float] | None = None
        self._camera: dict[str, Any] | None = None
        self._health: dict[str, Any] = {}
        self._route: list | None = None
        self._diagnostics_t = -math.inf
        if self.config.control:
            self._control = ControlChecks(self.ts)
            for t in topics.CONTROL:
                self.node.subscription(t, self._on_control)

    def _put(self, topic: str, msg: Any) -> None:
        self.pubs[topic].put(self.m.cdr(msg))

    def _static(self, t: float) -> None:
        self._put("tf_static", self.m.tf(self.m.camera_mount(t, self.mount, self._scan_origin)))

    # --------------------------------------------------------------------------- from the tick
    def run(self, info: dict[str, Any]) -> None:
        """The run starts: its clock's UNIX time, and the mount on ``tf_static``."""
        self.m.offset = info["epoch_offset"]
        self._static(info["t"])

    def tick(self, item: dict[str, Any]) -> None:
        t = item["t"]
        self._health.update(item.get("health", {}))
        pose = item.get("telemetry")  # the odometry's pose: odom -> base_link
        if pose is not None and pose["pose_valid"] and all(math.isfinite(pose[k]) for k in ("x", "y", "heading")):
            speed, turn = self._motion(pose)
            self._put("odom", self.m.odometry(pose, speed, turn))
            self._put("tf", self.m.tf([self.m.odom_to_base(pose),
                                       self.m.map_to_odom(pose["stamp"], *item["map_to_odom"])]))
            self._pose = pose
        scan = item.get("scan")
        if scan is not None:
            wide = scan["wide"]
            if wide is not None:
                origin = tuple(np.frombuffer(wide["origin"], np.float64).tolist())
                if origin != self._scan_origin:  # where the rays start: on tf_static for every late joiner
                    self._scan_origin = origin
                    self._static(scan["stamp"])
            laser = self.m.laser_scan(scan, *self.ranges)
            if laser is not None:
                self._put("scan", laser)
        grid = item.get("map")
        if grid is not None:  # both maps are in the mission frame, map
            self._put("local_map", self.m.occupancy_grid(grid, MAP))
        lasting = item.get("lasting")
        if lasting is not None:
            self._put("map", self.m.occupancy_grid(lasting, MAP))
        if item["route"] != self._route:
            self._route = item["route"]
            self._put("plan", self.m.path(t, None, item["route"]))
        if "camera" in item:
            self._camera = item["camera"]
        depth = item.get("depth")
        if depth is not None:
            from aroa_bt.drivers.cdr_image import image_cdr

            pixels = np.frombuffer(depth["pixels"], "<f4").reshape(depth["height"], depth["width"])
            self.pubs["kinect2/sd/image_depth_rect"].put(image_cdr(pixels, depth["stamp"] + self.m.offset, OPTICAL_FRAME))
            if self._camera is not None:
                self._put("kinect2/sd/camera_info", self.m.camera_info(self._camera, depth["stamp"]))
        if t - self._diagnostics_t >= DIAGNOSTICS_PERIOD:
            self._diagnostics_t = t
            self._put("diagnostics", self.m.diagnostics(t, self._health, self.checks))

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

    def event(self, ev: dict[str, Any]) -> None:
        self._put("rosout", self.m.log(ev))

    # --------------------------------------------------------------------------- from the graph
    def _on_control(self, topic: topics.Topic, sample: Any) -> None:
        decision = self._control.decide(topic.name, topic.type, bytes(sample.payload))
        say({"control": decision.as_dict()})
        if decision.op == "refused":  # said where the sender looks
            self._put("rosout", self.m.t["rcl_interfaces/msg/Log"](
                stamp=self.m.time(time.time() - self.m.offset), level=30, name=self.logger, msg=f"{topic.name} refused: {decision.why}",
                file="", function="control", line=0))

    def published(self) -> dict[str, int]:
        return {name: pub.sent for name, pub in self.pubs.items()}

    def close(self) -> None:
        self.node.close()
        self.session.close()


def main() -> int:
    for sig in ENDING:
        signal.signal(sig, signal.SIG_IGN)  # the view ends the bridge, after the run's last message
    signal.pthread_sigmask(signal.SIG_UNBLOCK, ENDING)
    os.nice(19)
    ring_fd, ack_fd = (int(a) for a in sys.argv[1:3])
    frames = read_frames(sys.stdin.buffer, mmap.mmap(ring_fd, os.fstat(ring_fd).st_size), ack_fd)
    first = next(frames, None)
    if first is None or first[0] != "start":
        say({"error": "no start frame"})
        return 1
    try:
        bridge = Bridge(first[1])
    except NoRouter as e:
        say({"error": str(e)})
        return 1
    except Exception as e:
        say({"error": f"{type(e).__name__}: {e}"})
        return 1
    say({"ready": str(bridge.session.info.zid())})
    error, dropped = None, None
    try:
        for kind, body in frames:
            if kind == "stop":
                dropped = body["dropped"]
                break
            if kind == "tick":
                bridge.tick(body)
            elif kind == "run":
                bridge.run(body)
            elif kind == "event":
                bridge.event(body)
        else:
            error = "the run ended without stopping the bridge"
    except Exception as e:  # a damaged frame or a closed session: say it, close what is open
        error = f"{type(e).__name__}: {e}"
    published = bridge.published()
    bridge.close()
    say({"published": published, "dropped": dropped, "error": error})
    return 0


if __name__ == "__main__":
    sys.exit(main())
