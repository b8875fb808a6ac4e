"""``aroa run --ros2``: the rover as a ROS 2 node on Zenoh, published by a process of its own.

``Ros2View`` is a view, made the recorder's way (``aroa_bt.app.recording.mcap_writer``): its
``update()`` takes from the tick's snapshot what is new (``aroa_bt.app.recording.items``, plus
``extras``) and hands it to the bridge process (``aroa_bt.app.ros2.bridge_process``) through the
recorder's pipe and shared ring, without waiting; a snapshot that finds the queue full is
dropped and counted (``dropped``): what it held goes with the next one. The run's events go apart
from the snapshots and are never dropped (a few per run; rosout has every one). The network never
holds the tick: the bridge has its own interpreter, and a slow subscriber costs the bridge, not
the run.

``connect()`` starts the bridge and waits until it is on the graph, before any driver opens: no
router at the endpoint is an error then, and nothing has moved. With control on, a thread reads the
bridge's checked control decisions and gives them to the operator's inbox, as the console does;
a stop always goes through, and if the bridge dies while control is on, the mission stops (its
``aroa/stop`` is gone).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from typing import Any

from aroa_bt.app.operator import RouteEdit, check_waypoint
from aroa_bt.app.recording.feed import Feed
from aroa_bt.app.recording.items import TickItems
from aroa_bt.app.ros2.config import Ros2Config
from aroa_bt.app.ros2.fleet import Fleet
from aroa_bt.core.errors import InputError

#: Run time between two snapshots handed to the bridge, s: what is new goes with the next one
#: (odom and tf at 10 Hz, the scan and the local map at their newest). Each costs the tick the
#: taking and the pickling: every one of 30 ticks a second cost it a fifth more.
SEND_PERIOD = 0.1
QUEUE_SIZE = 256
BATCH = 4
#: How long the bridge may take to join the graph, s.
CONNECT_TIMEOUT = 20.0
MOUNT = ("camera_offset_x", "camera_offset_y", "camera_height", "camera_pitch", "camera_roll")


def extras(snap) -> dict[str, Any]:
    """What the bridge needs beyond the recorder's items: the link's, camera's and IR rangers' health."""
    out: dict[str, Any] = {}
    if snap.link is not None:
        out["link"] = {"ok": bool(snap.link.ok), "reason": snap.link.reason,
                       "counters": {k: float(v) for k, v in snap.link.counters.items()}}
    if snap.camera is not None:
        out["camera"] = {"ok": bool(snap.camera.ok), "reason": snap.camera.reason, "dropped": int(snap.camera.dropped)}
    if snap.telemetry is not None:
        out["ir"] = {"ranges": [float(r) for r in snap.telemetry.ir_ranges], "faults": sorted(snap.telemetry.faults)}
    return out


class Ros2View:
    """A view that puts the run on a ROS 2 graph (see the module's docstring)."""

    def __init__(self, config: Ros2Config, params, checks: str, queue_size: int = QUEUE_SIZE) -> None:
        self.config = config
        self.published: dict[str, int] = {}
        self.error: str | None = None
        #: Every control decision the bridge made (``control.Decision.as_dict``), in order.
        self.controls: list[dict[str, Any]] = []
        self.zid: str | None = None
        #: The aroa nodes the bridge sees on the router (for the console).
        self.fleet = Fleet(config.namespace)
        self._params, self._checks = params, checks
        self._items = TickItems(config.depth_rate or None, nodes=False)  # the tree is for Groot2 and the recording
        #: The bridge process.
        self.feed = Feed("aroa_bt.app.ros2.bridge_process", queue_size, BATCH, ring_size=4 << 20)
        self._reader: threading.Thread | None = None
        self._final: dict[str, Any] = {}
        self._run = None
        self._health: dict[str, Any] | None = None
        self._health_t = -1.0
        self._route = None
        self._sent_t = -math.inf
        self._early: list[dict[str, Any]] = []

    # ------------------------------------------------------------------------------- before the run
    def connect(self) -> None:
        """Start the bridge and wait until it is on the graph; InputError when it cannot be."""
        p = self._params
        start = {"config": self.config.__dict__, "mount": {k: float(getattr(p, k)) for k in MOUNT},
                 "ranges": (float(p.min_range), float(p.max_range)), "checks": self._checks}
        self.feed.open(start)
        reply = self.feed.reply()
        while "control" in reply:  # a sample taken while the bridge joined: applied once the run starts
            self._early.append(reply["control"])
            reply = self.feed.reply()
        if "ready" not in reply:
            self._end()
            raise InputError(None, "--ros2", reply.get("error") or "the ROS 2 bridge did not start")
        self.zid = self.fleet.zid = reply["ready"]

    @property
    def dropped(self) -> int:
        """Snapshots the bridge's queue had no room for."""
        return self.feed.dropped

    # ------------------------------------------------------------------------------- the view
    def start(self, run) -> None:
        if not self.feed.running:
            self.connect()
        self._run = run
        t = run.clock.now()
        self.feed.force(("run", {"t": t, "epoch_offset": time.time() - t}))
        for decision in self._early:
            self.controls.append(decision)
            self._apply(decision)
        self._reader = threading.Thread(target=self._read_controls, name="aroa-ros2-control", daemon=True)
        self._reader.start()

    def update(self, run) -> None:
        snap = run.snapshot
        self.feed.events(snap)
        if snap.t - self._sent_t < SEND_PERIOD:
            return
        item, marks = self._item(snap)
        health = extras(snap)
        if health != self._health or snap.t - self._health_t >= 1.0:
            item["health"] = health
        if not (marks or "health" in item or item["route"] != self._route):
            return  # nothing new this tick
        self._sent_t = snap.t  # refused too: the next try a period on, not every tick while the queue is full
        if self.feed.put(("tick", item)):
            self._items.sent(marks)
            self._route = item["route"]
            if "health" in item:
                self._health, self._health_t = health, snap.t

    def stop(self, run, result) -> None:
        if not self.feed.running:
            return
        snap = run.snapshot
        if snap is not None:
            # What the queue refused last still goes: the graph ends with the run's last pose, scan and map.
            item, marks = self._item(snap)
            if marks or item["route"] != self._route:
                self.feed.force(("tick", item))
            self.feed.events(snap)  # the end's
        for _attempt in range(3):  # a second Ctrl-C while the bridge finishes
            try:
                self._end()
                break
            except KeyboardInterrupt:
                continue
        if self.dropped:
            print(f"aroa: ros2: {self.dropped} snapshot(s) dropped: the bridge could not keep up", file=sys.stderr)
        if self.error:
            print(f"aroa: ros2: {self.error}", file=sys.stderr)

    # ------------------------------------------------------------------------------- tick thread
    def _item(self, snap) -> tuple[dict[str, Any], dict[str, Any]]:
        """What is new since the last item sent: the recorder's (the telemetry carries the
        odometry, odom and tf; the localisation's map -> odom goes with it)."""
        item, marks = self._items.take(snap)
        if not self.config.depth_rate:
            item.pop("depth", None)
        return item, marks

    # ------------------------------------------------------------------------------- control
    def _read_controls(self) -> None:
        while True:
            reply = self.feed.reply()
            if "control" in reply:
                self.controls.append(reply["control"])
                self._apply(reply["control"])
                continue
            if "node" in reply:
                self.fleet.seen(reply["node"]["token"], reply["node"]["live"])
                continue
            self._final = reply
            self.fleet.end()
            if "published" not in reply and self.config.control and not self.feed.stopping and self._run is not None:
                # The bridge died: nobody can stop the rover over ROS 2 any more.
                self._run.operator.stop("the ROS 2 bridge ended: its aroa/stop is gone")
            return

    def _apply(self, decision: dict[str, Any]) -> None:
        operator, op = self._run.operator, decision["op"]
        if op == "stop":
            operator.stop("stopped over ROS 2 (aroa/stop)")
        elif op in ("pause", "resume"):
            operator.pause(op == "pause")
        elif op == "add":
            x, y = check_waypoint(decision["x"], decision["y"], "goal_pose")
            operator.edit(RouteEdit(op="add", x=x, y=y))
        elif op == "relocalise":
            x, y = check_waypoint(decision["x"], decision["y"], "initialpose")
            operator.relocalise(x, y, float(decision["heading"]), tuple(decision["sigma"]))

    # ------------------------------------------------------------------------------- the process
    def _end(self) -> None:
        if not self.feed.running:
            return
        self.feed.close()
        if self._reader is not None:
            self._reader.join()
        else:
            self._final = self.feed.reply()
            while "node" in self._final:  # stopped before the run started
                self._final = self.feed.reply()
            self.fleet.end()
        code = self.feed.wait()
        self.published = self._final.get("published", {})
        self.error = self.error or self._final.get("error") or (
            None if "published" in self._final or self.zid is None else
            f"the bridge process ended (exit code {code})")
