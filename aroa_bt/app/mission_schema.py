"""The mission file's schema, in one place: every key, what it takes and what it means, as JSON
Schema (draft 2020-12) so editors check missions as they are written.

``aroa mission schema`` prints it; ``aroa_bt/app/mission.schema.json`` is it written out and
shipped (a test holds the two the same). ``aroa_bt.app.mission`` loads and checks a mission by the
same rules, and says more (a file not found, a tree without the node a waypoint asks for).
"""

from __future__ import annotations

import importlib.resources
import json
from pathlib import Path
from typing import Any

from aroa_bt.core.home import HOME, PLAN, RETRACE, STOP
from aroa_bt.core.inputs import COORDINATE_LIMIT_M
from aroa_bt.core.params import Params
from aroa_bt.core.waypoints import WAIT_LIMIT_S
from aroa_bt.core.zones import KEEPOUT, SLOW, SLOW_SPEED_RANGE

SCHEMA_FILE = "mission.schema.json"

_COORD = {"type": "number", "minimum": -COORDINATE_LIMIT_M, "maximum": COORDINATE_LIMIT_M}
_POINT = {"type": "array", "items": _COORD, "minItems": 2, "maxItems": 2, "description": "[x, y], m"}
_HEADING = {"type": "number", "exclusiveMinimum": -180, "maximum": 180,
            "description": "deg, clockwise from +y (the mission frame: y forward, x to the right)"}
_TEXT = {"type": "string", "minLength": 1}


def _obj(description: str, properties: dict[str, Any], required: tuple[str, ...] = ()) -> dict[str, Any]:
    out = {"type": "object", "description": description, "properties": properties, "additionalProperties": False}
    if required:
        out["required"] = list(required)
    return out


def _text(description: str) -> dict[str, Any]:
    return {**_TEXT, "description": description}


def _params() -> dict[str, Any]:
    props = {}
    for f in Params.schema():
        m = f.metadata
        doc = f"{m['doc']} ({m['unit']}; default {f.default!r})"
        if m["choices"]:
            props[f.name] = {"enum": list(m["choices"]), "description": doc}
            continue
        p: dict[str, Any] = {"type": "number", "description": doc}
        if m["low"] is not None:
            p["exclusiveMinimum" if m["low_open"] else "minimum"] = m["low"]
        if m["high"] is not None:
            p["maximum"] = m["high"]
        props[f.name] = p
    return _obj("overrides of the parameters (`aroa params` lists them with their defaults)", props)


def _polygon() -> dict[str, Any]:
    return {"type": "array", "items": _POINT, "minItems": 3,
            "description": "corners in order round the zone, mission frame, m: at least 3, finite, no edges "
                           "crossing (a last point equal to the first is left out)"}


