"""Path following (SPEC 4): next waypoint, reached, heading aligned, turn, drive, pop, complete."""

from __future__ import annotations

import math

from aroa_bt.behaviours.base import COMMAND_PORT, AroaBehaviour, Status, port, tunable
from aroa_bt.drivers.link import TURNS, SentCommand
from aroa_bt.drivers.rover import Command, Pose, Telemetry

from aroa_bt.core.frames import bearing_deg, mission_to_rover, wrap_deg
from aroa_bt.core.record import WAYPOINT_REACHED
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.perception.footprint import swept_clear
from aroa_bt.perception.local_map import LocalMap

#: The snapshot a turn reads.
TURN_INPUTS = {
    "pose": port(Pose, "estimated pose"),
    "telemetry": port(Telemetry, "latest telemetry", required=False),
    "sent": port(SentCommand, "the last command sent", required=False),
    "turn_rest": tunable("a turn starts once the rover has stood still this long (the gyro learns its bias), s"),
}
ROUTE_IN = {"route": port(Route, "the remaining route")}
ROUTE_OUT = {"route_out": port(Route, "the route after this node's change")}
MAP_PORT = {"local_map": port(LocalMap, "the local obstacle map")}


def heading_error(pose: Pose, goal: Waypoint) -> float:
    """Bearing to the goal minus the heading, wrapped to (-180, 180] deg (+: the goal is to the right)."""
    return wrap_deg(bearing_deg(pose.x, pose.y, goal.x, goal.y) - pose.heading)


def distance(pose: Pose, goal: Waypoint) -> float:
    return math.hypot(goal.x - pose.x, goal.y - pose.y)


def stopped(tel: Telemetry | None, sent: SentCommand) -> bool:
    """The rover reports STOP and nothing since asked it to move: the last command sent is a STOP,
    or a turn it has taken and finished."""
    if tel is None or tel.state != Command.STOP:
        return False
    return sent.command in (None, Command.STOP, Command.STOPPED_BY_USER) or (
        sent.command in TURNS and sent.taken_by(tel))


class Turn:
    """One in-place turn to an absolute heading, shared by the path following and the avoidance.

    It asks for STOP until the rover is still and has stood for ``turn_rest`` (every action ends
    in STOP, and the firmware learns the gyro's bias only at rest: a mission that never stands
    still never follows the bias's drift), then for the turn. The turn is done when the rover has
    taken the command, reports STOP again and its heading is at the target: a rover that says it
    is done while its heading has not followed has lost its pose (the thesis's failure after a
    turn), and that fails the turn with ``failure`` set, as a timeout does.

    The rover turns the short way to the heading it is sent. A turn the long way goes by ``via``,
    a heading on that way: first there, then to the target.
    """

    def __init__(self, target: float, right: bool, started: float, via: float | None = None) -> None:
        self.target = wrap_deg(target)
        self.command = Command.TURN_RIGHT if right else Command.TURN_LEFT
        self.started = started
        self.turning = False
        self.failure = ""
        #: The headings still to be turned to, the target last.
        self.aims = ([wrap_deg(via)] if via is not None else []) + [self.target]
        #: Stamp of the telemetry that reported the turn done.
        self.done_at: float | None = None
        #: Why the turn was stopped part way (the map shows no room to go on), "" if it was not:
        #: a FAILURE with ``blocked`` set ends the turn, not the mission.
        self.blocked = ""
        self._still_since: float | None = None

    def step(self, node: AroaBehaviour, local_map: LocalMap | None = None) -> Status:
        """SUCCESS when done, FAILURE (with ``failure``) on a lost pose or a timeout, or (with
        ``blocked``) when ``local_map``, given, shows no room to turn on; RUNNING meanwhile (the
        command for this tick requested on ``node``)."""
        p, now = node.ctx.params, node.ctx.clock.now()
        tel: Telemetry | None = node.read("telemetry")
        sent: SentCommand = node.read("sent") or SentCommand()
        if now - self.started > p.turn_timeout:
            self.failure = f"turn to {self.target:.1f} deg not done in {p.turn_timeout:g} s"
            return Status.FAILURE
        if not self.turning:
            if not stopped(tel, sent):
                self._still_since = None
                node.request(Command.STOP, why=f"stop before turning to {self.target:.1f} deg")
                return Status.RUNNING
            if self._still_since is None:
                self._still_since = now
            if now - self._still_since < node.tunable("turn_rest"):
                node.request(Command.STOP, why=f"still before turning to {self.target:.1f} deg")
                return Status.RUNNING
            self.turning = True
        aim = self.aims[0]
        mine = sent.command == self.command and sent.parameter == aim
        if mine and sent.taken_by(tel) and tel.state == Command.STOP:
            # The rover turned to the target it was sent, in its odometry's frame.
            off = abs(wrap_deg(tel.pose.heading - sent.rover_parameter))
            if off > p.heading_tolerance:
                self.failure = (f"pose not updated after a turn: the rover reports the turn to {aim:.1f} deg "
                                f"done at {tel.pose.heading:.1f} deg")
                return Status.FAILURE
            if len(self.aims) == 1:
                self.done_at = tel.stamp
                return Status.SUCCESS
            self.aims.pop(0)
            aim = self.aims[0]
        if local_map is not None and not self._room(local_map, node.get_input("pose"), p.plan_margin):
            # Checked at every tick of the turn, not only before it: what the map learns while
            # the rover turns (a pole the IR rangers or the sweeping view find) stops it, where it
            # used to push on against the pole until the timeout.
            self.blocked = f"no room to turn on to {self.target:.1f} deg"
            node.request(Command.STOP, why=self.blocked)
            return Status.FAILURE
        node.request(self.command, aim, why=f"turn to {self.target:.1f} deg" + (
            f" by {aim:.1f} deg" if aim != self.target else ""))
        return Status.RUNNING

    def _room(self, m: LocalMap, pose: Pose, margin: float) -> bool:
        """The footprint turning on from the pose through the headings still to go meets
        nothing the map holds (in view or not)."""
        heading = pose.heading
        for aim in self.aims:
            if not swept_clear(m, pose.x, pose.y, heading, aim, margin):
                return False
            heading = aim
        return True


