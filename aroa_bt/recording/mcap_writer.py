"""``aroa run --record FILE``: the mission into one MCAP file, written off the tick thread.

``McapRecorder`` is a view. Its ``update()`` only puts the tick's snapshot (an immutable value)
on a bounded queue, and counts it as dropped when the queue is full: the tick never waits for the
disk. A writer thread turns snapshots into messages (``aroa_bt.recording.schemas``): each new
depth frame (at the camera's rate, or no faster than ``depth_rate_hz``), each new telemetry with
the pose and its transform, each command sent, the tree after every tick, each new obstacle scan
and local map, and every event. The mission, the camera model and the depth correction are
written once. ``stop()`` drains the queue and finishes the file (summary and index), so a run
ended by Ctrl-C leaves a complete file; the drop count is in the file's ``aroa.recorder``
metadata.

The depth frames are ROS 2 ``sensor_msgs/msg/Image`` in CDR (Foxglove reads it as it is), 32FC1
metres as the detection saw them (NaN: no depth), so a replay computes the same scans; the other
channels are JSON.
"""

from __future__ import annotations

import base64
import json
import math
import queue
import sys
import threading
from dataclasses import fields
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from aroa_bt.perception.depth_correction import DepthCorrection
from aroa_bt.recording.cdr_image import IMAGE_MSG, IMAGE_SCHEMA, image_cdr
from aroa_bt.recording.schemas import CHANNELS, SCHEMAS

_STOP = object()
#: Snapshots waiting for the writer: a few seconds of ticks at 30 Hz.
QUEUE_SIZE = 256
_LOG_LEVEL = {"safety_stop": 3, "mission_end": 2}


