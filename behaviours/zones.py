"""The mission's zones in the tree: out of a keepout zone the rover is in by its shortest way,
never driving into one, and held to a slow zone's speed (``aroa_bt.core.zones``,
``aroa_bt.perception.keepout``). The planner keeps out of them through its keepout mask."""

from __future__ import annotations

import math
from dataclasses import replace

from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.behaviours.path import ROUTE_IN, ROUTE_OUT
from aroa_bt.drivers.rover import Pose

from aroa_bt.core.frames import advance
from aroa_bt.core.route import Route
from aroa_bt.core.zones import SLOW

#: The kind of the events of the zones.
ZONE = "zone"
#: The name of the waypoint that leads out of a keepout zone.
WAY_OUT = "keepout_exit"


class LeaveKeepout(AroaBehaviour):
    """With the rover in a keepout zone (or nearer it than a plan may go), puts the end of its
    shortest way out before the route, once, and SUCCEEDS; FAILURE otherwise (nothing to do)."""

    INPUT_PORTS = {"pose": port(Pose, "estimated pose"), **ROUTE_IN}
    OUTPUT_PORTS = dict(ROUTE_OUT)

    def update(self) -> Status:
        keepout = self.ctx.keepout
        if keepout is None:
            return Status.FAILURE
        pose: Pose = self.get_input("pose")
        route: Route = self.get_input("route")
        zone = keepout.inside(pose.x, pose.y)
        if zone is None or (route.front is not None and route.front.name == WAY_OUT):
            self.feedback_message = "clear of the keepout zones" if zone is None else f"leaving {zone.label}"
            return Status.FAILURE
        x, y = keepout.way_out(zone, pose.x, pose.y)
        out = route.with_front(x, y)
        self._set_output("route_out", replace(out, points=(replace(out.points[0], name=WAY_OUT),) + out.points[1:]))
        self.ctx.record.event(ZONE, f"in keepout {zone.label}: out by ({x:.2f}, {y:.2f}), "
                              f"{math.hypot(x - pose.x, y - pose.y):.2f} m")
        self.feedback_message = f"out of {zone.label} by ({x:.2f}, {y:.2f})"
        return Status.SUCCESS


class KeepoutClear(AroaBehaviour):
    """SUCCESS unless the footprint driving on ``ahead`` m (the stop distance, or less as far as
    the waypoint) would enter a keepout zone that counts (not the one being left)."""

    KIND = "Condition"
    #: A mission's keepout zones need a tree with this node.
    DOES = "keepout"
    INPUT_PORTS = {"pose": port(Pose, "estimated pose"), **ROUTE_IN}

    def update(self) -> Status:
        keepout = self.ctx.keepout
        if keepout is None:
            return Status.SUCCESS
        pose: Pose = self.get_input("pose")
        front = self.get_input("route").front
        ahead = self.ctx.params.stop_distance
        if front is not None:
            ahead = min(ahead, math.hypot(front.x - pose.x, front.y - pose.y))
        zone = keepout.ahead(pose, ahead)
        self.feedback_message = f"{zone.label} ahead" if zone is not None else "no keepout ahead"
        return Status.FAILURE if zone is not None else Status.SUCCESS


class SlowZoneLimit(AroaBehaviour):
    """The forward speed held to the slowest slow zone the rover is in or its front comes within
    ``slow_zone_lookahead`` of (so it has slowed before it enters)."""

    #: A mission's slow zones need a tree with this node.
    DOES = "slow"

    INPUT_PORTS = {"pose": port(Pose, "estimated pose"),
                   "speed": port(float, "forward speed asked for, m/s", required=False)}
    OUTPUT_PORTS = {"speed_out": port(float, "forward speed within the zone's limit, m/s")}

    def update(self) -> Status:
        p = self.ctx.params
        pose: Pose = self.get_input("pose")
        speed = float(self.get_input("speed", default=p.forward_speed))
        fx, fy = advance(pose.x, pose.y, pose.heading, p.robot_length / 2.0)
        reach = p.slow_zone_lookahead + p.robot_width / 2.0
        limits = [z for z in self.ctx.zones if z.type == SLOW and (
            z.contains(pose.x, pose.y) or z.reaches(fx, fy, reach))]
        if limits:
            zone = min(limits, key=lambda z: z.speed)
            if zone.speed < speed:
                speed = zone.speed
            self.feedback_message = f"{speed:.2f} m/s in {zone.label}"
        else:
            self.feedback_message = f"{speed:.2f} m/s"
        self._set_output("speed_out", speed)
        return Status.SUCCESS
