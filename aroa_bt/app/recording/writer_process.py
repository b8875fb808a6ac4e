"""The recording's writer: frames (``aroa_bt.app.recording.pipe``) on stdin, one MCAP file out.

``McapRecorder`` starts it as ``python -m aroa_bt.app.recording.writer_process RING_FD ACK_FD`` (the
shared ring's descriptor, the acknowledgements' pipe, ``aroa_bt.app.recording.pipe``): the encoding (JSON,
CDR, LZ4) and the disk get an interpreter of their own, so they never hold the tick's, and the
lowest CPU priority, so on a busy core the tick goes first. It ignores Ctrl-C, SIGTERM and
SIGHUP, which reach it too (its process group, systemd's stop): the recorder ends it, after the
run's last message, with a ``stop`` frame; a closed pipe (the recorder's process died) ends it
too. Either way the file is finished (summary and index).

Frames: ``("start", {path, t, mission, depth_correction, depth_rate_hz, ros2})`` first (``ros2``: the
namespace, distro, mount, ranges and checks of the ROS 2 topics, ``aroa_bt.app.ros2.stream``), then
``("tick", item)`` (``aroa_bt.app.recording.items``), ``("event", {t, kind, text})``, the command
sent after the last tick (``("command", {at, command, parameter, seq, why})``: the STOP that
ends every run) and ``("stop", {dropped})``. Its stdout carries one JSON line when the file is open (or could not
be) and one at the end: the messages written per topic and the first error.
"""

from __future__ import annotations

import json
import mmap
import os
import signal
import sys
from typing import Any

from aroa_bt.app.recording import messages
from aroa_bt.app.recording.pipe import read_frames
from aroa_bt.app.recording.schemas import CHANNELS, SCHEMAS
from aroa_bt.app.ros2 import topics
from aroa_bt.app.ros2.names import qualified
from aroa_bt.app.ros2.stream import DEPTH_IMAGE, TopicStream, logger_of, typestore_of

#: The signals that end a run (Ctrl-C, systemctl stop, a closed terminal): for the executive only.
ENDING = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}