def _time(t: float) -> dict[str, int]:
    ns = max(0, int(round(t * 1e9)))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _num(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _nums(a: Any) -> list[float | None]:
    return [v if math.isfinite(v) else None for v in np.asarray(a, dtype=np.float64).tolist()]


def _quat_of_heading(heading_deg: float) -> dict[str, float]:
    """Mission heading (deg clockwise from +y) as a rotation about z (up) from +x, as Foxglove draws it."""
    yaw = math.radians(90.0 - heading_deg) if math.isfinite(heading_deg) else 0.0
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


class McapRecorder:
    """A view that records the mission into ``path`` (see the module's docstring)."""

    def __init__(self, path: str | Path, depth_rate_hz: float | None = None, queue_size: int = QUEUE_SIZE) -> None:
        self.path = Path(path)
        self.depth_rate_hz = depth_rate_hz
        self.dropped = 0
        self.written: dict[str, int] = {topic: 0 for topic in CHANNELS}
        self.error: str | None = None
        self._queue: queue.Queue = queue.Queue(maxsize=queue_size)
        self._thread: threading.Thread | None = None
        self._file: BinaryIO | None = None
        self._writer: Any = None
        self._channels: dict[str, int] = {}
        self._last: dict[str, Any] = {}

    # ------------------------------------------------------------------------------- the view
    def start(self, run) -> None:
        from mcap.writer import CompressionType, Writer

        self._file = self.path.open("wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="aroa-bt")
        schema_ids = {name: self._writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
                      for name, schema in SCHEMAS.items()}
        image_schema = self._writer.register_schema(IMAGE_SCHEMA, "ros2msg", IMAGE_MSG.encode())
        for topic, schema in CHANNELS.items():
            if schema == IMAGE_SCHEMA:  # raw pixels: no base64, no JSON on the writer's busiest message
                self._channels[topic] = self._writer.register_channel(topic, "cdr", image_schema)
            else:
                self._channels[topic] = self._writer.register_channel(topic, "json", schema_ids[schema])
        t = run.clock.now()
        self._write("/mission", t, self._mission(run, t))
        detector = getattr(run.rig.obstacles, "detector", None)
        correction = getattr(detector, "correction", None) or DepthCorrection()  # none: zero
        self._write("/camera/depth_correction", t, {"timestamp": _time(t), **{
            k: float(getattr(correction, k)) for k in ("shift_m", "a", "b", "c")}})
        run.record.subscribe(self._on_event)
        self._thread = threading.Thread(target=self._drain, name="mcap-recorder", daemon=True)
        self._thread.start()

    def update(self, run) -> None:
        self._put(run.snapshot)

    def stop(self, run, result) -> None:
        if self._thread is None:
            return
        for _attempt in range(3):  # a second Ctrl-C while the file is finished must not lose it
            try:
                self._queue.put(_STOP)
                self._thread.join()
                break
            except KeyboardInterrupt:
                continue
        self._thread = None
        for _attempt in range(3):
            try:
                self._finish()
                break
            except KeyboardInterrupt:
                continue
        if self.error:
            print(f"aroa: recording {self.path}: {self.error}", file=sys.stderr)

    # ------------------------------------------------------------------------------- tick thread
    def _put(self, item: Any) -> None:
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def _on_event(self, event) -> None:
        self._put(event)

    # ------------------------------------------------------------------------------- writer thread
    def _drain(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            if self.error:
                continue  # the file cannot be written: keep the queue moving, write nothing
            try:
                if hasattr(item, "kind"):
                    self._event(item)
                elif item is not None:
                    self._snapshot(item)
            except Exception as e:  # a full disk must not stop the mission: say it at the end
                self.error = f"{type(e).__name__}: {e}"

    def _finish(self) -> None:
        if self._writer is not None:
            try:
                self._writer.add_metadata("aroa.recorder", {
                    "dropped_snapshots": str(self.dropped), "error": self.error or "",
                    "depth_rate_hz": "" if self.depth_rate_hz is None else f"{self.depth_rate_hz:g}"})
                self._writer.finish()
            except Exception as e:
                self.error = self.error or f"{type(e).__name__}: {e}"
            self._writer = None
        if self._file is not None:
            self._file.close()
            self._file = None

    def _write(self, topic: str, t: float, message: dict[str, Any]) -> None:
        ns = max(0, int(round(t * 1e9)))
        self._writer.add_message(self._channels[topic], log_time=ns, publish_time=ns, sequence=self.written[topic],
                                 data=json.dumps(message, allow_nan=False, separators=(",", ":")).encode())
        self.written[topic] += 1

    def _changed(self, key: str, value: Any) -> bool:
        if value is None or self._last.get(key) == value:
            return False
        self._last[key] = value
        return True

    def _event(self, ev) -> None:
        self._write("/events", ev.t, {"timestamp": _time(ev.t), "level": _LOG_LEVEL.get(ev.kind, 2),
                                      "message": ev.text, "name": ev.kind, "file": "", "line": 0})

    def _snapshot(self, s) -> None:
        t = s.t
        frame = s.depth
        if frame is not None and self._changed("depth", frame.seq):
            if "calibration" not in self._last:
                self._last["calibration"] = True
                self._write("/camera/calibration", frame.stamp, self._calibration(frame))
            last = self._last.get("depth_t")
            if self.depth_rate_hz is None or last is None or frame.stamp - last >= 1.0 / self.depth_rate_hz - 1e-6:
                self._last["depth_t"] = frame.stamp
                ns = max(0, int(round(frame.stamp * 1e9)))
                # The camera's own frame number is the message's sequence: a replay sees its drops.
                self._writer.add_message(self._channels["/camera/depth"], log_time=ns, publish_time=ns,
                                         sequence=int(frame.seq) & 0xFFFFFFFF, data=image_cdr(frame))
                self.written["/camera/depth"] += 1
        tel = s.telemetry
        if tel is not None and self._changed("telemetry", tel.seq):
            self._write("/rover/telemetry", tel.stamp, self._telemetry(tel))
            pose = {"position": {"x": float(tel.pose.x), "y": float(tel.pose.y), "z": 0.0},
                    "orientation": _quat_of_heading(tel.pose.heading)}
            if all(math.isfinite(v) for v in (tel.pose.x, tel.pose.y)):
                self._write("/rover/pose", tel.stamp, {"timestamp": _time(tel.stamp), "frame_id": "mission", "pose": pose})
                self._write("/tf", tel.stamp, {"timestamp": _time(tel.stamp), "parent_frame_id": "mission",
                                               "child_frame_id": "rover", "translation": pose["position"],
                                               "rotation": pose["orientation"]})
        sent = s.sent
        if sent is not None and sent.command is not None and self._changed("sent", sent.seq):
            why = s.request.why if s.request is not None and s.request.command == sent.command else ""
            self._write("/rover/commands", sent.at, {"timestamp": _time(sent.at), "command": sent.command.name,
                                                     "parameter": float(sent.parameter), "seq": int(sent.seq),
                                                     "at": float(sent.at), "why": why})
        self._write("/tree/status", t, self._tree(s))
        scan = s.scan
        if scan is not None and self._changed("scan", scan.seq):
            self._write("/perception/scan", scan.stamp, self._scan(scan))
        grid = s.local_map
        if grid is not None and self._changed("map", grid.stamp):
            self._write("/map/local", grid.stamp, self._grid(grid))

    # ------------------------------------------------------------------------------- messages
    def _mission(self, run, t: float) -> dict[str, Any]:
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
        return {"timestamp": _time(t), "file": str(m.file), "name": m.name, "text": text, "tree": str(m.tree),
                "tree_xml": tree_xml, "waypoints": [[w.x, w.y] for w in m.waypoints],
                "start": {"x": m.start.x, "y": m.start.y, "heading": m.start.heading},
                "params": params, "camera": dict(m.camera), "rover": dict(m.rover),
                "depth_rate_hz": self.depth_rate_hz}

    @staticmethod
    def _calibration(frame) -> dict[str, Any]:
        c = frame.camera
        k = [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0]
        return {"timestamp": _time(frame.stamp), "frame_id": "camera", "width": c.width, "height": c.height,
                "distortion_model": "plumb_bob" if c.dist else "", "D": [float(v) for v in c.dist],
                "K": [float(v) for v in k], "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                "P": [float(c.fx), 0.0, float(c.cx), 0.0, 0.0, float(c.fy), float(c.cy), 0.0, 0.0, 0.0, 1.0, 0.0]}

    @staticmethod
    def _telemetry(tel) -> dict[str, Any]:
        return {"timestamp": _time(tel.stamp), "stamp": float(tel.stamp), "seq": int(tel.seq),
                "command_seq": int(tel.command_seq), "x": _num(tel.pose.x), "y": _num(tel.pose.y),
                "heading": _num(tel.pose.heading), "state": tel.state.name, "pose_valid": bool(tel.pose_valid),
                "faults": sorted(tel.faults), "ir_ranges": _nums(tel.ir_ranges)}

    @staticmethod
    def _tree(s) -> dict[str, Any]:
        return {"timestamp": _time(s.t), "tick": int(s.tick), "t": float(s.t), "unsafe_reason": s.unsafe_reason,
                "abort_reason": s.abort_reason, "paused": bool(s.paused),
                "goal": None if s.goal is None else [float(s.goal.x), float(s.goal.y)],
                "route": [[float(w.x), float(w.y)] for w in s.route.points],
                "nodes": [{"uid": n.uid, "name": n.name, "kind": n.kind, "status": n.status.name,
                           "feedback": n.feedback, "depth": n.depth} for n in s.nodes]}

    @staticmethod
    def _scan(scan) -> dict[str, Any]:
        wide = scan.wide
        return {"timestamp": _time(scan.stamp), "stamp": float(scan.stamp), "seq": int(scan.seq),
                "valid_fraction": float(scan.valid_fraction), "blind": bool(scan.blind),
                "column_offsets": _nums(scan.column_offsets), "column_nearest": _nums(scan.column_nearest),
                "wide": None if wide is None else {"origin": _nums(wide.origin), "bearings": _nums(wide.bearings),
                                                   "hit_range": _nums(wide.hit_range),
                                                   "free_range": _nums(wide.free_range)}}

    @staticmethod
    def _grid(grid) -> dict[str, Any]:
        cells = np.ascontiguousarray(grid.grid, dtype=np.uint8)
        rows, cols = cells.shape
        return {"timestamp": _time(grid.stamp), "frame_id": "mission",
                "pose": {"position": {"x": float(grid.origin[0]), "y": float(grid.origin[1]), "z": 0.0},
                         "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                "column_count": cols, "cell_size": {"x": float(grid.resolution), "y": float(grid.resolution)},
                "row_stride": cols, "cell_stride": 1,
                "fields": [{"name": "occupancy", "offset": 0, "type": 1}],
                "data": base64.b64encode(cells.data).decode("ascii")}
