"""What the writer process needs of each tick's snapshot, as plain values (cheap to pickle).

This runs on the tick's thread, so it only reads fields: arrays go as bytes (float64) or, the
big ones, as ``PickleBuffer`` views that travel out of band. The tree every tick, and the telemetry,
the command sent, the scan, the local map and the depth frame only when they are new since the
last item sent. ``TickItems.take`` makes an item; ``sent`` says it went, so that what a refused
item held goes with the next one.
"""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np

from aroa_bt.core.localisation import OFF


def telemetry(tel) -> dict[str, Any]:
    return {"stamp": float(tel.stamp), "seq": int(tel.seq), "command_seq": int(tel.command_seq),
            "x": float(tel.pose.x), "y": float(tel.pose.y), "heading": float(tel.pose.heading),
            "state": tel.state.name, "pose_valid": bool(tel.pose_valid), "faults": sorted(tel.faults),
            "ir_ranges": tuple(tel.ir_ranges)}


def _f64(a: Any) -> bytes:
    return np.asarray(a, dtype=np.float64).tobytes()


#: The whole-view scan's fields a recording keeps (``aroa_bt.perception.scan.WideScan``): what the
#: localisation and the map read of it, so a replay can be checked against all of it.
WIDE_FIELDS = ("origin", "bearings", "hit_range", "hit_bearing", "ray_bearings", "free_range")


def scan(s) -> dict[str, Any]:
    return {"stamp": float(s.stamp), "seq": int(s.seq), "valid_fraction": float(s.valid_fraction),
            "blind": bool(s.blind), "column_offsets": _f64(s.column_offsets), "column_nearest": _f64(s.column_nearest),
            "wide": None if s.wide is None else wide_scan(s.wide)}


def wide_scan(wide) -> dict[str, bytes]:
    """``WIDE_FIELDS`` of a ``WideScan``, the bearings its own or, where it has none, the bins'."""
    values = {"hit_bearing": wide.hit_bearings(), "ray_bearings": wide.free_bearings()}
    return {f: _f64(values[f] if f in values else getattr(wide, f)) for f in WIDE_FIELDS}


def local_map(m) -> dict[str, Any]:
    """A ``MapSnapshot``: uint8 cells row by row (y), the corner's mission x, y, the cell side, the stamp."""
    cells = np.ascontiguousarray(m.grid, dtype=np.uint8)
    return {"stamp": float(m.stamp), "origin": (float(m.origin[0]), float(m.origin[1])),
            "resolution": float(m.resolution), "rows": cells.shape[0], "cols": cells.shape[1],
            "cells": pickle.PickleBuffer(cells)}


def map_to_odom(loc) -> tuple[float, float, float]:
    """The odometry frame's pose in the mission frame (``map``): the localisation's correction,
    none while it is off (then the mission frame is the odometry's)."""
    if loc is None or loc.state == OFF:
        return (0.0, 0.0, 0.0)
    return tuple(float(v) for v in loc.correction)


def camera(frame) -> dict[str, Any]:
    c = frame.camera
    return {"stamp": float(frame.stamp), "width": int(c.width), "height": int(c.height), "fx": float(c.fx),
            "fy": float(c.fy), "cx": float(c.cx), "cy": float(c.cy), "dist": [float(v) for v in c.dist]}


class TickItems:
    """Snapshots to items, each holding what is new since the last item sent; depth frames no
    faster than ``depth_rate_hz`` (None: every one)."""

    def __init__(self, depth_rate_hz: float | None, nodes: bool = True) -> None:
        """``nodes``: the tree's node states in every item (the ROS 2 bridge has no use for them)."""
        self.depth_rate_hz = depth_rate_hz
        self.nodes = nodes
        self._sent: dict[str, Any] = {}

    def take(self, s) -> tuple[dict[str, Any], dict[str, Any]]:
        """(the item, the marks ``sent`` keeps once it went)."""
        last, marks = self._sent, {}
        item: dict[str, Any] = {
            "t": float(s.t), "tick": int(s.tick), "unsafe_reason": s.unsafe_reason, "abort_reason": s.abort_reason,
            "paused": bool(s.paused), "goal": None if s.goal is None else (float(s.goal.x), float(s.goal.y)),
            "route": [(float(w.x), float(w.y)) for w in s.route.points]}
        if self.nodes:
            item["nodes"] = [(n.uid, n.name, n.kind, n.status.name, n.feedback, n.depth) for n in s.nodes]
        frame = s.depth
        if frame is not None and frame.seq != last.get("depth"):
            marks["depth"] = frame.seq
            if "camera" not in last:
                marks["camera"] = True
                item["camera"] = camera(frame)
            due = last.get("depth_t")
            if self.depth_rate_hz is None or due is None or frame.stamp - due >= 1.0 / self.depth_rate_hz - 1e-6:
                marks["depth_t"] = frame.stamp
                # The camera's own frame number goes with it: a replay sees the camera's drops.
                pixels = np.ascontiguousarray(frame.depth, dtype="<f4")
                item["depth"] = {"stamp": float(frame.stamp), "seq": int(frame.seq), "height": pixels.shape[0],
                                 "width": pixels.shape[1], "pixels": pickle.PickleBuffer(pixels)}
        tel = s.telemetry
        if tel is not None and tel.seq != last.get("telemetry"):
            marks["telemetry"] = tel.seq
            item["telemetry"] = telemetry(tel)
        sent = s.sent
        if self._new_command(sent):
            marks["sent"] = sent.seq
            why = s.request.why if s.request is not None and s.request.command == sent.command else ""
            item["sent"] = command(sent, why)
        if s.scan is not None and s.scan.seq != last.get("scan"):
            marks["scan"] = s.scan.seq
            item["scan"] = scan(s.scan)
        if s.local_map is not None and s.local_map.stamp != last.get("map"):
            marks["map"] = s.local_map.stamp
            item["map"] = local_map(s.local_map)
        item["map_to_odom"] = map_to_odom(s.localisation)
        lasting = s.lasting_map  # the map that lasts the mission, when it was made again
        if lasting is not None and lasting.stamp != last.get("lasting"):
            marks["lasting"] = lasting.stamp
            item["lasting"] = local_map(lasting)
        return item, marks

    def sent(self, marks: dict[str, Any]) -> None:
        self._sent.update(marks)

    def last_command(self, sent, why: str) -> dict[str, Any] | None:
        """The command sent after the last item went (the STOP that ends a run), None when none was."""
        return command(sent, why) if self._new_command(sent) else None

    def _new_command(self, sent) -> bool:
        return sent is not None and sent.command is not None and sent.seq != self._sent.get("sent")


def command(sent, why: str) -> dict[str, Any]:
    return {"at": float(sent.at), "command": sent.command.name, "parameter": float(sent.parameter),
            "seq": int(sent.seq), "why": why}


def event_frames(events) -> list[tuple[str, dict[str, Any]]]:
    """Each event as a frame for the writer processes (the recorder's, the ROS 2 bridge's), to be
    sent with ``force``: never dropped, for they are a few per run, small, and the last says why
    the run ended (a dropped snapshot only delays the next pose)."""
    return [("event", {"t": e.t, "kind": e.kind, "text": e.text}) for e in events]
