"""Every parameter of the executive, its default, its unit and what it means: the one schema.

A mission overrides any of them under ``params:``; ``aroa params`` prints this table. Values are
checked against their type and range when a mission is loaded, before anything moves.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from .errors import InputError


def _p(default: Any, unit: str, doc: str, low: float | None = None, high: float | None = None,
       low_open: bool = False) -> Any:
    return field(default=default, metadata={"unit": unit, "doc": doc, "low": low, "high": high,
                                            "low_open": low_open})


@dataclass(frozen=True)
class Params:
    # --- path following (SPEC 4) ---
    waypoint_radius: float = _p(0.10, "m", "a waypoint is reached within this distance", 0.0, 5.0, True)
    heading_tolerance: float = _p(2.0, "deg", "drive forward when |bearing - heading| is within this", 0.0, 45.0, True)
    resend_period: float = _p(0.5, "s", "a moving command is sent again this often", 0.01, 10.0)
    turn_timeout: float = _p(30.0, "s", "a turn the rover has not reported done by then fails", 0.5, 600.0)
    # --- the rover (SPEC 1) ---
    robot_length: float = _p(0.305, "m", "footprint length, front to back", 0.05, 2.0)
    robot_width: float = _p(0.343, "m", "footprint width with the wheels", 0.05, 2.0)
    robot_height: float = _p(0.30, "m", "overall height with the Kinect on its mount (platform about 0.20 m)", 0.05, 2.0)
    envelope_margin: float = _p(0.05, "m", "added to the width on each side and to the height", 0.0, 1.0)
    floor_clearance: float = _p(0.05, "m", "points lower than this above the floor are floor, not obstacle", 0.0, 0.5)
    # --- camera mount (SPEC 2) ---
    camera_offset_x: float = _p(-0.03, "m", "camera position right of the reference point", -1.0, 1.0)
    camera_offset_y: float = _p(-0.10, "m", "camera position ahead of the reference point", -1.0, 1.0)
    camera_height: float = _p(0.25, "m", "height of the camera's optical centre above the floor", 0.02, 3.0)
    camera_pitch: float = _p(0.0, "deg", "camera tilt, positive looking down", -45.0, 60.0)
    camera_roll: float = _p(0.0, "deg", "camera roll, positive clockwise seen from behind", -45.0, 45.0)
    # --- detection (SPEC 6) ---
    min_range: float = _p(0.5, "m", "nearest depth the camera measures (Kinect v2)", 0.0, 10.0)
    max_range: float = _p(4.5, "m", "farthest depth used", 0.1, 20.0)
    column_width: float = _p(0.01, "m", "lateral width of one column of the obstacle vector", 0.001, 0.2)
    min_valid_fraction: float = _p(0.30, "1", "below this fraction of valid pixels in the envelope the camera is blind", 0.0, 1.0)
    camera_timeout: float = _p(0.5, "s", "no new frame for this long: the camera is silent", 0.01, 10.0)
    # --- avoidance (SPEC 7) ---
    near_threshold: float = _p(0.75, "m", "an obstacle nearer than this is avoided away from its side", 0.0, 5.0)
    side_split_offset: float = _p(0.0, "m", "lateral line between left and right (rover frame; the thesis's -0.025 m camera x)", -0.5, 0.5)
    confirm_wait: float = _p(2.0, "s", "watch a stopped-for obstacle this long before calling it static", 0.0, 30.0)
    scan_step: float = _p(10.0, "deg", "one step of the scan turn", 1.0, 90.0)
    scan_max_total: float = _p(120.0, "deg", "the scan gives up (mission fails safely) past this total angle", 1.0, 360.0)
    insert_distance_factor: float = _p(2.0, "1", "new waypoint at this many times the confirmed distance ahead", 0.5, 10.0)
    # --- safety ---
    pose_timeout: float = _p(0.5, "s", "no new telemetry for this long: the pose is stale", 0.01, 10.0)
    pose_freeze_timeout: float = _p(1.5, "s", "driving forward and the pose has not moved for this long: stale", 0.1, 30.0)
    pose_jump_limit: float = _p(0.5, "m", "a pose that jumps farther than this between reports is implausible", 0.01, 10.0)
    heading_jump_limit: float = _p(5.0, "deg", "driving forward, a heading that changes more than this between reports is implausible", 0.1, 180.0)
    # --- the runner ---
    tick_rate: float = _p(30.0, "Hz", "behaviour tree ticks per second", 1.0, 1000.0)
    time_limit: float = _p(600.0, "s", "a mission that has not arrived by then ends as a safe failure", 1.0, 86400.0)

    @classmethod
    def schema(cls) -> list[dataclasses.Field]:
        return list(dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None, file: str | None = None,
                     key_prefix: str = "params") -> "Params":
        """Defaults overridden by ``values``; every key, type and range is checked."""
        if values is None:
            return cls()
        if not isinstance(values, Mapping):
            raise InputError(file, key_prefix, f"expected a mapping of parameter names to values, got {type(values).__name__}")
        known = {f.name: f for f in cls.schema()}
        out: dict[str, Any] = {}
        for name, value in values.items():
            key = f"{key_prefix}.{name}"
            if name not in known:
                close = [k for k in known if k.split("_")[0] == str(name).split("_")[0]]
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise InputError(file, key, f"unknown parameter{hint}; `aroa params` lists them")
            out[name] = check_value(known[name], value, file, key)
        params = cls(**out)
        _consistent(params, file)
        return params

    def with_overrides(self, **values: Any) -> "Params":
        for name, value in values.items():
            check_value({f.name: f for f in self.schema()}[name], value, None, name)
        return dataclasses.replace(self, **values)

    @property
    def envelope_half_width(self) -> float:
        """Half the width of the region ahead where a point is an obstacle, m."""
        return self.robot_width / 2.0 + self.envelope_margin

    @property
    def envelope_top(self) -> float:
        """Height above the floor up to which a point is an obstacle, m."""
        return self.robot_height + self.envelope_margin

    @property
    def tick_period(self) -> float:
        return 1.0 / self.tick_rate


def check_value(f: dataclasses.Field, value: Any, file: str | None, key: str) -> Any:
    meta = f.metadata
    unit = meta["unit"]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(file, key, f"expected a number in {unit}, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(file, key, f"expected a finite number in {unit}, got {value!r}")
    low, high = meta["low"], meta["high"]
    if low is not None and (value < low or (meta["low_open"] and value == low)):
        op = ">" if meta["low_open"] else ">="
        raise InputError(file, key, f"expected {op} {low:g} {unit}, got {value:g}")
    if high is not None and value > high:
        raise InputError(file, key, f"expected <= {high:g} {unit}, got {value:g}")
    return value


def describe() -> list[tuple[str, str, str, str]]:
    """(name, default, unit, meaning) for every parameter."""
    return [(f.name, f"{f.default:g}", f.metadata["unit"], f.metadata["doc"]) for f in Params.schema()]


def _consistent(p: Params, file: str | None) -> None:
    if p.min_range >= p.max_range:
        raise InputError(file, "params.min_range", f"expected < max_range ({p.max_range:g} m), got {p.min_range:g}")
    if p.floor_clearance >= p.envelope_top:
        raise InputError(file, "params.floor_clearance",
                         f"expected below the envelope top (robot_height + envelope_margin = {p.envelope_top:g} m)")
