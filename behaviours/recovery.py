"""Recovery: a rover that cannot go on where it stands (too close to see, no room to turn).
A detour corner it cannot quite drive on to is passed; with no room to turn it drives on a
little first; otherwise it backs up straight as far as the map shows room behind, and ends the
mission safely when that does not help."""

from __future__ import annotations

import math

import numpy as np
from aroa_bt.behaviours.base import COMMAND_PORT, AroaBehaviour, Status, port, tunable
from aroa_bt.behaviours.following import forward_blocked
from aroa_bt.behaviours.path import MAP_PORT, ROUTE_IN, ROUTE_OUT, TURN_INPUTS, distance, heading_error
from aroa_bt.drivers.rover import Command, Pose, Telemetry

from aroa_bt.core.frames import advance, bearing_deg, wrap_deg
from aroa_bt.core.record import RECOVERY, WAYPOINT_INSERTED, WAYPOINT_REACHED
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.perception.footprint import corridor_nearest, room_behind, swept_clear


class Stuck(AroaBehaviour):
    """SUCCESS when the rover cannot go on where it stands: it faces the next waypoint but may not
    drive (blind, or something too close ahead), or it must turn and the footprint has no room
    to; and while a back-up under way (``recovering``) runs to its end."""

    KIND = "Condition"
    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), **ROUTE_IN,
                   "blind": port(str, "why the camera cannot be trusted now, empty when it can", required=False),
                   "telemetry": port(Telemetry, "latest telemetry (IR flags)", required=False),
                   "recovering": port(bool, "a back-up is under way", required=False)}

    def update(self) -> Status:
        p = self.ctx.params
        if self.read("recovering"):
            self.feedback_message = "backing up"
            return Status.SUCCESS
        pose, front = self.get_input("pose"), self.get_input("route").front
        if front is None or distance(pose, front) <= p.waypoint_radius:
            return Status.FAILURE
        m = self.get_input("local_map")
        err = heading_error(pose, front)
        if abs(err) <= p.heading_tolerance:
            why = forward_blocked(p, m, pose, self.read("blind"), front, self.read("telemetry"))
        elif not swept_clear(m, pose.x, pose.y, pose.heading, pose.heading + err, p.plan_margin):
            why = f"no room to turn to {wrap_deg(pose.heading + err):.1f} deg"
        else:
            why = ""
        self.feedback_message = why
        return Status.SUCCESS if why else Status.FAILURE


class PassCorner(AroaBehaviour):
    """Recovery, before backing up: when the next waypoint is a detour's corner (inserted, not the
    route's own) within ``corner_reach`` and the rover may not drive on to it (something too close
    ahead, or the IR rangers' stop) or has no room to turn to it, takes it off the route (reported)
    and SUCCEEDS: a corner is only a way point round an obstacle, and the next leg starts from
    where the rover stands.
    FAILURE otherwise. A blind camera is no reason: unknown is not a way on."""

    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), **ROUTE_IN,
                   "blind": port(str, "why the camera cannot be trusted now, empty when it can", required=False),
                   "telemetry": port(Telemetry, "latest telemetry (IR flags)", required=False),
                   "corner_reach": tunable("a detour corner this near that cannot be driven to counts as reached, m")}
    OUTPUT_PORTS = dict(ROUTE_OUT)

    def update(self) -> Status:
        pose, route = self.get_input("pose"), self.get_input("route")
        front = route.front
        if front is None or not front.inserted or distance(pose, front) > self.tunable("corner_reach"):
            return Status.FAILURE
        blind = self.read("blind")
        if blind is None or blind:
            return Status.FAILURE
        p, m = self.ctx.params, self.get_input("local_map")
        err = heading_error(pose, front)
        if abs(err) <= p.heading_tolerance:
            why = forward_blocked(p, m, pose, blind, front, self.read("telemetry"))
        elif not swept_clear(m, pose.x, pose.y, pose.heading, pose.heading + err, p.plan_margin):
            # Beside the obstacle it leads round, with no room to turn to it: the next leg starts here.
            why = "no room to turn to it"
        else:
            why = ""
        if not why:
            return Status.FAILURE
        self._set_output("route_out", route.popped())
        self.ctx.record.event(WAYPOINT_REACHED, f"corner ({front.x:.2f}, {front.y:.2f}) passed "
                              f"{distance(pose, front):.2f} m short: {why}")
        self.feedback_message = "corner passed"
        return Status.SUCCESS


