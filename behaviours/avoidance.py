"""Obstacle avoidance as the thesis built it (SPEC 6, 7): stop, confirm static, choose the side,
scan-turn in steps, insert a waypoint. ``trees/thesis.xml`` runs these nodes.

Detection is on while the rover drives forward or is about to (stopped, facing the next
waypoint), with the detection depth set to the distance to that waypoint (an obstacle beyond the
waypoint is not in the way); it is off while the rover turns in place.
"""

from __future__ import annotations

from aroa_bt.behaviours.base import COMMAND_PORT, AroaBehaviour, Status, port, tunable
from aroa_bt.behaviours.path import ROUTE_IN, ROUTE_OUT, TURN_INPUTS, Turn, distance, heading_error
from aroa_bt.drivers.link import SentCommand
from aroa_bt.drivers.rover import Command, Pose, Telemetry

from aroa_bt.core.frames import rover_to_mission
from aroa_bt.core.record import DYNAMIC, OBSTACLE_STOP, SIDE_CHOSEN, STATIC, WAYPOINT_INSERTED
from aroa_bt.perception.scan import Assessment, ObstacleScan, Side

_ROUTE = {
    "scan": port(ObstacleScan, "latest obstacle scan"),
    "pose": port(Pose, "estimated pose"),
    **ROUTE_IN,
}


class _RouteAware(AroaBehaviour):
    INPUT_PORTS = _ROUTE

    def assess_route(self, scan: ObstacleScan | None = None) -> Assessment | None:
        """The scan judged up to the next waypoint; None without a scan or a waypoint."""
        scan = scan or self.read("scan")
        front = self.get_input("route").front
        if scan is None or front is None:
            return None
        p = self.ctx.params
        return scan.assess(distance(self.get_input("pose"), front), p.near_threshold, p.side_split_offset)


def detecting(node: AroaBehaviour) -> bool:
    """Detection is on: the rover was sent FORWARD, or it is still, not turning, and faces the
    next waypoint (the path following is about to drive: look first)."""
    sent: SentCommand = node.read("sent") or SentCommand()
    if sent.command == Command.FORWARD:
        return True
    if sent.command in (Command.TURN_LEFT, Command.TURN_RIGHT):
        tel: Telemetry | None = node.read("telemetry")
        if not sent.taken_by(tel) or tel.state != Command.STOP:
            return False  # still turning
    front = node.get_input("route").front
    return front is not None and abs(heading_error(node.get_input("pose"), front)) <= node.ctx.params.heading_tolerance


class ObstacleAhead(_RouteAware):
    """SUCCESS when detection is on and the newest scan shows an obstacle nearer than the next
    waypoint; writes its distance and lateral offset."""

    KIND = "Condition"
    INPUT_PORTS = {**_ROUTE, "sent": TURN_INPUTS["sent"], "telemetry": TURN_INPUTS["telemetry"]}
    OUTPUT_PORTS = {"obstacle_distance": port(float, "forward distance of the nearest obstacle, m"),
                    "obstacle_offset": port(float, "its lateral offset, m, + right", required=False)}

    def update(self) -> Status:
        if not detecting(self):
            self.feedback_message = "detection off (turning)"
            return Status.FAILURE
        a = self.assess_route()
        if a is None or not a.obstacle:
            self.feedback_message = "clear"
            return Status.FAILURE
        self._set_output("obstacle_distance", a.nearest_m)
        self._set_output("obstacle_offset", a.nearest_offset_m)
        self.feedback_message = f"obstacle at {a.nearest_m:.2f} m"
        return Status.SUCCESS


class StopForObstacle(AroaBehaviour):
    """Asks for STOP and records the obstacle it stopped for; SUCCESS."""

    INPUT_PORTS = {"obstacle_distance": port(float, "forward distance of the obstacle, m"),
                   "obstacle_offset": port(float, "its lateral offset, m, + right", required=False)}
    OUTPUT_PORTS = dict(COMMAND_PORT)

    def update(self) -> Status:
        d = self.get_input("obstacle_distance")
        off = self.read("obstacle_offset")
        side = "" if off is None else f" ({abs(off):.2f} m {'right' if off > self.ctx.params.side_split_offset else 'left'})"
        self.request(Command.STOP, why="obstacle")
        self.ctx.record.event(OBSTACLE_STOP, f"obstacle at {d:.2f} m{side}")
        return Status.SUCCESS


class ConfirmStatic(_RouteAware):
    """Watches the frames for the confirm wait with the rover stopped. SUCCESS if the obstacle is
    still there in a frame taken after the wait (static; its distance becomes the scan's
    detection depth), FAILURE if it has left the region (dynamic: someone crossed; the route
    resumes)."""

    INPUT_PORTS = {**_ROUTE, "confirm_wait": tunable("watch this long before calling it static, s")}
    OUTPUT_PORTS = {**COMMAND_PORT,
                    "confirmed_distance": port(float, "distance at which the obstacle was confirmed, m")}

    def initialise(self) -> None:
        self.until = self.ctx.clock.now() + self.tunable("confirm_wait")

    def update(self) -> Status:
        scan: ObstacleScan | None = self.read("scan")
        if self.ctx.clock.now() < self.until or scan is None or scan.stamp < self.until:
            self.request(Command.STOP, why="watching the obstacle")
            self.feedback_message = "watching"
            return Status.RUNNING
        a = self.assess_route(scan)
        if a is None or not a.obstacle:
            self.ctx.record.event(DYNAMIC, "obstacle gone: dynamic, resuming the route")
            self.feedback_message = "gone: dynamic"
            return Status.FAILURE
        self._set_output("confirmed_distance", a.nearest_m)
        self.ctx.record.event(STATIC, f"static obstacle at {a.nearest_m:.2f} m")
        self.feedback_message = f"static at {a.nearest_m:.2f} m"
        return Status.SUCCESS


