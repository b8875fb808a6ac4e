"""The run's values as ROS 2 messages (rosbags' classes; rosbags writes their CDR).

From the plain values the tick hands over (``aroa_bt.app.recording.items``, plus ``view.extras``).
The mission frame is ``map`` and the odometry's ``odom`` (``topics``): x right, y forward, z up is
right-handed, so a pose keeps its x and y and a heading h (deg clockwise from +y) is a yaw of
90 - h deg about z. The rover frame ``base_link`` is REP 103's: x forward, y left.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: iai_kinect2's frame names, so its launch files and RViz configurations fit.
CAMERA_LINK = "kinect2_link"
OPTICAL_FRAME = "kinect2_ir_optical_frame"
SCAN_FRAME = "kinect2_scan"
ODOM, BASE, MAP = "odom", "base_link", "map"
#: A camera body's x forward, y left, z up to its optical frame's x right, y down, z forward.
_OPTICAL = (-0.5, 0.5, -0.5, 0.5)
_LOG_LEVEL = {"safety_stop": 30, "obstacle_stop": 30}
DIAGNOSTIC_OK, DIAGNOSTIC_WARN, DIAGNOSTIC_ERROR = 0, 1, 2


def yaw_of_heading(heading_deg: float) -> float:
    """A mission heading as a yaw about z from +x, rad."""
    return math.radians(90.0 - heading_deg)


def heading_of_yaw(yaw: float) -> float:
    """The inverse of ``yaw_of_heading``, wrapped to (-180, 180]."""
    from aroa_bt.core.frames import wrap_deg

    return wrap_deg(90.0 - math.degrees(yaw))


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _mul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


class Messages:
    """Makes the messages of one typestore (jazzy's or humble's)."""

    def __init__(self, typestore: Any, node_logger: str, epoch_offset: float = 0.0) -> None:
        """``epoch_offset``: the UNIX time at the run clock's 0 (ROS stamps are UNIX time; the run's
        clock is monotonic, or the simulator's)."""
        self.ts = typestore
        self.t = typestore.types
        self.logger = node_logger
        self.offset = epoch_offset

    # --------------------------------------------------------------------------- pieces
    def time(self, t: float) -> Any:
        ns = max(0, int(round((t + self.offset) * 1e9)))
        return self.t["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def header(self, t: float, frame: str) -> Any:
        return self.t["std_msgs/msg/Header"](stamp=self.time(t), frame_id=frame)

    def quaternion(self, q: tuple[float, float, float, float]) -> Any:
        return self.t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])

    def vector(self, x: float, y: float, z: float) -> Any:
        return self.t["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))

    def pose(self, x: float, y: float, yaw: float) -> Any:
        return self.t["geometry_msgs/msg/Pose"](
            position=self.t["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
            orientation=self.quaternion((0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))))

    def transform(self, t: float, parent: str, child: str, xyz: tuple[float, float, float],
                  q: tuple[float, float, float, float]) -> Any:
        return self.t["geometry_msgs/msg/TransformStamped"](
            header=self.header(t, parent), child_frame_id=child,
            transform=self.t["geometry_msgs/msg/Transform"](translation=self.vector(*xyz), rotation=self.quaternion(q)))

    def tf(self, transforms: list[Any]) -> Any:
        return self.t["tf2_msgs/msg/TFMessage"](transforms=transforms)

    # --------------------------------------------------------------------------- messages
    def odometry(self, pose: dict[str, Any], speed: float, turn_rate: float) -> Any:
        """``speed`` m/s forward, ``turn_rate`` rad/s counter-clockwise."""
        located = self.t["geometry_msgs/msg/PoseWithCovariance"](
            pose=self.pose(pose["x"], pose["y"], yaw_of_heading(pose["heading"])), covariance=np.zeros(36))
        twist = self.t["geometry_msgs/msg/TwistWithCovariance"](
            twist=self.t["geometry_msgs/msg/Twist"](linear=self.vector(speed, 0, 0), angular=self.vector(0, 0, turn_rate)),
            covariance=np.zeros(36))
        return self.t["nav_msgs/msg/Odometry"](header=self.header(pose["stamp"], ODOM), child_frame_id=BASE,
                                               pose=located, twist=twist)

    def odom_to_base(self, pose: dict[str, Any]) -> Any:
        yaw = yaw_of_heading(pose["heading"])
        return self.transform(pose["stamp"], ODOM, BASE, (pose["x"], pose["y"], 0.0),
                              (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))

    def map_to_odom(self, t: float, x: float, y: float, heading: float) -> Any:
        """The localisation's correction: where the mission frame's origin and +y lie in the map."""
        yaw = math.radians(-heading)  # a mission frame turned h clockwise is a yaw of -h
        return self.transform(t, MAP, ODOM, (x, y, 0.0), (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))

    def camera_mount(self, t: float, mount: dict[str, float], scan_origin: tuple[float, float] | None) -> list[Any]:
        """base_link -> kinect2_link -> kinect2_ir_optical_frame (and -> kinect2_scan once a scan
        said where its rays start), from the mount parameters (``aroa params``)."""
        pitch, roll = math.radians(mount["camera_pitch"]), math.radians(mount["camera_roll"])
        # Looking down is a positive rotation about y (left); clockwise seen from behind, about x (forward).
        q = _mul((0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2)), (math.sin(roll / 2), 0.0, 0.0, math.cos(roll / 2)))
        out = [self.transform(t, BASE, CAMERA_LINK, (mount["camera_offset_y"], -mount["camera_offset_x"],
                                                    mount["camera_height"]), q),
               self.transform(t, CAMERA_LINK, OPTICAL_FRAME, (0.0, 0.0, 0.0), _OPTICAL)]
        if scan_origin is not None:
            out.append(self.transform(t, BASE, SCAN_FRAME, (scan_origin[1], -scan_origin[0], 0.0), (0.0, 0.0, 0.0, 1.0)))
        return out

    def laser_scan(self, scan: dict[str, Any], range_min: float, range_max: float) -> Any | None:
        """The whole-view scan, counter-clockwise as ROS has it (the scan's bearings are clockwise).
        A bin that saw a hit: its range; seen free but no hit: +inf; nothing seen: NaN (REP 117)."""
        wide = scan["wide"]
        if wide is None:
            return None
        bearings = np.frombuffer(wide["bearings"], np.float64)
        if len(bearings) < 2:
            return None
        hit = np.frombuffer(wide["hit_range"], np.float64)[::-1]
        free = np.frombuffer(wide["free_range"], np.float64)[::-1]
        ranges = np.where(np.isfinite(hit), hit, np.where(free > 0, np.inf, np.nan)).astype(np.float32)
        step = math.radians(float(bearings[1] - bearings[0]))
        return self.t["sensor_msgs/msg/LaserScan"](
            header=self.header(scan["stamp"], SCAN_FRAME), angle_min=-math.radians(float(bearings[-1])),
            angle_max=-math.radians(float(bearings[0])), angle_increment=step, time_increment=0.0, scan_time=0.0,
            range_min=float(range_min), range_max=float(range_max), ranges=ranges, intensities=np.zeros(0, np.float32))

    def occupancy_grid(self, g: dict[str, Any], frame: str) -> Any:
        """The local map's 0 (free) .. 128 (unknown) .. 255 (occupied) as 0 .. 100, -1 unknown."""
        cells = np.frombuffer(g["cells"], np.uint8)
        data = np.rint(cells.astype(np.float32) * (100.0 / 255.0)).astype(np.int8)
        data[cells == 128] = -1
        info = self.t["nav_msgs/msg/MapMetaData"](
            map_load_time=self.time(g["stamp"]), resolution=float(g["resolution"]), width=int(g["cols"]),
            height=int(g["rows"]), origin=self.pose(g["origin"][0], g["origin"][1], 0.0))
        return self.t["nav_msgs/msg/OccupancyGrid"](header=self.header(g["stamp"], frame), info=info, data=data)

    def path(self, t: float, start: tuple[float, float] | None, route: list[tuple[float, float]]) -> Any:
        """The route ahead from the rover, each pose facing the next waypoint."""
        points = ([start] if start is not None else []) + list(route)
        poses = []
        for i, (x, y) in enumerate(points):
            nx, ny = points[i + 1] if i + 1 < len(points) else (x, y)
            yaw = math.atan2(ny - y, nx - x) if (nx, ny) != (x, y) else (poses[-1][2] if poses else 0.0)
            poses.append((x, y, yaw))
        return self.t["nav_msgs/msg/Path"](header=self.header(t, MAP), poses=[
            self.t["geometry_msgs/msg/PoseStamped"](header=self.header(t, MAP), pose=self.pose(x, y, yaw))
            for x, y, yaw in poses])

    def diagnostics(self, t: float, health: dict[str, Any], checks: str) -> Any:
        kv = self.t["diagnostic_msgs/msg/KeyValue"]
        status = self.t["diagnostic_msgs/msg/DiagnosticStatus"]

        def one(name: str, ok: bool | None, message: str, values: dict[str, Any]) -> Any:
            level = DIAGNOSTIC_OK if ok else DIAGNOSTIC_WARN if ok is None else DIAGNOSTIC_ERROR
            return status(level=level, name=f"aroa: {name}", message=message, hardware_id="aroa",
                          values=[kv(key=str(k), value=str(v)) for k, v in values.items()])

        link, camera, ir = health.get("link"), health.get("camera"), health.get("ir")
        out = [
            one("link", None if link is None else link["ok"], "no telemetry yet" if link is None else
                (link["reason"] or "ok"), {} if link is None else link["counters"]),
            one("camera", None if camera is None else camera["ok"], "no frame yet" if camera is None else
                (camera["reason"] or "ok"), {} if camera is None else {"dropped": camera["dropped"]}),
            one("IR rangers", None if ir is None else not ir["faults"], "no telemetry yet" if ir is None else
                (", ".join(ir["faults"]) or "ok"),
                {} if ir is None else {f"range {i} (m)": "none" if not math.isfinite(r) else f"{r:.3f}"
                                       for i, r in enumerate(ir["ranges"])}),
            one("pre-mission checks", not checks.startswith("failed"), checks, {}),
        ]
        return self.t["diagnostic_msgs/msg/DiagnosticArray"](header=self.header(t, ""), status=out)

    def log(self, ev: dict[str, Any]) -> Any:
        level = 40 if ev["text"].startswith("error") else _LOG_LEVEL.get(ev["kind"], 20)
        return self.t["rcl_interfaces/msg/Log"](stamp=self.time(ev["t"]), level=level, name=self.logger,
                                                msg=f"{ev['kind']}: {ev['text']}", file="", function=ev["kind"], line=0)

    def camera_info(self, c: dict[str, Any], t: float) -> Any:
        k = np.array([c["fx"], 0.0, c["cx"], 0.0, c["fy"], c["cy"], 0.0, 0.0, 1.0])
        p = np.array([c["fx"], 0.0, c["cx"], 0.0, 0.0, c["fy"], c["cy"], 0.0, 0.0, 0.0, 1.0, 0.0])
        return self.t["sensor_msgs/msg/CameraInfo"](
            header=self.header(t, OPTICAL_FRAME), height=c["height"], width=c["width"],
            distortion_model="plumb_bob" if c["dist"] else "", d=np.array(c["dist"], np.float64), k=k,
            r=np.eye(3).ravel(), p=p, binning_x=0, binning_y=0,
            roi=self.t["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))

    def cdr(self, msg: Any) -> bytes:
        return bytes(self.ts.serialize_cdr(msg, msg.__msgtype__))
