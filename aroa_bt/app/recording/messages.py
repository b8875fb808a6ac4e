"""The JSON messages of a recording (``aroa_bt.app.recording.schemas``), encoded to bytes.

The writer process makes them from the plain values of ``aroa_bt.app.recording.items``, several every
tick, on a core the tick may need: the ones that repeat are cheap. A tree node's JSON is made again
only when the node changed, a scan's array only when it differs from the last scan's, and the
map's base64 is spliced in rather than passed through the JSON encoder. Numbers that are not
finite are ``null``. The mission and the depth correction are made once, by the recorder.
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from aroa_bt.app.recording.items import WIDE_FIELDS

_LOG_LEVEL = {"safety_stop": 3, "mission_end": 2}


def dumps(message: dict[str, Any]) -> bytes:
    return json.dumps(message, allow_nan=False, separators=(",", ":")).encode()


def _object(members: dict[str, Any], encoded: dict[str, bytes]) -> bytes:
    """A JSON object of ``members`` followed by ``encoded``, members already in JSON, spliced in."""
    parts = [dumps(members)[1:-1]] if members else []
    parts += [b'"%s":%s' % (name.encode(), value) for name, value in encoded.items()]
    return b"{" + b",".join(parts) + b"}"


def stamp(t: float) -> dict[str, int]:
    ns = max(0, int(round(t * 1e9)))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _num(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def nums(a: Any) -> list[float | None]:
    """An array as a JSON list: floats, ``None`` where not finite."""
    a = np.asarray(a, dtype=np.float64)
    finite = np.isfinite(a)
    return a.tolist() if finite.all() else np.where(finite, a, None).tolist()


def _quat_of_heading(heading_deg: float) -> dict[str, float]:
    """Mission heading (deg clockwise from +y) as a rotation about z (up) from +x, as Foxglove draws it."""
    yaw = math.radians(90.0 - heading_deg) if math.isfinite(heading_deg) else 0.0
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def mission(run, t: float, depth_rate_hz: float | None) -> bytes:
    m = run.mission
    try:
        text = m.file.read_text()
    except OSError:
        text = ""
    try:
        tree_xml = Path(m.tree).read_text()
    except OSError:
        tree_xml = ""
    params = {f.name: getattr(m.params, f.name) for f in fields(m.params)}
    return dumps({"timestamp": stamp(t), "file": str(m.file), "name": m.name, "text": text, "tree": str(m.tree),
                  "tree_xml": tree_xml, "waypoints": [[w.x, w.y] for w in m.waypoints],
                  "start": {"x": m.start.x, "y": m.start.y, "heading": m.start.heading},
                  "params": params, "camera": dict(m.camera), "rover": dict(m.rover),
                  "depth_rate_hz": depth_rate_hz,
                  "zones": [{"type": z.type, "polygon": [list(q) for q in z.polygon], "speed": z.speed} for z in m.zones],
                  "home": {"x": m.home.x, "y": m.home.y, "via": m.home.via, "on_failure": m.home.on_failure}
                  if m.home is not None else None})


def depth_correction(correction, t: float) -> bytes:
    return dumps({"timestamp": stamp(t), **{k: float(getattr(correction, k)) for k in ("shift_m", "a", "b", "c")}})


def calibration(c: dict[str, Any]) -> bytes:
    """The camera model (``items.camera``) as a ``foxglove.CameraCalibration``."""
    k = [c["fx"], 0.0, c["cx"], 0.0, c["fy"], c["cy"], 0.0, 0.0, 1.0]
    return dumps({"timestamp": stamp(c["stamp"]), "frame_id": "camera", "width": c["width"], "height": c["height"],
                  "distortion_model": "plumb_bob" if c["dist"] else "", "D": c["dist"], "K": k,
                  "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                  "P": [c["fx"], 0.0, c["cx"], 0.0, 0.0, c["fy"], c["cy"], 0.0, 0.0, 0.0, 1.0, 0.0]})


def telemetry(tel: dict[str, Any]) -> bytes:
    return dumps({"timestamp": stamp(tel["stamp"]), "stamp": tel["stamp"], "seq": tel["seq"],
                  "command_seq": tel["command_seq"], "x": _num(tel["x"]), "y": _num(tel["y"]),
                  "heading": _num(tel["heading"]), "state": tel["state"], "pose_valid": tel["pose_valid"],
                  "faults": tel["faults"], "ir_ranges": nums(tel["ir_ranges"])})


def pose_and_tf(tel: dict[str, Any]) -> tuple[bytes, bytes] | None:
    """The rover's pose and its transform from the mission frame; None while the pose is unknown."""
    if not all(math.isfinite(tel[k]) for k in ("x", "y")):
        return None
    ts = stamp(tel["stamp"])
    position = {"x": tel["x"], "y": tel["y"], "z": 0.0}
    orientation = _quat_of_heading(tel["heading"])
    return (dumps({"timestamp": ts, "frame_id": "mission", "pose": {"position": position, "orientation": orientation}}),
            dumps({"timestamp": ts, "parent_frame_id": "mission", "child_frame_id": "rover",
                   "translation": position, "rotation": orientation}))


