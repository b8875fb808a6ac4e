"""What a waypoint asks for on arrival, one node each (as Nav2's WaitAtWaypoint and
PhotoAtWaypoint): face its ``heading``, hold still its ``wait``, take a ``snapshot``.

Each node says what it does in ``HANDLES`` (a waypoint's key or action name); a mission whose
waypoint asks for something its tree has no node for is refused when it loads. A waypoint that
does not ask for it (a detour's corner, a plain ``[x, y]``) passes through at once. A tree adds an
action by a node of its own with a ``HANDLES`` of its own, put in the ``Arrive`` sequence.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from aroa_bt.behaviours.base import COMMAND_PORT, AroaBehaviour, Status, port, tunable
from aroa_bt.behaviours.path import TURN_INPUTS, Turn
from aroa_bt.drivers.rover import Command, Pose

from aroa_bt.core.frames import wrap_deg
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.perception.depth_camera import DepthFrame
from aroa_bt.perception.local_map import LocalMap

#: The kind of the events these nodes record.
WAYPOINT_ACTION = "waypoint_action"
GOAL_IN = {"goal": port(Waypoint, "the waypoint arrived at")}


class FaceWaypointHeading(AroaBehaviour):
    """Turns in place to the waypoint's ``heading`` (SUCCESS at once without one, or within the
    heading tolerance). The turn is the path following's (``Turn``): STOP and a rest first, done
    when the rover reports it. A turn the map shows no room for is left out (the rover stays as it
    arrived, which is safe) and said in the record; a lost pose or a timeout fails the mission
    (``abort_reason``), as any turn's does."""

    HANDLES = "heading"
    INPUT_PORTS = {**TURN_INPUTS, **GOAL_IN,
                   "local_map": port(LocalMap, "the local obstacle map (room to turn)", required=False),
                   "heading_tolerance": tunable("facing within this of the heading is done, deg")}
    OUTPUT_PORTS = {**COMMAND_PORT, "abort_reason": port(str, "why the mission must end", required=False)}

    def initialise(self) -> None:
        self.turn: Turn | None = None

    def update(self) -> Status:
        goal: Waypoint = self.get_input("goal")
        if goal.heading is None:
            self.feedback_message = "no heading asked"
            return Status.SUCCESS
        if self.turn is None:
            err = wrap_deg(goal.heading - self.get_input("pose").heading)
            if abs(err) <= self.tunable("heading_tolerance"):
                self.feedback_message = f"facing {goal.heading:.1f} deg"
                return Status.SUCCESS
            self.turn = Turn(goal.heading, err > 0, self.ctx.clock.now())
        status = self.turn.step(self, self.read("local_map"))
        if status == Status.FAILURE:
            if self.turn.blocked:
                self.ctx.record.event(WAYPOINT_ACTION, f"{goal.name}: heading {goal.heading:g} deg left out "
                                      f"({self.turn.blocked})")
                self.feedback_message = self.turn.blocked
                return Status.SUCCESS
            self._set_output("abort_reason", self.turn.failure)
            self.feedback_message = self.turn.failure
            return status
        self.feedback_message = f"facing {goal.heading:.1f} deg" if status == Status.SUCCESS else \
            f"turning to {goal.heading:.1f} deg"
        return status


class WaitAtWaypoint(AroaBehaviour):
    """Holds STOP for the waypoint's ``wait`` (mission clock), then SUCCESS."""

    HANDLES = "wait"
    INPUT_PORTS = dict(GOAL_IN)
    OUTPUT_PORTS = dict(COMMAND_PORT)

    def initialise(self) -> None:
        self.since: float | None = None

    def update(self) -> Status:
        goal: Waypoint = self.get_input("goal")
        if goal.wait <= 0.0:
            self.feedback_message = "no wait asked"
            return Status.SUCCESS
        now = self.ctx.clock.now()
        if self.since is None:
            self.since = now
        left = goal.wait - (now - self.since)
        if left <= 0.0:
            self.feedback_message = f"waited {goal.wait:g} s"
            return Status.SUCCESS
        self.request(Command.STOP, why=f"wait at {goal.name or 'the waypoint'}")
        self.feedback_message = f"{left:.1f} s to wait"
        return Status.RUNNING


class SnapshotAtWaypoint(AroaBehaviour):
    """For a waypoint whose actions hold ``snapshot``: saves the latest depth frame (16-bit PNG,
    mm, 0 where invalid: ``aroa detect`` reads it) and the pose (JSON) in the context's
    ``snapshot_dir``, named by the waypoint (and the lap, after the first). Always SUCCESS: a
    snapshot that cannot be taken (no frame, a full disk) is said in the record and the result,
    and the mission goes on."""

    HANDLES = "snapshot"
    INPUT_PORTS = {**GOAL_IN, "pose": port(Pose, "estimated pose"),
                   "depth": port(DepthFrame, "the latest depth frame", required=False),
                   "route": port(Route, "the route (the lap under way)", required=False)}
    OUTPUT_PORTS: dict = {}

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        #: The files written, in order (for the result).
        self.saved: list[str] = []

    def update(self) -> Status:
        goal: Waypoint = self.get_input("goal")
        if self.HANDLES not in goal.actions:
            self.feedback_message = "no snapshot asked"
            return Status.SUCCESS
        route: Route | None = self.read("route")
        lap = route.lap if route is not None else 0
        stem = (goal.name or f"waypoint_{goal.x:.2f}_{goal.y:.2f}") + (f"_lap{lap + 1}" if lap else "")
        try:
            files = self._save(stem, goal, lap)
        except OSError as e:
            self.ctx.record.event(WAYPOINT_ACTION, f"{stem}: snapshot failed ({e.strerror or e})")
            self.feedback_message = "snapshot failed"
            return Status.SUCCESS
        self.saved.extend(files)
        self.ctx.record.event(WAYPOINT_ACTION, f"{stem}: snapshot " + ", ".join(Path(f).name for f in files))
        self.feedback_message = f"saved {stem}"
        return Status.SUCCESS

    def _save(self, stem: str, goal: Waypoint, lap: int) -> list[str]:
        folder = self.ctx.snapshot_dir
        if folder is None:
            raise OSError("no folder to save snapshots in")
        folder.mkdir(parents=True, exist_ok=True)
        pose: Pose = self.get_input("pose")
        frame: DepthFrame | None = self.read("depth")
        files = []
        info = {"waypoint": goal.name, "target": [goal.x, goal.y], "lap": lap + 1, "time_s": self.ctx.clock.now(),
                "pose": {"x": pose.x, "y": pose.y, "heading": pose.heading}, "depth": None}
        if frame is not None:
            png = folder / f"{stem}.png"
            mm = np.nan_to_num(frame.depth * 1000.0, nan=0.0)
            if not cv2.imwrite(str(png), np.clip(np.rint(mm), 0, 65535).astype(np.uint16)):
                raise OSError(f"cannot write {png}")
            c = frame.camera
            info.update(depth=png.name, depth_scale=0.001, frame_seq=frame.seq, frame_stamp=frame.stamp,
                        camera={"width": c.width, "height": c.height, "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy})
            files.append(str(png))
        else:
            self.ctx.record.event(WAYPOINT_ACTION, f"{stem}: no depth frame to save, the pose only")
        meta = folder / f"{stem}.json"
        meta.write_text(json.dumps(info, indent=2) + "\n")
        files.append(str(meta))
        return files

