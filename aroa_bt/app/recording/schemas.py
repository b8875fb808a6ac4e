"""The project's JSON channels of a recording and their schemas (the ROS 2 topics beside them, the
depth image among them, are the live graph's: ``aroa_bt.app.recording.writer_process``).

Foxglove's well-known schemas (``foxglove.*``, as published by Foxglove in JSON Schema form) let
Foxglove open a recording as it is: the camera model, the pose, the frame transform, the event log
and the local map. The project's own messages (telemetry, the tree,
the scan, the commands, the mission) have schemas of their own named ``aroa.*``. Messages are
JSON; bytes are base64, as Foxglove's JSON encoding has them; numbers that are not finite
(``inf`` "nothing there", ``NaN`` "no reading") are written as ``null``.
"""

from __future__ import annotations

from typing import Any

_TIME = {"type": "object", "title": "time", "properties": {
    "sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
_VEC3 = {"type": "object", "title": "foxglove.Vector3", "properties": {
    k: {"type": "number"} for k in ("x", "y", "z")}}
_QUAT = {"type": "object", "title": "foxglove.Quaternion", "properties": {
    k: {"type": "number"} for k in ("x", "y", "z", "w")}}
_POSE = {"type": "object", "title": "foxglove.Pose", "properties": {"position": _VEC3, "orientation": _QUAT}}
_STR, _INT, _NUM, _BOOL = {"type": "string"}, {"type": "integer"}, {"type": "number"}, {"type": "boolean"}
_BYTES = {"type": "string", "contentEncoding": "base64"}
_NUMS = {"type": "array", "items": {"type": ["number", "null"]}}


def _obj(title: str, description: str, **properties: Any) -> dict[str, Any]:
    return {"title": title, "description": description, "type": "object", "properties": properties}


FOXGLOVE = {
    "foxglove.RawImage": _obj(
        "foxglove.RawImage", "A raw image", timestamp=_TIME, frame_id=_STR, width=_INT, height=_INT,
        encoding=_STR, step=_INT, data=_BYTES),
    "foxglove.CameraCalibration": _obj(
        "foxglove.CameraCalibration", "Camera calibration parameters", timestamp=_TIME, frame_id=_STR,
        width=_INT, height=_INT, distortion_model=_STR, D={"type": "array", "items": _NUM},
        K={"type": "array", "items": _NUM, "minItems": 9, "maxItems": 9},
        R={"type": "array", "items": _NUM, "minItems": 9, "maxItems": 9},
        P={"type": "array", "items": _NUM, "minItems": 12, "maxItems": 12}),
    "foxglove.PoseInFrame": _obj(
        "foxglove.PoseInFrame", "A timestamped pose for an object or reference frame in 3D space",
        timestamp=_TIME, frame_id=_STR, pose=_POSE),
    "foxglove.FrameTransform": _obj(
        "foxglove.FrameTransform", "A transform between two reference frames in 3D space",
        timestamp=_TIME, parent_frame_id=_STR, child_frame_id=_STR, translation=_VEC3, rotation=_QUAT),
    "foxglove.Log": _obj(
        "foxglove.Log", "A log message", timestamp=_TIME,
        level={"title": "foxglove.LogLevel", "type": "integer", "oneOf": [
            {"title": n, "const": i} for i, n in enumerate(("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"))]},
        message=_STR, name=_STR, file=_STR, line={"type": "integer", "minimum": 0}),
    "foxglove.Grid": _obj(
        "foxglove.Grid", "A 2D grid of data", timestamp=_TIME, frame_id=_STR, pose=_POSE,
        column_count={"type": "integer", "minimum": 0},
        cell_size={"type": "object", "title": "foxglove.Vector2", "properties": {"x": _NUM, "y": _NUM}},
        row_stride={"type": "integer", "minimum": 0}, cell_stride={"type": "integer", "minimum": 0},
        fields={"type": "array", "items": {"type": "object", "title": "foxglove.PackedElementField", "properties": {
            "name": _STR, "offset": {"type": "integer", "minimum": 0}, "type": {"type": "integer"}}}},
        data=_BYTES),
}

AROA = {
    "aroa.Telemetry": _obj(
        "aroa.Telemetry", "The rover's telemetry as received: pose in the mission frame (m, heading deg "
        "clockwise from +y), motion state, IR ranges (m; null: no reading)", timestamp=_TIME, stamp=_NUM,
        seq=_INT, command_seq=_INT, x=_NUM, y=_NUM, heading={"type": ["number", "null"]}, state=_STR,
        pose_valid=_BOOL, faults={"type": "array", "items": _STR}, ir_ranges=_NUMS),
    "aroa.Command": _obj(
        "aroa.Command", "A command sent to the rover (parameter: m/s or target heading, deg)", timestamp=_TIME,
        command=_STR, parameter=_NUM, seq=_INT, at=_NUM, why=_STR),
    "aroa.TreeStatus": _obj(
        "aroa.TreeStatus", "The behaviour tree after one tick: every node (uid depth first from 1)",
        timestamp=_TIME, tick=_INT, t=_NUM, unsafe_reason=_STR, abort_reason=_STR, paused=_BOOL,
        goal={"type": ["array", "null"], "items": _NUM},
        route={"type": "array", "items": {"type": "array", "items": _NUM}},
        nodes={"type": "array", "items": {"type": "object", "properties": {
            "uid": _INT, "name": _STR, "kind": _STR, "status": _STR, "feedback": _STR, "depth": _INT}}}),
    "aroa.ObstacleScan": _obj(
        "aroa.ObstacleScan", "The obstacle scan of one depth frame: nearest forward distance (m; null: "
        "free) per column of the envelope (lateral offsets m, + right); the whole view as a 2D scan from "
        "origin (rover frame, m): per bin of bearings (its centre, deg clockwise from ahead), the hit's "
        "range (m; null: none) and its own bearing within the bin (deg), and the range seen free (m) along "
        "the bin's ray (deg)",
        timestamp=_TIME, stamp=_NUM, seq=_INT, valid_fraction=_NUM, blind=_BOOL, column_offsets=_NUMS,
        column_nearest=_NUMS, wide={"type": ["object", "null"], "properties": {
            "origin": _NUMS, "bearings": _NUMS, "hit_range": _NUMS, "hit_bearing": _NUMS, "ray_bearings": _NUMS,
            "free_range": _NUMS}}),
    "aroa.DepthCorrection": _obj(
        "aroa.DepthCorrection", "The depth correction applied to the frames' depth by the detection: "
        "depth += shift_m + a + b x_norm + c y_norm (m)", timestamp=_TIME,
        shift_m=_NUM, a=_NUM, b=_NUM, c=_NUM),
    "aroa.Mission": _obj(
        "aroa.Mission", "The mission as run: its file and text, tree, route, start, every parameter, its "
        "zones (mission frame, m) and home",
        timestamp=_TIME, file=_STR, name=_STR, text=_STR, tree=_STR, tree_xml=_STR,
        waypoints={"type": "array", "items": {"type": "array", "items": _NUM}},
        start={"type": "object", "properties": {"x": _NUM, "y": _NUM, "heading": _NUM}},
        params={"type": "object"}, camera={"type": "object"}, rover={"type": "object"},
        depth_rate_hz={"type": ["number", "null"]},
        zones={"type": "array", "items": {"type": "object", "properties": {
            "type": _STR, "polygon": {"type": "array", "items": {"type": "array", "items": _NUM}},
            "speed": {"type": ["number", "null"]}}}},
        home={"type": ["object", "null"], "properties": {"x": _NUM, "y": _NUM, "via": _STR, "on_failure": _STR}}),
}

SCHEMAS = {**FOXGLOVE, **AROA}

#: topic -> schema name. Frames: ``mission`` (x right, y forward, z up), ``rover``, ``camera``.
CHANNELS = {
    "/camera/calibration": "foxglove.CameraCalibration",
    "/camera/depth_correction": "aroa.DepthCorrection",
    "/rover/telemetry": "aroa.Telemetry",
    "/rover/pose": "foxglove.PoseInFrame",
    "/tf": "foxglove.FrameTransform",
    "/rover/commands": "aroa.Command",
    "/tree/status": "aroa.TreeStatus",
    "/events": "foxglove.Log",
    "/perception/scan": "aroa.ObstacleScan",
    "/map/local": "foxglove.Grid",
    "/mission": "aroa.Mission",
}
