"""Driving on along the route on the local map: may the rover drive forward now (the camera
sees, the IR rangers do not stop it, nothing in the corridor ahead within ``stop_distance``),
and how fast (cruise where the map shows the corridor ahead seen free)."""

from __future__ import annotations

import math

from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.behaviours.path import MAP_PORT, ROUTE_IN, distance
from aroa_bt.drivers.rover import Pose, Telemetry

from aroa_bt.core.waypoints import Waypoint
from aroa_bt.perception.footprint import corridor_nearest, seen_free
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.planner import inflation_radius


def detect_half_width(p) -> float:
    """Half width of the corridor checked ahead: inside the planner's inflation (a planned leg
    never trips it), outside the footprint."""
    return p.robot_width / 2.0 + p.plan_margin / 2.0


def reach(p, pose: Pose, front: Waypoint | None) -> float:
    """How far ahead the footprint goes driving to ``front``: its front stops half a length past it."""
    return math.inf if front is None else distance(pose, front) + p.robot_length / 2.0


def forward_blocked(p, m: LocalMap, pose: Pose, blind: str | None, front: Waypoint | None,
                    tel: Telemetry | None = None) -> str:
    """Why driving forward now is unsafe ('' when it is not): the camera does not see (the guard's
    ``blind``, with its hysteresis), the IR rangers' stop (the firmware refuses FORWARD), or
    something in the corridor PathBlocked checks nearer than ``stop_distance`` (and than where the
    footprint stops at the waypoint)."""
    if tel is not None and tel.faults & {"front_obstacle", "cliff"}:
        return "the IR rangers see something just ahead: " + ", ".join(sorted(tel.faults & {"front_obstacle", "cliff"}))
    if blind is None or blind:
        return f"not driving towards what the camera cannot see ({blind or 'no verdict'})"
    length = min(p.stop_distance, reach(p, pose, front))
    # As wide as PathBlocked's corridor: what stops the rover there never lets it creep on here.
    hit = corridor_nearest(m, pose, detect_half_width(p), length)
    return f"too close: obstacle at {hit[0]:.2f} m" if hit is not None else ""


class ForwardClear(AroaBehaviour):
    """SUCCESS while driving forward is safe to ask for: the camera sees (the guard's ``blind``
    verdict is empty), the IR rangers see nothing just ahead, and the map shows nothing in the
    footprint's corridor nearer than ``stop_distance``."""

    KIND = "Condition"
    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), **ROUTE_IN,
                   "blind": port(str, "why the camera cannot be trusted now, empty when it can", required=False),
                   "telemetry": port(Telemetry, "latest telemetry (IR flags)", required=False)}

    def update(self) -> Status:
        why = forward_blocked(self.ctx.params, self.get_input("local_map"), self.get_input("pose"), self.read("blind"),
                              self.get_input("route").front, self.read("telemetry"))
        self.feedback_message = why or "clear"
        return Status.FAILURE if why else Status.SUCCESS


class SpeedLimit(AroaBehaviour):
    """Writes the forward speed: ``cruise_speed`` while the map shows the corridor ahead seen free
    (and nothing in it) for ``cruise_clear_distance`` and the waypoint is not near, else
    ``forward_speed``. Unknown ahead is not free: the thesis's speed there."""

    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), **ROUTE_IN}
    OUTPUT_PORTS = {"speed": port(float, "forward speed, m/s")}

    def update(self) -> Status:
        p = self.ctx.params
        pose, front = self.get_input("pose"), self.get_input("route").front
        speed = p.forward_speed
        if front is not None and distance(pose, front) > p.cruise_slow_down:
            m = self.get_input("local_map")
            half = inflation_radius(p) + 0.05
            if corridor_nearest(m, pose, half, p.cruise_clear_distance) is None and \
                    seen_free(m, pose, half, p.cruise_clear_distance) >= p.cruise_known_fraction:
                speed = p.cruise_speed
        self._set_output("speed", speed)
        self.feedback_message = f"{speed:.2f} m/s"
        return Status.SUCCESS
