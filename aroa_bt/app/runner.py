"""The runner: ticks the tree at the tick rate until the mission ends, and always ends in STOP.

STOP is sent when the tree succeeds or fails, when the time limit passes, on Ctrl-C (and the
signals and closed outputs that stand for it), on an operator's Stop and on any exception raised
by a behaviour or a driver. After every tick that a view needs it, it takes the snapshot the
views read (``View.needs_snapshot``; a view without that attribute gets one every tick).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Protocol

import numpy as np
import py_trees

from aroa_bt.app import snapshot
from aroa_bt.app.mission import Mission
from aroa_bt.app.operator import OperatorInbox, apply_edit
from aroa_bt.app.tree import load_tree
from aroa_bt.behaviours.context import Context
from aroa_bt.behaviours.localising import Localise
from aroa_bt.behaviours.waypoint_actions import SnapshotAtWaypoint
from aroa_bt.core import keys
from aroa_bt.core.battery import Battery
from aroa_bt.core.clock import Clock
from aroa_bt.core.frames import wrap_deg
from aroa_bt.core.record import MISSION_END, OBSTACLE_STOP, STATIC, WAYPOINT_REACHED, MissionRecord
from aroa_bt.core.route import Route
from aroa_bt.drivers.link import RoverLink
from aroa_bt.drivers.rover import Command
from aroa_bt.perception.keepout import Keepout

Status = py_trees.common.Status

@dataclass
class Result:
    arrived: bool
    reason: str
    sim_time_s: float
    wall_time_s: float
    ticks: int
    path_length_m: float
    final_error_est_m: float | None
    final_error_true_m: float | None
    collisions: int | None
    min_clearance_m: float | None
    inserted_waypoints: list[list[float]]
    stops: int
    static_confirmations: int
    commands: dict[str, int]
    #: The last command sent to the rover: STOP, always, when a mission ends.
    last_command: str | None = None
    interrupted: bool = False
    error: bool = False
    #: The route as finally run: the mission's waypoints reached, then those left (operator edits included).
    route: list[list[float]] = field(default_factory=list)
    #: Route waypoints given up as unreachable.
    skipped_waypoints: list[list[float]] = field(default_factory=list)
    #: One per mission waypoint reached, in order: the waypoint, the estimated pose's distance
    #: from it then, the true pose's (simulation only) and the heading's error (estimated less
    #: true, deg; simulation only).
    waypoint_errors: list[dict[str, Any]] = field(default_factory=list)
    #: The estimated heading less the true heading at the end, deg (simulation only).
    final_heading_error_deg: float | None = None
    #: The localisation: its state at the end, the seconds spent in each state, the matches
    #: taken and refused, and the median and slowest match times, ms (None: no localisation).
    localisation: dict[str, Any] | None = None
    #: Laps of the waypoints done (a patrol's; 1 for a mission done once).
    laps_done: int = 0
    #: The files the waypoints' snapshots wrote, in order.
    snapshots: list[str] = field(default_factory=list)
    #: The way home, if the rover turned for it: why, and whether it got there (None: it did not).
    home: dict[str, Any] | None = None
    #: The battery at the end: level, filtered and last read voltage, V (None: not judged).
    battery: dict[str, Any] | None = None
    #: Where a resumed mission carries on (``aroa run --resume``): the index of the first of the
    #: mission's waypoints not reached in the lap under way (None: none left), and the
    #: estimated pose at the end, [x, y, heading].
    next_waypoint: int | None = None
    final_pose: list[float] | None = None
    #: The mission's name (a resumed run checks it is the same mission's).
    mission: str = ""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def exit_code(self) -> int:
        if self.interrupted:
            return 130
        if self.error:  # an exception no behaviour handles: a bug (sysexits' EX_SOFTWARE), not a safe failure
            return 70
        return 0 if self.arrived else 1


class View(Protocol):
    """Shown or written from the run. ``needs_snapshot`` (optional, True when missing): False for
    a view that never reads ``run.snapshot``, so the runner need not take one for it."""

    def start(self, run: "Run") -> None: ...
    def update(self, run: "Run") -> None: ...
    def stop(self, run: "Run", result: Result) -> None: ...


class QuietView:
    needs_snapshot = False

    def start(self, run: "Run") -> None:
        pass

    def update(self, run: "Run") -> None:
        pass

    def stop(self, run: "Run", result: Result) -> None:
        pass


class Run:
    """One mission on one rig: the tree, its context and its route."""

    def __init__(self, mission: Mission, rig, root: py_trees.behaviour.Behaviour | None = None,
                 snapshot_dir: Path | None = None) -> None:
        """``snapshot_dir``: where the waypoints' snapshots go (default: ``<mission>_snapshots``
        beside the mission file)."""
        self.mission, self.rig = mission, rig
        self.clock: Clock = rig.clock
        self.params = mission.params
        self.record = MissionRecord(self.clock)
        self.link = RoverLink(rig.rover, self.clock, self.params.resend_period)
        self.ctx = Context(self.clock, self.params, self.link, rig.obstacles, self.record,
                           prior_map=mission.map.on_grid(self.params) if mission.map is not None else None,
                           start_uncertain=mission.start_uncertain,
                           snapshot_dir=snapshot_dir or mission.file.with_name(mission.file.stem + "_snapshots"),
                           home=mission.home, zones=mission.zones,
                           keepout=Keepout(mission.zones, self.params) if mission.zones else None)
        self.root = root or load_tree(mission.tree, self.ctx)
        self.operator = OperatorInbox()
        self._bb = py_trees.blackboard.Client(name="runner")
        for key in keys.RUNNER_KEYS:
            self._bb.register_key(key=f"/{key}", access=py_trees.common.Access.WRITE)
        self._bb.set(keys.ROUTE, mission.route())
        self._bb.set(keys.PAUSED, False)
        self._bb.set(keys.GO_HOME, False)
        self.ticks = 0
        self.estimated_path: list[tuple[float, float, float]] = []
        #: The latest snapshot (None until one is taken): what the views read.
        self.snapshot: snapshot.TickSnapshot | None = None
        #: What the views may know of the rig (the detection's correction and envelope), fixed now.
        self.setup = snapshot.Setup.of(rig)
        self._snapshots = snapshot.Snapshots(self.root)
        self._events_seen = 0
        self._avoidance = [n for n in self.root.iterate() if n.name.rsplit(".", 1)[-1] == keys.AVOIDANCE]
        self.waypoint_errors: list[dict[str, Any]] = []
        self._localise = [n for n in self.root.iterate() if isinstance(n, Localise)]
        self._snapshot_nodes = [n for n in self.root.iterate() if isinstance(n, SnapshotAtWaypoint)]
        self._localisation_time: dict[str, float] = {}
        self.record.subscribe(self._on_event)

    @property
    def sim(self):
        return self.rig.sim

    @property
    def route(self) -> Route:
        return self._bb.get(keys.ROUTE)

    @property
    def avoiding(self) -> bool:
        """An avoidance is under way: route edits wait until it is over."""
        return any(n.status == Status.RUNNING for n in self._avoidance)

    def tick(self, take_snapshot: bool = True) -> Status:
        """One tick; then the snapshot, unless ``take_snapshot`` is False (no view needs it)."""
        self._take_operator()
        self.root.tick_once()
        self.ticks += 1
        if take_snapshot:
            self.take_snapshot()
        loc = py_trees.blackboard.Blackboard.storage.get(keys.LOCALISATION)
        if loc is not None:
            times = self._localisation_time
            times[loc.state] = times.get(loc.state, 0.0) + self.params.tick_period
        pose = py_trees.blackboard.Blackboard.storage.get(keys.POSE)
        if pose is not None and (not self.estimated_path or self.estimated_path[-1][1:] != (pose.x, pose.y)):
            self.estimated_path.append((self.clock.now(), pose.x, pose.y))
        return self.root.status

    def take_snapshot(self) -> snapshot.TickSnapshot:
        """The snapshot of the tree and the blackboard now, made the latest."""
        events = self.record.history()
        new, self._events_seen = len(events) - self._events_seen, len(events)
        sim = self.sim
        self.snapshot = self._snapshots.take(self.clock.now(), self.ticks, events, new,
                                             sim.true_pose if sim is not None else None)
        return self.snapshot

    def lasting_map(self) -> tuple[np.ndarray, tuple[float, float], float] | None:
        """The map that lasts the mission as the rover remembers it (``LocalMap.remembered``: what
        a saved map holds): log-odds [iy, ix], the mission x, y of its corner (m) and its
        resolution (m); None before the tree has a map."""
        local_map = py_trees.blackboard.Blackboard.storage.get(keys.LOCAL_MAP)
        extent = local_map.lasting_extent() if local_map is not None else None
        if extent is None:
            return None
        (ix0, iy0), shape = extent
        res = local_map.resolution
        return local_map.remembered((ix0, iy0), shape), (ix0 * res, iy0 * res), res

    def _on_event(self, event) -> None:
        if event.kind != WAYPOINT_REACHED:
            return
        route: Route = self._bb.get(keys.ROUTE)
        if not route.reached or route.reached[-1].inserted:
            return  # a detour's corner: not one of the mission's waypoints
        wp = route.reached[-1]
        pose = py_trees.blackboard.Blackboard.storage.get(keys.POSE)
        entry = {"waypoint": [round(wp.x, 3), round(wp.y, 3)],
                 "error_est_m": _r(math.hypot(pose.x - wp.x, pose.y - wp.y)) if pose is not None else None,
                 "error_true_m": None, "heading_error_deg": None}
        sim = self.sim
        if sim is not None:
            tp = sim.true_pose
            entry["error_true_m"] = _r(math.hypot(tp.x - wp.x, tp.y - wp.y))
            if pose is not None:
                entry["heading_error_deg"] = _r(wrap_deg(pose.heading - tp.heading))
        self.waypoint_errors.append(entry)

    def _take_operator(self) -> None:
        self._bb.set(keys.PAUSED, self.operator.paused)
        self._bb.set(keys.GO_HOME, self.operator.home_asked)
        estimate = self.operator.estimate
        if estimate is not None:  # a port never holds None: unset until the operator gives one
            self._bb.set(keys.POSE_ESTIMATE, estimate)
        if self.avoiding:
            return
        for edit in self.operator.take_edits():
            try:
                self._bb.set(keys.ROUTE, apply_edit(self.route, edit))
                self.record.event("route_edit", f"operator: {edit.op} waypoint"
                                  + (f" ({edit.x:.2f}, {edit.y:.2f})" if edit.op != "delete" else f" {edit.index}"))
            except IndexError as e:
                self.record.event("route_edit", f"operator edit refused: {e}")

    def execute(self, views: "View | Iterable[View] | None" = None) -> Result:
        views = _views(views)
        snapshots = any(getattr(view, "needs_snapshot", True) for view in views)
        p = self.params
        t0, wall0 = self.clock.now(), time.monotonic()
        arrived, interrupted, error = False, False, False
        reason = ""
        try:
            if snapshots and self.snapshot is None:
                self.take_snapshot()  # tick 0: the views start from the run as it stands
            for view in views:
                view.start(self)
            next_tick = t0
            while True:
                status = self.tick(snapshots)
                for view in views:
                    view.update(self)
                if status == Status.SUCCESS:
                    skipped = self.route.skipped
                    if self.homing:  # home after giving up: a safe failure, not an arrival
                        reason = f"failed safely: {self.homing}; back home"
                    elif len(self.route):  # only an empty route is an arrival, whatever the tree says
                        reason = f"failed safely: the tree ended with {len(self.route)} waypoint(s) left"
                    elif skipped:
                        reason = ("failed safely: the route is done but unreachable waypoints were skipped: "
                                  + ", ".join(f"({w.x:.2f}, {w.y:.2f})" for w in skipped))
                    else:
                        arrived, reason = True, "arrived: every waypoint reached"
                    break
                if status == Status.FAILURE:
                    reason = self._failure_reason()
                    break
                if self.operator.stop_reason:
                    reason = f"failed safely: {self.operator.stop_reason}"
                    break
                if self.clock.now() - t0 >= p.time_limit:
                    reason = f"time limit: not arrived after {p.time_limit:g} s"
                    break
                # A late tick starts the next period from now rather than ticking in a burst.
                next_tick = max(next_tick + p.tick_period, self.clock.now())
                self.clock.sleep(next_tick - self.clock.now())
        except KeyboardInterrupt as e:
            interrupted, reason = True, f"interrupted ({getattr(e, 'reason', 'Ctrl-C')})"
        except Exception as e:  # a behaviour or a driver failed: stop, report, never move on
            error, reason = True, f"error: {type(e).__name__}: {e}"
        finally:
            self._stop_everything()
        self.record.event(MISSION_END, reason)
        if snapshots and self.snapshot is not None:
            # The last tick's snapshot with the end's events and the STOP sent after it: the node
            # states as the last tick left them, not as stopping the tree reset them.
            events = self.record.history()
            self.snapshot = dataclasses.replace(
                self.snapshot, events=events, sent=self.link.sent,
                new_events=self.snapshot.new_events + len(events) - self._events_seen)
            self._events_seen = len(events)
        result = self._result(arrived, reason, t0, wall0, interrupted, error)
        for view in views:
            view.stop(self, result)
        return result

    def _stop_everything(self) -> None:
        try:
            self.root.stop(Status.INVALID)  # terminate() of running behaviours
        except BaseException:  # even a second Ctrl-C here must not skip the STOP below
            pass
        for attempt in range(2):  # a second Ctrl-C while stopping must not leave the rover moving
            try:
                self.link.send(Command.STOP)
                break
            except KeyboardInterrupt:
                continue
            except Exception:
                break
        self.rig.close()

    @property
    def homing(self) -> str:
        """Why the rover turned for home ("" while it has not)."""
        return py_trees.blackboard.Blackboard.storage.get(keys.HOMING) or ""

    def _failure_reason(self) -> str:
        abort = py_trees.blackboard.Blackboard.storage.get(keys.ABORT_REASON)
        if abort:
            return f"failed safely: {abort}" + (f" (on the way home: {self.homing})" if self.homing else "")
        tip = self.root.tip()
        msg = tip.feedback_message if tip is not None else ""
        name = tip.name.rsplit(".", 1)[-1] if tip is not None else self.root.name
        return f"failed safely: {name} failed" + (f" ({msg})" if msg else "")

    def _result(self, arrived: bool, reason: str, t0: float, wall0: float, interrupted: bool, error: bool) -> Result:
        last = self.mission.waypoints[-1]
        try:
            tel = self.link.telemetry()
        except BaseException:  # the driver that failed: report what is known
            tel = None
        # The pose the tree last worked with (the localisation's, when it corrects the odometry).
        pose = py_trees.blackboard.Blackboard.storage.get(keys.POSE)
        if pose is None and tel is not None:
            pose = tel.pose
        est_err = math.hypot(pose.x - last.x, pose.y - last.y) if pose is not None else None
        sim = self.sim
        true_err = collisions = clearance = heading_err = None
        if sim is not None:
            tp = sim.true_pose
            true_err = math.hypot(tp.x - last.x, tp.y - last.y)
            if pose is not None:
                heading_err = wrap_deg(pose.heading - tp.heading)
            collisions, clearance = int(sim.collisions), float(sim.min_clearance)
            length = float(sim.path_length)
        else:
            pts = self.estimated_path
            length = sum(math.hypot(b[1] - a[1], b[2] - a[2]) for a, b in zip(pts, pts[1:]))
        route = self.route
        arrived_home = bool(self.homing) and not len(route) and reason.endswith("back home")
        return Result(
            arrived=arrived, reason=reason, sim_time_s=round(self.clock.now() - t0, 3),
            wall_time_s=round(time.monotonic() - wall0, 3), ticks=self.ticks, path_length_m=round(length, 3),
            final_error_est_m=_r(est_err), final_error_true_m=_r(true_err), collisions=collisions,
            min_clearance_m=_r(clearance) if clearance is not None and math.isfinite(clearance) else None,
            inserted_waypoints=[[round(w.x, 3), round(w.y, 3)] for w in route.inserted],
            stops=self.record.counts[OBSTACLE_STOP], static_confirmations=self.record.counts[STATIC],
            commands=dict(self.link.counts),
            last_command=self.link.last_command.name if self.link.last_command is not None else None,
            interrupted=interrupted, error=error, route=route.as_run(),
            skipped_waypoints=[[round(w.x, 3), round(w.y, 3)] for w in route.skipped],
            waypoint_errors=list(self.waypoint_errors), final_heading_error_deg=_r(heading_err),
            localisation=self._localisation_result(), laps_done=route.lap,
            snapshots=[f for n in self._snapshot_nodes for f in n.saved],
            home={"why": self.homing, "reached": arrived_home} if self.homing else None,
            battery=_battery(py_trees.blackboard.Blackboard.storage.get(keys.BATTERY)),
            next_waypoint=route.next_index, mission=self.mission.name,
            final_pose=[_r(pose.x), _r(pose.y), _r(pose.heading)] if pose is not None else None)

    def _localisation_result(self) -> dict[str, Any] | None:
        loc = py_trees.blackboard.Blackboard.storage.get(keys.LOCALISATION)
        if loc is None:
            return None
        times = [t for n in self._localise for t in n.match_times]
        return {"state": loc.state, "reason": loc.reason, "accepted": loc.accepted, "rejected": loc.rejected,
                "seconds": {k: round(v, 2) for k, v in sorted(self._localisation_time.items())},
                "match_ms_median": _r(float(np.median(times))) if times else None,
                "match_ms_max": _r(max(times)) if times else None}


def _views(views: "View | Iterable[View] | None") -> list:
    if views is None:
        return [QuietView()]
    if hasattr(views, "update"):
        return [views]
    return list(views)


def _battery(b: Battery | None) -> dict[str, Any] | None:
    if b is None:
        return None
    return {"level": b.level, "volts": _r(b.volts) if math.isfinite(b.volts) else None,
            "reading": _r(b.reading) if math.isfinite(b.reading) else None, "reason": b.reason}


def _r(v: float | None) -> float | None:
    return None if v is None else round(float(v), 4)
