"""What the console sends: a snapshot as JSON parts, the depth image and the local map as images.

Each part is a top-level key of the page's state; the server sends a browser only the parts that
changed since it last sent them (deltas). Numbers are rounded to what a person reads, NaN becomes
null (browsers' JSON has no NaN).
"""

from __future__ import annotations

import base64
import json
import math
from typing import Any

import cv2
import numpy as np

from aroa_bt.app.snapshot import TickSnapshot
from aroa_bt.core import keys
from aroa_bt.drivers.rover import Command

#: Node status as one letter, as the page draws it (the terminal view's marks).
STATUS_LETTER = {"SUCCESS": "S", "FAILURE": "F", "RUNNING": "R", "INVALID": "-"}
#: Depth images are downscaled to at most this width (px) before they are compressed.
DEPTH_WIDTH = 160
DEPTH_JPEG_QUALITY = 70
#: Full colour resolution (4:4:4) where OpenCV offers it (4.5.5 on): the hit marks are small.
_JPEG_OPTIONS = [cv2.IMWRITE_JPEG_QUALITY, DEPTH_JPEG_QUALITY] + (
    [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444]
    if hasattr(cv2, "IMWRITE_JPEG_SAMPLING_FACTOR_444") else [])
#: Shown in magenta over the colour map: the pixels inside the obstacle envelope.
HIT_BGR = (255, 0, 255)


#: The waypoints reached the state carries, the latest.
REACHED_SENT = 200


def _asks(w) -> str:
    """What a waypoint asks for on arrival, in a few words ("" for nothing)."""
    parts = ([f"heading {w.heading:g}\u00b0"] if w.heading is not None else []) + \
        ([f"wait {w.wait:g} s"] if w.wait > 0 else []) + list(w.actions)
    return ", ".join(parts)


def dumps(message: dict[str, Any]) -> str:
    return json.dumps(message, separators=(",", ":"), allow_nan=False)


def _f(v: float | None, digits: int = 3) -> float | None:
    if v is None:
        return None
    v = float(v)
    return round(v, digits) if math.isfinite(v) else None


def command_text(command: Command | None, parameter: float) -> str:
    if command is None:
        return "none yet"
    if command in (Command.TURN_LEFT, Command.TURN_RIGHT):
        return f"{command.name} {parameter:.1f} deg"
    if command in (Command.FORWARD, Command.BACKWARD):
        return f"{command.name} {parameter:.2f} m/s"
    return command.name


def tree_shape(snap: TickSnapshot) -> list[list[Any]]:
    """[uid, name, kind, depth] of every node: the tree's shape never changes during a run."""
    return [[n.uid, n.name, n.kind, n.depth] for n in snap.nodes]


def avoiding(snap: TickSnapshot) -> bool:
    return any(n.name == keys.AVOIDANCE and n.status.name == "RUNNING" for n in snap.nodes)


def state_parts(snap: TickSnapshot, speed: tuple[float, float] | None) -> dict[str, Any]:
    """The page's state from one snapshot, by part. ``speed``: (m/s, deg/s) from the poses."""
    pose = snap.pose
    tel, link, cam, scan, sent, req = snap.telemetry, snap.link, snap.camera, snap.scan, snap.sent, snap.request
    route = snap.route
    nearest = None
    if scan is not None and len(scan.column_nearest):
        nearest = _f(float(np.min(scan.column_nearest)))
    return {
        "clock": {"t": _f(snap.t, 2), "tick": snap.tick},
        "pose": None if pose is None else [_f(pose.x), _f(pose.y), _f(pose.heading, 1)],
        "speed": None if speed is None else [_f(speed[0]), _f(speed[1], 1)],
        "telemetry": None if tel is None else {
            "state": tel.state.name, "seq": tel.seq, "command_seq": tel.command_seq,
            "pose_valid": bool(tel.pose_valid), "age": _f(snap.t - tel.stamp, 2),
            "faults": sorted(tel.faults), "ir": [_f(r) for r in tel.ir_ranges]},
        "command": {
            "sent": command_text(sent.command if sent else None, sent.parameter if sent else 0.0),
            "seq": sent.seq if sent else 0,
            "request": command_text(req.command, req.parameter) if req else "",
            "why": req.why if req else ""},
        "link": None if link is None else {
            "ok": bool(link.ok), "reason": link.reason,
            "counters": {k: _f(v, 2) for k, v in sorted(link.counters.items())}},
        "camera": None if cam is None else {"ok": bool(cam.ok), "reason": cam.reason, "dropped": cam.dropped},
        "scan": None if scan is None else {"blind": bool(scan.blind), "valid": _f(scan.valid_fraction, 2),
                                          "nearest": nearest, "seq": scan.seq},
        "route": {
            # Each point with what it asks for on arrival (heading, wait, actions), "" for nothing.
            "points": [[_f(w.x), _f(w.y), bool(w.inserted), _asks(w)] for w in route.points],
            # The latest only: a patrol's laps would send more every time.
            "reached": [[_f(w.x), _f(w.y)] for w in route.reached[-REACHED_SENT:] if not w.inserted],
            "patrol": None if not route.patrol else {"lap": route.lap, "laps": route.laps},
            "skipped": [[_f(w.x), _f(w.y)] for w in route.skipped],
            "goal": None if snap.goal is None else [_f(snap.goal.x), _f(snap.goal.y)]},
        "localisation": None if snap.localisation is None else {
            "state": snap.localisation.state, "reason": snap.localisation.reason,
            "sigma": [_f(v) for v in snap.localisation.sigma[:2]] + [_f(snap.localisation.sigma[2], 1)],
            "correction": [_f(v) for v in snap.localisation.correction[:2]] + [_f(snap.localisation.correction[2], 1)]},
        "flags": {"paused": bool(snap.paused), "avoiding": avoiding(snap), "unsafe": snap.unsafe_reason,
                  "abort": snap.abort_reason},
        "nodes": [[n.uid, STATUS_LETTER.get(n.status.name, "-"), n.feedback] for n in snap.nodes],
    }


