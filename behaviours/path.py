"""Path following (SPEC 4): next waypoint, reached, heading aligned, turn, drive, pop, complete."""

from __future__ import annotations

import math

from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.context import Context
from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.frames import bearing_deg, wrap_deg
from aroa_bt.record import WAYPOINT_REACHED
from aroa_bt.waypoints import Waypoint, WaypointQueue


def heading_error(pose: Pose, goal: Waypoint) -> float:
    """Bearing to the goal minus the heading, wrapped to (-180, 180] deg (+: the goal is to the right)."""
    return wrap_deg(bearing_deg(pose.x, pose.y, goal.x, goal.y) - pose.heading)


def distance(pose: Pose, goal: Waypoint) -> float:
    return math.hypot(goal.x - pose.x, goal.y - pose.y)


class Turn:
    """One in-place turn to an absolute heading, shared by the path following and the avoidance scan.

    A rover still driving is stopped first: every action ends in STOP, and the firmware samples
    the gyro's bias, which needs the rover still, before it turns. The turn is done when the
    rover has taken the command, reports STOP again and its heading is at the target: a rover
    that says it is done while its heading has not followed has lost its pose (the thesis's
    failure after a turn), and that fails the turn with ``failure`` set, as a timeout does.
    """

    def __init__(self, ctx: Context, target: float, right: bool) -> None:
        self.ctx = ctx
        self.target = wrap_deg(target)
        self.command = Command.TURN_RIGHT if right else Command.TURN_LEFT
        self.started = ctx.clock.now()
        self.failure = ""
        #: Stamp of the telemetry that reported the turn done.
        self.done_at: float | None = None
        tel = ctx.rover.telemetry()
        moving = ctx.rover.last_command == Command.FORWARD or (tel is not None and tel.state == Command.FORWARD)
        self.stop_seq = ctx.rover.stop() if moving else None
        self.seq = None if moving else ctx.rover.send(self.command, self.target)

    @property
    def sent(self) -> bool:
        """The turn command itself has gone out (not only the STOP before it)."""
        return self.seq is not None

    def poll(self) -> Status:
        """SUCCESS when done, FAILURE (with ``failure``) on a lost pose or a timeout, RUNNING meanwhile."""
        ctx, p = self.ctx, self.ctx.params
        tel = ctx.rover.telemetry()
        now = ctx.clock.now()
        if self.seq is None:
            if tel is not None and tel.command_seq >= self.stop_seq and tel.state == Command.STOP:
                self.seq = ctx.rover.send(self.command, self.target)
        elif tel is not None and tel.command_seq >= self.seq and tel.state == Command.STOP:
            off = abs(wrap_deg(tel.pose.heading - self.target))
            if off > p.heading_tolerance:
                ctx.rover.stop()
                self.failure = (f"pose not updated after a turn: the rover reports the turn to {self.target:.1f} deg "
                                f"done at {tel.pose.heading:.1f} deg")
                return Status.FAILURE
            self.done_at = tel.stamp
            return Status.SUCCESS
        if now - self.started > p.turn_timeout:
            ctx.rover.stop()
            self.failure = f"turn to {self.target:.1f} deg not done in {p.turn_timeout:g} s"
            return Status.FAILURE
        if now - ctx.rover.last_sent_at >= p.resend_period and (tel is None or tel.command_seq < ctx.rover.last_seq):
            # Not taken yet (lost, or the rover was busy): ask again.
            if self.seq is None:
                self.stop_seq = ctx.rover.stop()
            else:
                self.seq = ctx.rover.send(self.command, self.target)
        return Status.RUNNING

    def cancel(self) -> None:
        """Interrupted before it was done: the rover must not keep turning."""
        if self.done_at is None and not self.failure:
            self.ctx.rover.stop()


class MissionComplete(AroaBehaviour):
    """SUCCESS when no waypoint is left."""

    KIND = "Condition"
    INPUT_PORTS = {"waypoints": port(WaypointQueue, "the remaining route")}

    def update(self) -> Status:
        queue: WaypointQueue = self.get_input("waypoints")
        self.feedback_message = f"{len(queue)} waypoints left"
        return Status.SUCCESS if len(queue) == 0 else Status.FAILURE