class ChooseSide(_RouteAware):
    """Writes the side to turn (SPEC 7.1): away from a near obstacle, else away from the heavier side."""

    OUTPUT_PORTS = {"turn_side": port(str, "LEFT or RIGHT")}

    def update(self) -> Status:
        a = self.assess_route()
        if a is None or a.turn is None:
            return Status.FAILURE
        self._set_output("turn_side", a.turn.value)
        why = "near" if a.nearest_m <= self.ctx.params.near_threshold else (
            f"weights L {a.weight_left:.1f} / R {a.weight_right:.1f}")
        self.ctx.record.event(SIDE_CHOSEN, f"static: avoiding {a.turn.value.lower()} ({why})")
        self.feedback_message = a.turn.value
        return Status.SUCCESS


class ScanTurn(AroaBehaviour):
    """Turns in scan steps to the chosen side, looking after each step with the detection depth
    limited to the confirmed distance, until the way is clear (SUCCESS). Past the scan bound the
    mission cannot go on safely: it writes ``abort_reason`` and fails."""

    INPUT_PORTS = {
        **TURN_INPUTS,
        "scan": port(ObstacleScan, "latest obstacle scan"),
        "turn_side": port(str, "LEFT or RIGHT"),
        "confirmed_distance": port(float, "scan detection depth, m"),
        "scan_step": tunable("one step of the scan turn, deg"),
        "scan_max_total": tunable("the scan gives up past this total angle, deg"),
    }
    OUTPUT_PORTS = {**COMMAND_PORT, "abort_reason": port(str, "why the mission must end", required=False)}

    def initialise(self) -> None:
        self.total = 0.0
        self.turn: Turn | None = None
        self.turn_done_at = 0.0
        self._step()

    def _step(self) -> None:
        step = self.tunable("scan_step")
        right = Side(self.get_input("turn_side")) == Side.RIGHT
        heading = self.get_input("pose").heading
        self.total += step
        self.turn = Turn(heading + (step if right else -step), right, self.ctx.clock.now())

    def update(self) -> Status:
        p = self.ctx.params
        if self.turn is not None:
            status = self.turn.step(self)
            if status == Status.FAILURE:
                return self._abort(f"scan {self.turn.failure}")
            if status == Status.RUNNING:
                self.feedback_message = f"turning, {self.total:g} deg so far"
                return Status.RUNNING
            self.turn, self.turn_done_at = None, self.turn.done_at
        self.request(Command.STOP, why="looking after a scan step")
        scan: ObstacleScan | None = self.read("scan")
        if scan is None or scan.stamp <= self.turn_done_at:
            self.feedback_message = "waiting for a frame taken after the turn"
            return Status.RUNNING
        depth = self.get_input("confirmed_distance")
        a = scan.assess(depth, p.near_threshold, p.side_split_offset)
        if not a.obstacle:
            self.feedback_message = f"clear after {self.total:g} deg"
            return Status.SUCCESS
        if self.total + self.tunable("scan_step") > self.tunable("scan_max_total") + 1e-9:
            return self._abort(f"no free direction within {self.tunable('scan_max_total'):g} deg")
        self._step()
        return self.update()

    def _abort(self, reason: str) -> Status:
        self.request(Command.STOP, why=reason)
        self.turn = None
        self._set_output("abort_reason", reason)
        self.feedback_message = reason
        return Status.FAILURE


class InsertWaypoint(AroaBehaviour):
    """Puts a waypoint before the route: from the pose, the insert factor times the confirmed
    distance along the heading. The distance is measured from the rover's reference point, so the
    camera's lever arms are already in it."""

    INPUT_PORTS = {
        "pose": port(Pose, "estimated pose"),
        "confirmed_distance": port(float, "distance at which the obstacle was confirmed, m"),
        "insert_distance_factor": tunable("new waypoint at this many times the confirmed distance"),
        **ROUTE_IN,
    }
    OUTPUT_PORTS = dict(ROUTE_OUT)

    def update(self) -> Status:
        pose = self.get_input("pose")
        d = self.tunable("insert_distance_factor") * self.get_input("confirmed_distance")
        x, y = rover_to_mission(pose.x, pose.y, pose.heading, 0.0, d)
        self._set_output("route_out", self.get_input("route").with_front(x, y))
        self.ctx.record.event(WAYPOINT_INSERTED, f"new waypoint ({x:.2f}, {y:.2f})")
        return Status.SUCCESS


class WaitUntilClear(_RouteAware):
    """The stop-only baseline: RUNNING (rover stopped) while an obstacle is nearer than the next waypoint."""

    OUTPUT_PORTS = dict(COMMAND_PORT)

    def update(self) -> Status:
        a = self.assess_route()
        if a is not None and a.obstacle:
            self.request(Command.STOP, why="waiting for the obstacle to go")
            self.feedback_message = f"waiting: obstacle at {a.nearest_m:.2f} m"
            return Status.RUNNING
        if a is None:
            self.request(Command.STOP, why="waiting for a frame")
            self.feedback_message = "waiting for a frame"
            return Status.RUNNING
        return Status.SUCCESS