class MissionComplete(AroaBehaviour):
    """SUCCESS when no waypoint is left."""

    KIND = "Condition"
    INPUT_PORTS = dict(ROUTE_IN)

    def update(self) -> Status:
        n = len(self.get_input("route"))
        self.feedback_message = f"{n} waypoint{'' if n == 1 else 's'} left"
        return Status.SUCCESS if n == 0 else Status.FAILURE


class NextWaypoint(AroaBehaviour):
    """Writes the front of the route to ``goal``; FAILURE when the route is empty."""

    INPUT_PORTS = dict(ROUTE_IN)
    OUTPUT_PORTS = {"goal": port(Waypoint, "the waypoint being driven to")}

    def update(self) -> Status:
        front = self.get_input("route").front
        if front is None:
            self.feedback_message = "no waypoint left"
            return Status.FAILURE
        self._set_output("goal", front)
        self.feedback_message = f"({front.x:.2f}, {front.y:.2f})" + (" inserted" if front.inserted else "")
        return Status.SUCCESS


ABREAST = port(bool, "within the radius, a route's own waypoint counts as reached only once it is no longer ahead "
                     "(abreast or behind): the rover drives the last centimetres to it rather than stopping the "
                     "radius short (a detour's corner, beside an obstacle, is reached within the radius)",
               required=False, default=False)


def to_abreast(node: AroaBehaviour, goal: Waypoint) -> bool:
    """Whether ``node`` (``abreast`` wired true) drives on to pass ``goal``: a route's own waypoint,
    not an inserted corner, whose obstacle may stop the rover short of it (the IR rangers' stop)."""
    return bool(node.get_input("abreast", default=False)) and not goal.inserted


class WaypointReached(AroaBehaviour):
    """SUCCESS within the waypoint radius of the goal; with ``abreast``, once the goal is also no
    longer ahead. Driving straight at the goal, that is where the rover passes it: the radius
    alone stops it the radius short (0.04 m, what the localisation's error then adds to)."""

    KIND = "Condition"
    INPUT_PORTS = {"pose": port(Pose, "estimated pose"), "goal": port(Waypoint, "current waypoint"),
                   "waypoint_radius": tunable("a waypoint is reached within this distance, m"), "abreast": ABREAST}

    def update(self) -> Status:
        pose, goal = self.get_input("pose"), self.get_input("goal")
        d = distance(pose, goal)
        self.feedback_message = f"{d:.2f} m to go"
        if d > self.tunable("waypoint_radius"):
            return Status.FAILURE
        if to_abreast(self, goal):
            ahead, _ = mission_to_rover(goal.x, goal.y, pose.x, pose.y, pose.heading)
            if ahead > 0.0:
                self.feedback_message += f", {ahead:.3f} m ahead"
                return Status.FAILURE
        return Status.SUCCESS