class NextWaypoint(AroaBehaviour):
    """Writes the front of the route to ``goal``; FAILURE when the route is empty."""

    INPUT_PORTS = {"waypoints": port(WaypointQueue, "the remaining route")}
    OUTPUT_PORTS = {"goal": port(Waypoint, "the waypoint being driven to")}

    def update(self) -> Status:
        front = self.get_input("waypoints").front
        if front is None:
            self.feedback_message = "no waypoint left"
            return Status.FAILURE
        self._set_output("goal", front)
        self.feedback_message = f"({front.x:.2f}, {front.y:.2f})" + (" inserted" if front.inserted else "")
        return Status.SUCCESS


class WaypointReached(AroaBehaviour):
    """SUCCESS within the waypoint radius of the goal."""

    KIND = "Condition"
    INPUT_PORTS = {"pose": port(Pose, "estimated pose"), "goal": port(Waypoint, "current waypoint")}

    def update(self) -> Status:
        d = distance(self.get_input("pose"), self.get_input("goal"))
        self.feedback_message = f"{d:.2f} m to go"
        return Status.SUCCESS if d <= self.ctx.params.waypoint_radius else Status.FAILURE


class HeadingAligned(AroaBehaviour):
    """SUCCESS when the goal lies within the heading tolerance of the heading."""

    KIND = "Condition"
    INPUT_PORTS = {"pose": port(Pose, "estimated pose"), "goal": port(Waypoint, "current waypoint")}

    def update(self) -> Status:
        err = heading_error(self.get_input("pose"), self.get_input("goal"))
        self.feedback_message = f"heading error {err:+.1f} deg"
        return Status.SUCCESS if abs(err) <= self.ctx.params.heading_tolerance else Status.FAILURE


class TurnToBearing(AroaBehaviour):
    """Turns in place towards the goal: right for a positive (wrapped) error or a goal straight
    behind, left otherwise. RUNNING until the rover reports the turn done. A timeout, or a turn
    the rover calls done while its pose did not follow, fails it and the mission (``abort_reason``)."""

    INPUT_PORTS = {"pose": port(Pose, "estimated pose"), "goal": port(Waypoint, "current waypoint")}
    OUTPUT_PORTS = {"abort_reason": port(str, "why the mission must end", required=False)}

    def initialise(self) -> None:
        pose, goal = self.get_input("pose"), self.get_input("goal")
        err = heading_error(pose, goal)
        self.turn = Turn(self.ctx, pose.heading + err, right=err > 0)
        self.feedback_message = f"{self.turn.command.name} to {self.turn.target:.1f} deg"

    def update(self) -> Status:
        status = self.turn.poll()
        if status == Status.FAILURE:
            self._set_output("abort_reason", self.turn.failure)
            self.feedback_message = self.turn.failure
        return status

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and hasattr(self, "turn"):
            self.turn.cancel()


class DriveForward(AroaBehaviour):
    """Drives forward, sending FORWARD again every resend period; RUNNING while ticked. When it is
    interrupted it sends STOP, so the rover never keeps moving on a stale order."""

    def initialise(self) -> None:
        self.ctx.rover.send(Command.FORWARD)

    def update(self) -> Status:
        if self.ctx.clock.now() - self.ctx.rover.last_sent_at >= self.ctx.params.resend_period:
            self.ctx.rover.send(Command.FORWARD)
        self.feedback_message = "forward"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.ctx.rover.last_command == Command.FORWARD:
            self.ctx.rover.stop()


class StopRover(AroaBehaviour):
    """Sends STOP; SUCCESS."""

    def update(self) -> Status:
        self.ctx.rover.stop()
        return Status.SUCCESS


class PopWaypoint(AroaBehaviour):
    """Takes the reached waypoint off the route."""

    INPUT_PORTS = {"waypoints": port(WaypointQueue, "the remaining route")}

    def update(self) -> Status:
        queue: WaypointQueue = self.get_input("waypoints")
        if len(queue) == 0:
            return Status.FAILURE
        wp = queue.pop()
        self.ctx.record.event(WAYPOINT_REACHED, f"waypoint ({wp.x:.2f}, {wp.y:.2f}) reached")
        return Status.SUCCESS
