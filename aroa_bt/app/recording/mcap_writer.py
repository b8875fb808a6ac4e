"""``aroa run --record FILE``: the mission into one MCAP file, written by a process of its own.

``McapRecorder`` is a view. Its ``update()`` takes from the tick's snapshot (an immutable value)
what is new (``aroa_bt.app.recording.items``) and hands it to the writer process
(``aroa_bt.app.recording.writer_process``) through a pipe and shared memory (``aroa_bt.app.recording.pipe``),
a batch of ticks at a time, without waiting: what the writer cannot take yet waits in a bounded
queue, and a snapshot that finds the queue full is counted as dropped (events never are). The
tick never waits for the disk, nor for the encoding's share of an interpreter: the writer has its
own. It writes each new depth frame (at the camera's rate, or no faster than ``depth_rate_hz``),
each new telemetry with the pose and its transform, each command sent, the tree after every tick,
each new obstacle scan and local map, and every event. The mission, the camera model and the depth
correction are written once. ``stop()`` hands over what is queued and waits for the file to be
finished (summary and index), so a run ended by Ctrl-C leaves a complete file; the drop count is
in the file's ``aroa.recorder`` metadata.

The project's channels are JSON (``aroa_bt.app.recording.schemas``). Beside them, the ROS 2 topics
``aroa run --ros2`` publishes, under the same names (the mission's ``ros2.namespace``, default
``/aroa``) and types, made by the same code (``aroa_bt.app.ros2.stream``), ros2msg schemas and CDR
as MCAP's ROS 2 profile has them: a recording looks in Foxglove as the live rover does. Among them
the depth frames, on ``kinect2/sd/image_depth_rect`` (``/aroa/kinect2/sd/image_depth_rect``):
``sensor_msgs/msg/Image`` 32FC1 metres as the detection saw them (NaN: no depth), so a replay
computes the same scans, the camera's frame number as the message's sequence, each with the
camera model on ``kinect2/sd/camera_info``. Their stamps are the run's clock, as every channel's
log time (the live graph's are UNIX time).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from aroa_bt.app.recording import messages
from aroa_bt.app.recording.feed import Feed
from aroa_bt.app.recording.items import TickItems
from aroa_bt.app.recording.schemas import CHANNELS
from aroa_bt.app.ros2.config import Ros2Config
from aroa_bt.app.ros2.view import MOUNT, extras
from aroa_bt.perception.depth_correction import DepthCorrection

#: Snapshots waiting for the writer: a few seconds of ticks at 30 Hz.
QUEUE_SIZE = 256
#: Snapshots handed over at a time: one system call and one wake-up of the writer for several ticks.
BATCH = 8
#: Run time between two takings of the link's, camera's and IR rangers' health, s: ``diagnostics``
#: goes once a second.
HEALTH_PERIOD = 1.0


class McapRecorder:
    """A view that records the mission into ``path`` (see the module's docstring)."""

    def __init__(self, path: str | Path, depth_rate_hz: float | None = None, queue_size: int = QUEUE_SIZE,
                 ros2: Ros2Config | None = None, checks: str = "not run") -> None:
        """``ros2``: the namespace and distro of the ROS 2 topics; ``checks``: the pre-mission
        checks as ``diagnostics`` says them."""
        self.path = Path(path)
        self.ros2 = ros2 or Ros2Config()
        self._checks = checks
        self._health_t = -float("inf")
        self.depth_rate_hz = depth_rate_hz
        self.written: dict[str, int] = {topic: 0 for topic in CHANNELS}
        self.error: str | None = None
        self._items = TickItems(depth_rate_hz)
        #: The writer process.
        self.feed = Feed("aroa_bt.app.recording.writer_process", queue_size, min(BATCH, queue_size))

    @property
    def dropped(self) -> int:
        """Snapshots the writer's queue had no room for."""
        return self.feed.dropped

    # ------------------------------------------------------------------------------- the view
    def start(self, run) -> None:
        t = run.clock.now()
        correction = run.setup.depth_correction or DepthCorrection()  # none: zero
        start = {"path": str(self.path), "t": t, "depth_rate_hz": self.depth_rate_hz,
                 "mission": messages.mission(run, t, self.depth_rate_hz),
                 "depth_correction": messages.depth_correction(correction, t),
                 "ros2": {"namespace": self.ros2.namespace, "distro": self.ros2.distro, "checks": self._checks,
                          "mount": {k: float(getattr(run.mission.params, k)) for k in MOUNT},
                          "ranges": (float(run.mission.params.min_range), float(run.mission.params.max_range))}}
        self.feed.open(start)
        reply = self.feed.reply()
        if not reply.get("ready"):
            self._end()
            raise OSError(f"recording {self.path}: {reply.get('error') or 'the writer process did not start'}")

    def update(self, run) -> None:
        snap = run.snapshot
        self.feed.events(snap)
        item, marks = self._item(snap)
        if self.feed.put(("tick", item)):
            if "health" in item:
                self._health_t = snap.t
            self._items.sent(marks)

    def stop(self, run, result) -> None:
        if not self.feed.running:
            return
        # The runner's STOP after the last tick is in the last snapshot only: it ends the commands topic.
        snap = run.snapshot
        last = None
        if snap is not None:
            self.feed.events(snap)  # the end's
            last = self._items.last_command(snap.sent, f"the run ended: {result.reason}")
        if last is not None:
            self.feed.force(("command", last))
        for _attempt in range(3):  # a second Ctrl-C while the file is finished must not lose it
            try:
                self._end()
                break
            except KeyboardInterrupt:
                continue
        if self.error:
            print(f"aroa: recording {self.path}: {self.error}", file=sys.stderr)

    # ------------------------------------------------------------------------------- tick thread
    def _item(self, snap) -> tuple[dict[str, Any], dict[str, Any]]:
        """What is new since the last item went, with what the ROS 2 topics need beyond it (as the
        bridge's view takes it): the health once a second."""
        item, marks = self._items.take(snap)
        if snap.t - self._health_t >= HEALTH_PERIOD:
            item["health"] = extras(snap)
        return item, marks

    # ------------------------------------------------------------------------------- the writer process
    def _end(self) -> None:
        """The stop frame after everything queued, then the writer's account, once it has finished
        the file. Interrupted, it can be called again and goes on where it was."""
        if not self.feed.running:
            return
        self.feed.close()
        final = self.feed.reply()
        code = self.feed.wait()
        self.written.update(final.get("written", {}))
        self.error = self.error or final.get("error") or (
            None if "written" in final else f"the writer process ended (exit code {code})")
