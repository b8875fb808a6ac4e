"""Simulated worlds read from YAML: obstacles on a flat floor, the faults to switch on, how
flawed the sensors and the platform are, and the battery.

Coordinates are in the mission frame (``aroa_bt.core.frames``: x right, y forward, metres; yaw in
degrees, clockwise like headings). A world file::

    description: a box on the way      # optional, free text
    obstacles:
      - {type: box, center: [0, 1], size: [0.3, 0.2], height: 0.4, yaw: 0}
      - {type: cylinder, center: [1, 2], radius: 0.15, height: 1.7,
         motion: {waypoints: [[-1, 2]], speed: 0.5, start: 3}}      # a person crossing
      - {type: box, center: [0, 3], size: [1.2, 0.6], height: 0.05, base: 0.7}   # a table top
    faults: {camera_drop: {rate: 0.1}}   # see aroa_bt.drivers.sim.faults
    sensors: {false_positive_rate: 0.012, flying_pixels: true, depth_noise: 1.0, ir: true}
    platform: {turn_slip: 0.04, contact: stop}
    battery: {start: 16.4, drain: 0.02, noise: 0.05}
    start_offset: {dx: 0.3, dy: -0.2, dheading: 10}   # the rover truly stands off the mission's start

``start_offset`` (each key optional, 0 by default): where the rover truly stands at the start
against the mission's ``start`` (m, m, deg clockwise, mission frame), as when it is put down
roughly where the mission says. Its odometry starts from the mission's start, so the rover does
not know; a mission with ``start: {uncertain: true}`` must find it. Within 10 m and 180 deg.

A box's ``size`` is [along its own x, along its own y] before the yaw turns it. Each obstacle
occupies heights [base, base + height] (``base`` defaults to 0). ``motion``: the obstacle starts
at ``center`` and from sim time ``start`` (s, default 0) moves at ``speed`` m/s through the
waypoints in order and stops at the last.

``sensors:``, ``platform:`` and ``battery:`` (all keys optional; the defaults, shown above, are no easier than
the real rover; ``aroa_bt.drivers.sim.settings``):

``sensors.false_positive_rate``
    Fraction of camera frames (0..1) carrying a small false-positive cluster ahead.
``sensors.flying_pixels``
    Kinect flying pixels: background pixels along an obstacle's silhouette take depths mixed
    between the obstacle's and the background's.
``sensors.depth_noise``
    Scale of the depth noise (sigma ``NOISE_BASE + NOISE_QUAD z^2`` at 1; 0 = exact depths).
``sensors.ir``
    The four GP2D12 IR rangers (two at the front corners looking ahead, two looking down) in the
    telemetry, and the firmware's ``front_obstacle`` stop; false: NaN readings, no stop.
``platform.turn_slip``
    Relative spread (0..0.5), drawn per turn in place, of the true yaw against the yaw the
    wheels' travel gives: skid-steer wheels slip sideways differently in every turn.
``platform.contact``
    ``stop``: the true footprint cannot move into an obstacle (the wheels slip, the encoders may
    still count); ``pass``: it drives through. Either way a contact counts as a collision.
``battery.start``, ``battery.drain``, ``battery.noise``
    The main battery's voltage at the start of the run (V, 0..34; the default is the rover's
    4S LiPo charged), how fast it falls (V a minute of run time, linearly; 0.02 is its 2 h 12 min
    of running), and the standard deviation of each reading (V); the RoboClaw reads it in 0.1 V
    steps, the firmware twice a second, into ``Telemetry.battery_voltage``.

Numbers must be ones a simulation can use: coordinates and sizes within
``aroa_bt.core.inputs.COORDINATE_LIMIT_M`` (1e4 m, as for waypoints), heights within ``HEIGHT_LIMIT`` m, speeds up to ``SPEED_LIMIT`` m/s, times up to ``TIME_LIMIT``
s; anything else is an error naming the file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import COORDINATE_LIMIT_M, join, known_keys, mapping, number, pair, read_yaml, required

from .faults import TIME_LIMIT, Faults
from .settings import BatterySettings, PlatformSettings, SensorSettings

HEIGHT_LIMIT = 100.0  # m
SPEED_LIMIT = 100.0  # m/s
YAW_LIMIT = 1e6  # deg, as for turn targets


@dataclass(frozen=True)
class Motion:
    """A path from the obstacle's centre through ``waypoints`` at ``speed`` m/s from ``start`` s."""

    waypoints: tuple[tuple[float, float], ...]
    speed: float
    start: float = 0.0

    def position(self, origin: tuple[float, float], t: float) -> tuple[float, float]:
        s = (t - self.start) * self.speed
        x, y = origin
        if s <= 0:
            return x, y
        for wx, wy in self.waypoints:
            seg = math.hypot(wx - x, wy - y)
            if s <= seg:
                f = s / seg if seg > 0 else 0.0
                return x + f * (wx - x), y + f * (wy - y)
            s -= seg
            x, y = wx, wy
        return x, y