class PullAhead(AroaBehaviour):
    """No room to turn here, but straight ahead is clear: puts a waypoint a little farther along
    the heading, the nearest where the footprint can turn towards the next waypoint, before the
    route (the rover drives on out of the tight spot, then turns). FAILURE when there is none."""

    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), **ROUTE_IN}
    OUTPUT_PORTS = dict(ROUTE_OUT)

    def update(self) -> Status:
        p = self.ctx.params
        pose, route = self.get_input("pose"), self.get_input("route")
        front = route.front
        if front is None or abs(heading_error(pose, front)) <= p.heading_tolerance:
            return Status.FAILURE
        m = self.get_input("local_map")
        # Beyond the waypoint radius, or the new waypoint counts as reached where the rover stands.
        for d in np.arange(p.waypoint_radius + 0.05, p.pull_ahead_max + 1e-9, 0.05):
            x, y = advance(pose.x, pose.y, pose.heading, float(d))
            if corridor_nearest(m, pose, p.robot_width / 2.0 + p.plan_margin / 2, float(d) + p.robot_length / 2.0):
                break
            target = bearing_deg(x, y, front.x, front.y)
            if swept_clear(m, x, y, pose.heading, target, p.plan_margin):
                self._set_output("route_out", route.with_front(x, y))
                self.ctx.record.event(WAYPOINT_INSERTED, f"no room to turn: on {d:.2f} m to ({x:.2f}, {y:.2f}) first")
                return Status.SUCCESS
        self.feedback_message = "no room ahead either"
        return Status.FAILURE


class BackUp(AroaBehaviour):
    """Recovery: the rover cannot go on where it stands (too close to see, no room to turn).
    Holds STOP for ``recovery_wait`` (what blinds the camera often goes), then backs up
    ``backup_distance`` at ``backup_speed``, as Nav2's BackUp does, and SUCCEEDS. It backs up
    only as far as the map shows room behind (``room_behind``) and no keepout zone begins; with
    less than ``backup_min`` it does not move at all. After ``max_recoveries`` in a row without the rover getting
    anywhere it ends the mission safely (``abort_reason``)."""

    INPUT_PORTS = {"pose": port(Pose, "estimated pose"), "telemetry": TURN_INPUTS["telemetry"], **MAP_PORT}
    OUTPUT_PORTS = {**COMMAND_PORT, "abort_reason": port(str, "why the mission must end", required=False),
                    "recovering": port(bool, "true while backing up (it runs to its end)", required=False)}

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        self.attempts = 0
        self._progress_from: Pose | None = None

    def initialise(self) -> None:
        self.started = self.ctx.clock.now()
        self.from_pose: Pose | None = None
        pose = self.read("pose")
        if self._progress_from is not None and pose is not None and \
                math.hypot(pose.x - self._progress_from.x, pose.y - self._progress_from.y) > 0.5:
            self.attempts = 0  # it got somewhere since the last recovery
        self._progress_from = pose

    def update(self) -> Status:
        p = self.ctx.params
        pose: Pose = self.get_input("pose")
        now = self.ctx.clock.now()
        if now - self.started < p.recovery_wait:
            self.request(Command.STOP, why="recovery: waiting")
            self.feedback_message = "waiting before backing up"
            return Status.RUNNING
        if self.from_pose is None:
            if self.attempts >= p.max_recoveries:
                reason = f"cannot go on: still blocked after {self.attempts} recoveries (backing up {p.backup_distance:g} m)"
                self._set_output("abort_reason", reason)
                self.request(Command.STOP, why=reason)
                self.feedback_message = reason
                return Status.FAILURE
            self.attempts += 1
            self.from_pose = pose
            room = room_behind(self.get_input("local_map"), pose, p.backup_distance, p.plan_margin)
            if self.ctx.keepout is not None:  # nor into a keepout zone behind it
                room = min(room, self.ctx.keepout.room_behind(pose, room))
            self.distance = room if room >= p.backup_min else 0.0
            self._set_output("recovering", True)
            self.ctx.record.event(RECOVERY, f"recovery {self.attempts}: backing up {round(self.distance, 2):g} m"
                                  + ("" if room >= p.backup_distance else
                                     f" (room behind for {room:.2f} m of {p.backup_distance:g} m)"))
        moved = math.hypot(pose.x - self.from_pose.x, pose.y - self.from_pose.y)
        if moved >= self.distance or now - self.started > p.recovery_wait + 3 * p.backup_distance / p.backup_speed:
            self.request(Command.STOP, why="backed up")
            self._set_output("recovering", False)
            self.feedback_message = f"backed up {moved:.2f} m"
            return Status.SUCCESS
        self.request(Command.BACKWARD, p.backup_speed, why="recovery: backing up")
        self.feedback_message = f"backing up: {moved:.2f} of {self.distance:.2f} m"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and getattr(self, "from_pose", None) is not None:
            self._set_output("recovering", False)  # interrupted (by the guard, say): over


class RoomToTurn(AroaBehaviour):
    """SUCCESS when the footprint turning in place from the heading to the goal's bearing meets
    nothing the map knows of."""

    KIND = "Condition"
    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), "goal": port(Waypoint, "current waypoint")}

    def update(self) -> Status:
        p = self.ctx.params
        pose, goal = self.get_input("pose"), self.get_input("goal")
        target = pose.heading + heading_error(pose, goal)
        if swept_clear(self.get_input("local_map"), pose.x, pose.y, pose.heading, target, p.plan_margin):
            self.feedback_message = "room to turn"
            return Status.SUCCESS
        self.feedback_message = f"no room to turn to {wrap_deg(target):.1f} deg"
        return Status.FAILURE