def fleet_part(fleet: Any) -> dict[str, Any] | None:
    """The rovers on the ROS 2 router (``aroa_bt.app.ros2.fleet.Fleet``); None: ROS 2 is off."""
    return None if fleet is None else {"on": True, **fleet.as_dict()}


def _data_url(kind: str, data: np.ndarray) -> str:
    return f"data:image/{kind};base64," + base64.b64encode(data.tobytes()).decode("ascii")


def depth_image(depth: np.ndarray, hits: np.ndarray | None, max_range: float) -> tuple[str, int, int]:
    """The depth image downscaled, colour-mapped (near warm, far cold, invalid black) with the
    envelope's hits in magenta, as a JPEG data URL; and its width and height."""
    d = np.asarray(depth, dtype=np.float32)
    h, w = d.shape
    step = max(1, int(math.ceil(w / DEPTH_WIDTH)))
    hh, hw = h // step, w // step
    small = d[:hh * step:step, :hw * step:step]
    valid = np.isfinite(small) & (small > 0)
    near = np.clip(255.0 - np.where(valid, small, 0.0) * (255.0 / max_range), 0.0, 255.0)
    img = cv2.applyColorMap(near.astype(np.uint8), cv2.COLORMAP_TURBO)
    img[~valid] = 0
    if hits is not None:
        # A block is marked when any of its pixels is a hit (a thin obstacle must not vanish).
        blocks = np.asarray(hits)[:hh * step, :hw * step].reshape(hh, step, hw, step).any(axis=(1, 3))
        # Grown by a pixel: JPEG halves the colour resolution, a lone pixel would fade.
        img[cv2.dilate(blocks.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)] = HIT_BGR
    ok, jpg = cv2.imencode(".jpg", img, _JPEG_OPTIONS)
    if not ok:
        raise ValueError("cannot encode the depth image")
    return _data_url("jpeg", jpg), img.shape[1], img.shape[0]


def shown_map(window: Any, lasting: Any) -> Any:
    """The map the page draws: the map that lasts with the window's newest evidence over it (at
    one resolution; the window alone when the map that lasts is coarser or absent)."""
    if lasting is None or window is None or abs(lasting.resolution - window.resolution) > 1e-9:
        return window if window is not None else lasting
    res = window.resolution
    (lx, ly), (wx, wy) = lasting.origin, window.origin
    dx, dy = int(round((wx - lx) / res)), int(round((wy - ly) / res))
    wh, ww = window.grid.shape
    lh, lw = lasting.grid.shape
    x0, y0 = min(0, dx), min(0, dy)
    x1, y1 = max(lw, dx + ww), max(lh, dy + wh)
    grid = np.full((y1 - y0, x1 - x0), 128, np.uint8)
    grid[-y0:-y0 + lh, -x0:-x0 + lw] = lasting.grid
    grid[dy - y0:dy - y0 + wh, dx - x0:dx - x0 + ww] = window.grid
    return type(window)(grid, (lx + x0 * res, ly + y0 * res), res, window.stamp)


def map_image(grid: np.ndarray) -> str:
    """The local map as a grey PNG data URL: free white, unknown grey, occupied black; the top row
    is the map's far edge (+y), as the page draws the mission frame."""
    g = 255 - np.flipud(np.asarray(grid, dtype=np.uint8))
    ok, png = cv2.imencode(".png", np.ascontiguousarray(g))
    if not ok:
        raise ValueError("cannot encode the map")
    return _data_url("png", png)