@dataclass(frozen=True)
class Obstacle:
    """What boxes and cylinders share: where they stand and their vertical extent."""

    center: tuple[float, float]
    height: float
    base: float = 0.0
    motion: Motion | None = None

    @property
    def top(self) -> float:
        return self.base + self.height

    @property
    def moves(self) -> bool:
        return self.motion is not None

    def position(self, t: float) -> tuple[float, float]:
        """Centre (x, y) at sim time ``t``, m."""
        if self.motion is None:
            return self.center
        return self.motion.position(self.center, t)

    def overlaps_heights(self, low: float, high: float) -> bool:
        return self.base <= high and self.top >= low

    @property
    def reach(self) -> float:
        """Radius of the circle about the centre that holds the outline, m."""
        raise NotImplementedError


@dataclass(frozen=True)
class Box(Obstacle):
    size: tuple[float, float] = (0.1, 0.1)
    yaw: float = 0.0

    @property
    def reach(self) -> float:
        return math.hypot(*self.size) / 2.0


@dataclass(frozen=True)
class Cylinder(Obstacle):
    radius: float = 0.1

    @property
    def reach(self) -> float:
        return self.radius


@dataclass(frozen=True)
class World:
    obstacles: tuple[Obstacle, ...] = ()
    faults: Faults = field(default_factory=Faults)
    description: str = ""
    file: str | None = None
    sensors: SensorSettings = field(default_factory=SensorSettings)
    platform: PlatformSettings = field(default_factory=PlatformSettings)
    battery: BatterySettings = field(default_factory=BatterySettings)
    #: Where the rover truly stands against the mission's start: dx, dy (m), dheading (deg).
    start_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def from_mapping(cls, data: Any, file: str | Path | None = None, key_prefix: str = "") -> "World":
        """A world from parsed YAML; ``key_prefix`` (e.g. ``world``) when it is embedded in a mission."""
        f = str(file) if file is not None else None
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise InputError(f, key_prefix or None,
                             f"expected a mapping with obstacles, faults, sensors, platform, battery and an "
                             f"optional description, got {data!r}")
        known_keys(data, ("obstacles", "faults", "sensors", "platform", "battery", "description", "start_offset"),
                   f, key_prefix)
        obstacles_key = join(key_prefix, "obstacles")
        raw = data.get("obstacles") or []
        if not isinstance(raw, list):
            raise InputError(f, obstacles_key, f"expected a list of obstacles, got {raw!r}")
        obstacles = tuple(_obstacle(o, f, f"{obstacles_key}[{i}]") for i, o in enumerate(raw))
        faults = Faults.from_mapping(data.get("faults"), f, join(key_prefix, "faults"))
        description = data.get("description", "")
        if not isinstance(description, str):
            raise InputError(f, join(key_prefix, "description"), f"expected text, got {description!r}")
        sensors = SensorSettings.from_mapping(data.get("sensors"), f, join(key_prefix, "sensors"))
        platform = PlatformSettings.from_mapping(data.get("platform"), f, join(key_prefix, "platform"))
        battery = BatterySettings.from_mapping(data.get("battery"), f, join(key_prefix, "battery"))
        offset = _start_offset(data.get("start_offset"), f, join(key_prefix, "start_offset"))
        return cls(obstacles, faults, description, f, sensors, platform, battery, offset)