class Recording:
    """One MCAP file being written, message by message."""

    def __init__(self, start: dict[str, Any]) -> None:
        from mcap.writer import CompressionType, Writer

        self.written: dict[str, int] = {topic: 0 for topic in CHANNELS}
        self.error: str | None = None
        self.depth_rate_hz = start["depth_rate_hz"]
        self._file = open(start["path"], "wb")
        # LZ4 compresses a depth frame in a quarter of zstd's time, to a file a quarter bigger.
        self._writer = Writer(self._file, compression=CompressionType.LZ4)
        self._writer.start(profile="", library="aroa-bt")
        schema_ids = {name: self._writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
                      for name, schema in SCHEMAS.items()}
        self._channels = {topic: self._writer.register_channel(topic, "json", schema_ids[schema])
                          for topic, schema in CHANNELS.items()}
        self._tree = messages.TreeStatus()
        self._scans = messages.ObstacleScans()
        self._ros = self._ros2_channels(start["ros2"])
        self._write("/mission", start["t"], start["mission"])
        self._write("/camera/depth_correction", start["t"], start["depth_correction"])
        self._write_ros(self._stream.run(start["t"], 0.0))  # stamps on the run's clock, as the log times

    def _ros2_channels(self, ros2: dict[str, Any]) -> dict[str, str]:
        """The live graph's topics, the depth image too, as channels under their fully qualified
        names; topic -> that name."""
        ts = typestore_of(ros2["distro"])
        self._stream = TopicStream(ts, logger_of(ros2["namespace"]), ros2["mount"], tuple(ros2["ranges"]),
                                   ros2["checks"])
        names = {}
        for topic in topics.PUBLISHED:
            name = names[topic.name] = qualified(ros2["namespace"], topic.name)
            msgdef, _ = ts.generate_msgdef(topic.type, ros_version=2)
            schema = self._writer.register_schema(topic.type, "ros2msg", msgdef.encode())
            self._channels[name] = self._writer.register_channel(name, "cdr", schema)
            self.written[name] = 0
        return names

    def _write_ros(self, out: list[tuple[str, float, bytes]], depth_seq: int | None = None) -> None:
        """``depth_seq``: the camera's frame number, as the depth image's sequence: a replay numbers
        its frames by it, as the recorded scans are."""
        for topic, t, data in out:
            self._write(self._ros[topic], t, data, sequence=depth_seq if topic == DEPTH_IMAGE else None)

    def add(self, kind: str, body: dict[str, Any]) -> None:
        if self.error:
            return  # the file cannot be written: read on, write nothing
        try:
            if kind == "tick":
                self._tick(body)
            elif kind == "event":
                self._write("/events", body["t"], messages.event(body))
                self._write_ros(self._stream.event(body))
            elif kind == "command":
                self._write("/rover/commands", body["at"], messages.command(body))
        except Exception as e:  # a full disk must not stop the mission: say it at the end
            self.error = f"{type(e).__name__}: {e}"

    def finish(self, dropped: int | None) -> None:
        try:
            self._writer.add_metadata("aroa.recorder", {
                "dropped_snapshots": "" if dropped is None else str(dropped), "error": self.error or "",
                "depth_rate_hz": "" if self.depth_rate_hz is None else f"{self.depth_rate_hz:g}"})
            self._writer.finish()
        except Exception as e:
            self.error = self.error or f"{type(e).__name__}: {e}"
        self._file.close()

    def _write(self, topic: str, t: float, data: bytes, sequence: int | None = None) -> None:
        ns = max(0, int(round(t * 1e9)))
        self._writer.add_message(self._channels[topic], log_time=ns, publish_time=ns, data=data,
                                 sequence=self.written[topic] if sequence is None else sequence)
        self.written[topic] += 1

    def _tick(self, item: dict[str, Any]) -> None:
        if "camera" in item:
            self._write("/camera/calibration", item["camera"]["stamp"], messages.calibration(item["camera"]))
        tel = item.get("telemetry")
        if tel is not None:
            self._write("/rover/telemetry", tel["stamp"], messages.telemetry(tel))
            pose = messages.pose_and_tf(tel)
            if pose is not None:
                self._write("/rover/pose", tel["stamp"], pose[0])
                self._write("/tf", tel["stamp"], pose[1])
        if "sent" in item:
            self._write("/rover/commands", item["sent"]["at"], messages.command(item["sent"]))
        self._write("/tree/status", item["t"], self._tree.encode(item))
        if "scan" in item:
            self._write("/perception/scan", item["scan"]["stamp"], self._scans.encode(item["scan"]))
        if "map" in item:
            self._write("/map/local", item["map"]["stamp"], messages.grid(item["map"]))
        depth = item.get("depth")
        self._write_ros(self._stream.tick(item), None if depth is None else depth["seq"] & 0xFFFFFFFF)


def _say(message: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(message) + "\n")
    sys.stdout.flush()


def main() -> int:
    for sig in ENDING:
        signal.signal(sig, signal.SIG_IGN)  # the recorder ends the recording, after the run's last message
    signal.pthread_sigmask(signal.SIG_UNBLOCK, ENDING)  # the recorder started it with them blocked
    # Below the tick on a shared core. In the executive's session, so in its scheduling group
    # (Linux's autogroup): alone in the group once the run is over, it finishes at the group's share.
    os.nice(19)
    ring_fd, ack_fd = (int(a) for a in sys.argv[1:3])
    frames = read_frames(sys.stdin.buffer, mmap.mmap(ring_fd, os.fstat(ring_fd).st_size), ack_fd)
    first = next(frames, None)
    if first is None or first[0] != "start":
        _say({"error": "no start frame"})
        return 1
    try:
        recording = Recording(first[1])
    except Exception as e:  # the file cannot be opened: the recorder raises it
        _say({"error": f"{type(e).__name__}: {e}"})
        return 1
    _say({"ready": True})
    dropped: int | None = None
    try:
        for kind, body in frames:
            if kind == "stop":
                dropped = body["dropped"]
                break
            recording.add(kind, body)
        else:
            recording.error = recording.error or "the run ended without stopping the recording"
    except Exception as e:  # a damaged frame: keep what was written
        recording.error = recording.error or f"reading the run's frames: {type(e).__name__}: {e}"
    recording.finish(dropped)
    _say({"written": recording.written, "error": recording.error})
    return 0


if __name__ == "__main__":
    sys.exit(main())