def schema() -> dict[str, Any]:
    """The mission schema."""
    waypoint = _obj("a waypoint with what to do on arrival", {
        "x": {**_COORD, "description": "m"}, "y": {**_COORD, "description": "m"},
        "heading": {**_HEADING, "description": "face this way on arrival, " + _HEADING["description"]},
        "wait": {"type": "number", "minimum": 0, "maximum": WAIT_LIMIT_S, "description": "hold still this long on arrival, s"},
        "action": {"description": "what to do on arrival, by the tree's node for it (the aroa tree: snapshot, the depth "
                                  "frame and the pose saved beside the result, named by the waypoint)",
                   "oneOf": [_TEXT, {"type": "array", "items": _TEXT}]},
        "name": {"type": "string", "pattern": "^[A-Za-z0-9._-]+$",
                 "description": "names its snapshots (default wp1, wp2, ... by its place)"},
    }, ("x", "y"))
    zone_common = {"polygon": _polygon()}
    zones = {"type": "array", "description": "zones in the mission frame (a loaded map's frame is the mission's)",
             "items": {"oneOf": [
                 _obj("the rover never goes in: plans keep out, it never drives in, and a rover in one leaves "
                      "it by the shortest way out; no waypoint may be inside",
                      {"type": {"const": KEEPOUT}, **zone_common}, ("type", "polygon")),
                 _obj("the rover's speed is held to the zone's limit inside",
                      {"type": {"const": SLOW}, **zone_common,
                       "speed": {"type": "number", "minimum": SLOW_SPEED_RANGE[0], "maximum": SLOW_SPEED_RANGE[1],
                                 "description": "m/s"}}, ("type", "polygon", "speed")),
             ]}}
    driver_text = {k: _text(d) for k, d in (("port", "serial port of the rover, e.g. /dev/ttyUSB0"),
                                            ("serial", "the Kinect v2's serial number"),
                                            ("source", "folder or file of recorded depth frames, relative to the mission"),
                                            ("topic", "the depth image topic of a recording"),
                                            ("calibration", "the IR camera's calibration (`aroa calibrate`)"),
                                            ("depth_correction", "the depth correction (`aroa calibrate depth`)"))}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "AROA-BT mission",
        "description": "A mission for `aroa run`: which tree, which route, which rover and camera, which world, "
                       "which parameters. An error names the file, the key and what was expected; nothing moves.",
        "type": "object",
        "additionalProperties": False,
        "oneOf": [{"required": ["waypoints"]}, {"required": ["waypoints_file"]}],
        "properties": {
            "name": _text("shown in the views and the result (default: the file's name)"),
            "description": {"type": "string", "description": "free text"},
            "tree": _text("a packaged tree (aroa, thesis, gauss) or the path of an XML file (default aroa)"),
            "waypoints": {"type": "array", "minItems": 1, "items": {"oneOf": [_POINT, waypoint]},
                          "description": "the route, mission frame, m: [x, y] or {x, y, heading, wait, action, name}"},
            "waypoints_file": _text("the thesis's waypoints file, `x y` per line, relative to the mission"),
            "repeat": {"description": "laps of the waypoints (a patrol), or forever (until stopped); default 1",
                       "oneOf": [{"type": "integer", "minimum": 1, "maximum": 100_000}, {"const": "forever"}]},
            "start": _obj("the start pose (default 0, 0, 0)", {
                "x": {**_COORD, "description": "m"}, "y": {**_COORD, "description": "m"}, "heading": _HEADING,
                "uncertain": {"type": "boolean", "description": "only roughly known: searched for round there first"}}),
            "home": _obj("where the rover goes home to (default: the start)", {
                "x": {**_COORD, "description": "m"}, "y": {**_COORD, "description": "m"},
                "via": {"enum": [RETRACE, PLAN], "description": "retrace: back along the track driven, loops left "
                                                                "out (default); plan: straight, planned round what "
                                                                "the map holds"}}),
            "on_failure": {"enum": [STOP, HOME], "description": "a mission given up stops where it is (default) or goes "
                                                               "home; a low battery always goes home"},
            "zones": zones,
            "rover": _obj("the rover's driver (default sim)", {
                "driver": {"enum": ["sim", "arduino"]}, "port": driver_text["port"],
                "baud": {"type": "number", "minimum": 1200}}),
            "camera": _obj("the depth camera's driver (default sim)", {
                "driver": {"enum": ["sim", "kinect2", "replay"]},
                **{k: driver_text[k] for k in ("serial", "source", "topic", "calibration", "depth_correction")},
                "depth_scale": {"type": "number", "exclusiveMinimum": 0, "description": "m per unit of a 16-bit image"},
                "rate": {"type": "number", "exclusiveMinimum": 0, "description": "Hz"},
                "loop": {"type": "boolean"}}),
            "world": _text("the simulator's world, relative to the mission"),
            "map": _text("a ROS map_server map (YAML) to start from and localise against"),
            "params": _params(),
            "ros2": {"type": "object", "description": "on a ROS 2 graph over Zenoh (aroa_bt.app.ros2.config)"},
        },
    }


def shipped() -> dict[str, Any]:
    """The schema file shipped with the package."""
    return json.loads(importlib.resources.files("aroa_bt.app").joinpath(SCHEMA_FILE).read_text())


def write(path: str | Path) -> None:
    Path(path).write_text(json.dumps(schema(), indent=2) + "\n")