#: m, deg: the farthest a true start may lie from the mission's, and the most it may be turned.
START_OFFSET_LIMIT, START_TURN_LIMIT = 10.0, 180.0


def _start_offset(value: Any, file: str | None, key: str) -> tuple[float, float, float]:
    if value is None:
        return (0.0, 0.0, 0.0)
    d = mapping(value, file, key, "dx and dy (m), dheading (deg)")
    known_keys(d, ("dx", "dy", "dheading"), file, key)
    dx, dy = (number(d.get(k, 0.0), file, join(key, k), "m", limit=START_OFFSET_LIMIT) for k in ("dx", "dy"))
    dh = number(d.get("dheading", 0.0), file, join(key, "dheading"), "deg", limit=START_TURN_LIMIT)
    return (dx, dy, dh)


def load_world(path: str | Path) -> World:
    """Read and check a world file."""
    return World.from_mapping(read_yaml(path, "world file"), Path(path))


_COMMON = ("type", "center", "height", "base", "motion")
_KEYS = {"box": _COMMON + ("size", "yaw"), "cylinder": _COMMON + ("radius",)}


def _obstacle(data: Any, file: str | None, key: str) -> Obstacle:
    d = mapping(data, file, key, "an obstacle: {type: box, center, size, height, yaw} or {type: cylinder, center, radius, height}")
    kind = required(d, "type", file, key, "box or cylinder")
    if kind not in _KEYS:
        raise InputError(file, join(key, "type"), f"expected box or cylinder, got {kind!r}")
    known_keys(d, _KEYS[kind], file, key)
    center = pair(required(d, "center", file, key, "[x, y] in m"), file, join(key, "center"), "m")
    height = number(required(d, "height", file, key, "a positive number in m"), file,
                    join(key, "height"), "m", low=0.0, low_open=True, high=HEIGHT_LIMIT)
    base = number(d.get("base", 0.0), file, join(key, "base"), "m", low=0.0, high=HEIGHT_LIMIT)
    motion = _motion(d["motion"], file, join(key, "motion")) if d.get("motion") is not None else None
    if kind == "box":
        size = pair(required(d, "size", file, key, "two positive numbers [sx, sy] in m"), file,
                    join(key, "size"), "m", positive=True)
        yaw = number(d.get("yaw", 0.0), file, join(key, "yaw"), "deg", low=-YAW_LIMIT, high=YAW_LIMIT)
        return Box(center, height, base, motion, size, yaw)
    radius = number(required(d, "radius", file, key, "a positive number in m"), file,
                    join(key, "radius"), "m", low=0.0, low_open=True, high=COORDINATE_LIMIT_M)
    return Cylinder(center, height, base, motion, radius)


def _motion(data: Any, file: str | None, key: str) -> Motion:
    d = mapping(data, file, key, "waypoints [[x, y], ...], speed in m/s, optional start in s")
    known_keys(d, ("waypoints", "speed", "start"), file, key)
    raw = required(d, "waypoints", file, key, "a list of [x, y] in m")
    if not isinstance(raw, list) or not raw:
        raise InputError(file, join(key, "waypoints"), f"expected a non-empty list of [x, y] in m, got {raw!r}")
    waypoints = tuple(pair(w, file, f"{join(key, 'waypoints')}[{i}]", "m") for i, w in enumerate(raw))
    speed = number(required(d, "speed", file, key, "a positive number in m/s"), file,
                   join(key, "speed"), "m/s", low=0.0, low_open=True, high=SPEED_LIMIT)
    start = number(d.get("start", 0.0), file, join(key, "start"), "s", low=0.0, high=TIME_LIMIT)
    return Motion(waypoints, speed, start)