class HeadingAligned(AroaBehaviour):
    """SUCCESS when the goal lies within the heading tolerance of the heading; with ``abreast``,
    also when it lies ahead within the waypoint radius: the last centimetres are driven straight
    (a centimetre off the line there is degrees off the heading, and a turn in place for it would
    not end)."""

    KIND = "Condition"
    INPUT_PORTS = {"pose": port(Pose, "estimated pose"), "goal": port(Waypoint, "current waypoint"),
                   "heading_tolerance": tunable("drive when the goal is within this of the heading, deg"),
                   "waypoint_radius": tunable("a waypoint is reached within this distance, m"), "abreast": ABREAST}

    def update(self) -> Status:
        pose, goal = self.get_input("pose"), self.get_input("goal")
        err = heading_error(pose, goal)
        self.feedback_message = f"heading error {err:+.1f} deg"
        if abs(err) <= self.tunable("heading_tolerance"):
            return Status.SUCCESS
        if (to_abreast(self, goal) and abs(err) < 90.0
                and distance(pose, goal) <= self.tunable("waypoint_radius")):
            self.feedback_message += ", within the radius: straight on"
            return Status.SUCCESS
        return Status.FAILURE


class TurnToBearing(AroaBehaviour):
    """Turns in place towards the goal: right for a positive (wrapped) error or a goal straight
    behind, left otherwise. RUNNING until the rover reports the turn done. A timeout, or a turn
    the rover calls done while its pose did not follow, fails it and the mission (``abort_reason``).

    With ``winding`` and ``local_map`` wired, a turn of at least ``unwind_turn`` goes the way that
    brings the net rotation back towards zero, when the map shows room for it: a gyro's scale
    error is a fraction of the net rotation, so back-and-forth turns then cancel it rather than
    add it up.
    """

    INPUT_PORTS = {**TURN_INPUTS, "goal": port(Waypoint, "current waypoint"),
                   "winding": port(float, "net rotation since the start, deg, + clockwise", required=False),
                   "local_map": port(LocalMap, "the local obstacle map (room for the long way)", required=False),
                   "unwind_turn": tunable("a turn of at least this may go the long way to unwind, deg")}
    OUTPUT_PORTS = {**COMMAND_PORT, "abort_reason": port(str, "why the mission must end", required=False)}

    def initialise(self) -> None:
        pose, goal = self.get_input("pose"), self.get_input("goal")
        err = heading_error(pose, goal)
        via = self._long_way_via(pose, err)
        if via is None:
            self.turn = Turn(pose.heading + err, err > 0, self.ctx.clock.now())
        else:
            self.turn = Turn(pose.heading + err, err < 0, self.ctx.clock.now(), via=via)
        self.feedback_message = f"{self.turn.command.name} to {self.turn.target:.1f} deg"

    def _long_way_via(self, pose: Pose, err: float) -> float | None:
        """The heading halfway round the long way (the turn goes by it) when that way unwinds and
        has room, else None. The long way turns against ``err``."""
        winding, m = self.read("winding"), self.read("local_map")
        if winding is None or m is None or abs(err) < self.tunable("unwind_turn"):
            return None
        long_way = err - math.copysign(360.0, err)
        if abs(winding + long_way) >= abs(winding + err):
            return None
        p = self.ctx.params
        via = pose.heading + long_way / 2.0
        room = (swept_clear(m, pose.x, pose.y, pose.heading, via, p.plan_margin)
                and swept_clear(m, pose.x, pose.y, via, pose.heading + err, p.plan_margin))
        return via if room else None

    def update(self) -> Status:
        status = self.turn.step(self, self.read("local_map"))
        if status == Status.FAILURE:
            if not self.turn.blocked:  # no room to go on: the recovery's to sort out, not an end
                self._set_output("abort_reason", self.turn.failure)
            self.feedback_message = self.turn.blocked or self.turn.failure
        return status


class DriveForward(AroaBehaviour):
    """Asks for FORWARD at ``speed`` for as long as it is ticked (RUNNING); the link resends it."""

    INPUT_PORTS = {"speed": port(float, "forward speed, m/s (default: forward_speed)", required=False)}
    OUTPUT_PORTS = dict(COMMAND_PORT)

    def update(self) -> Status:
        speed = float(self.get_input("speed", default=self.ctx.params.forward_speed))
        self.request(Command.FORWARD, speed, why="forward")
        self.feedback_message = f"forward {speed:.2f} m/s"
        return Status.RUNNING


class StopRover(AroaBehaviour):
    """Asks for STOP; SUCCESS."""

    OUTPUT_PORTS = dict(COMMAND_PORT)

    def update(self) -> Status:
        self.request(Command.STOP, why=self.name)
        return Status.SUCCESS


class PopWaypoint(AroaBehaviour):
    """Takes the reached waypoint off the route."""

    INPUT_PORTS = dict(ROUTE_IN)
    OUTPUT_PORTS = dict(ROUTE_OUT)

    def update(self) -> Status:
        route: Route = self.get_input("route")
        if len(route) == 0:
            return Status.FAILURE
        wp = route.front
        self._set_output("route_out", route.popped())
        self.ctx.record.event(WAYPOINT_REACHED, f"waypoint ({wp.x:.2f}, {wp.y:.2f}) reached")
        return Status.SUCCESS