def command(sent: dict[str, Any]) -> bytes:
    return dumps({"timestamp": stamp(sent["at"]), "command": sent["command"], "parameter": sent["parameter"],
                  "seq": sent["seq"], "at": sent["at"], "why": sent["why"]})


def event(ev: dict[str, Any]) -> bytes:
    return dumps({"timestamp": stamp(ev["t"]), "level": _LOG_LEVEL.get(ev["kind"], 2), "message": ev["text"],
                  "name": ev["kind"], "file": "", "line": 0})


class ObstacleScans:
    """Scans one after the other; an array equal to the last scan's (the columns' offsets, the
    bearings: the same every frame) is not encoded again."""

    def __init__(self) -> None:
        self._last: dict[str, tuple[bytes, bytes]] = {}

    def _array(self, name: str, raw: bytes) -> bytes:
        """float64 values as a JSON list."""
        last = self._last.get(name)
        if last is None or last[0] != raw:
            last = raw, json.dumps(nums(np.frombuffer(raw, np.float64)), allow_nan=False, separators=(",", ":")).encode()
            self._last[name] = last
        return last[1]

    def encode(self, s: dict[str, Any]) -> bytes:
        """A scan (``items.scan``) as an ``aroa.ObstacleScan``."""
        wide = s["wide"]
        return _object({"timestamp": stamp(s["stamp"]), **{k: s[k] for k in ("stamp", "seq", "valid_fraction", "blind")}}, {
            "column_offsets": self._array("column_offsets", s["column_offsets"]),
            "column_nearest": self._array("column_nearest", s["column_nearest"]),
            "wide": b"null" if wide is None else _object({}, {
                f: self._array(f, wide[f]) for f in WIDE_FIELDS})})


def grid(g: dict[str, Any]) -> bytes:
    """The local map (``items.local_map``) as a ``foxglove.Grid``, row by row (y), one uint8 cell each."""
    cols = g["cols"]
    # base64 needs no JSON escaping: the encoder would only copy and scan it.
    return _object({"timestamp": stamp(g["stamp"]), "frame_id": "mission",
                    "pose": {"position": {"x": g["origin"][0], "y": g["origin"][1], "z": 0.0},
                             "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                    "column_count": cols, "cell_size": {"x": g["resolution"], "y": g["resolution"]},
                    "row_stride": cols, "cell_stride": 1, "fields": [{"name": "occupancy", "offset": 0, "type": 1}]},
                   {"data": b'"' + base64.b64encode(g["cells"]) + b'"'})


class TreeStatus:
    """The tree after each tick; a node's JSON is kept while the node stays as it was."""

    def __init__(self) -> None:
        self._nodes: dict[int, tuple[Any, bytes]] = {}

    def encode(self, tick: dict[str, Any]) -> bytes:
        """A tick (``items.TickItems``) as an ``aroa.TreeStatus``."""
        parts = []
        for node in tick["nodes"]:
            known = self._nodes.get(node[0])
            if known is None or known[0] != node:
                uid, name, kind, status, feedback, depth = node
                known = node, dumps({"uid": uid, "name": name, "kind": kind, "status": status,
                                     "feedback": feedback, "depth": depth})
                self._nodes[uid] = known
            parts.append(known[1])
        return _object({"timestamp": stamp(tick["t"]), "tick": tick["tick"], "t": tick["t"],
                        "unsafe_reason": tick["unsafe_reason"], "abort_reason": tick["abort_reason"],
                        "paused": tick["paused"], "goal": tick["goal"], "route": tick["route"]},
                       {"nodes": b"[" + b",".join(parts) + b"]"})
