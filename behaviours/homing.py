"""Going home: the track driven (a sense node), and the decision to turn for home on a low
battery or, with ``on_failure: home``, when the mission fails (``aroa_bt.core.home``)."""

from __future__ import annotations

import math

from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.behaviours.path import ROUTE_IN, ROUTE_OUT
from aroa_bt.drivers.rover import Pose

from aroa_bt.core.battery import CRITICAL, LOW, Battery
from aroa_bt.core.home import HOME, extended, way_home
from aroa_bt.core.route import Route

#: The kind of the events of turning for home.
HOMING = "homing"


class RecordTrack(AroaBehaviour):
    """Sense: the track driven, from the estimated pose (``aroa_bt.core.home.extended``). Always SUCCESS."""

    INPUT_PORTS = {"pose": port(Pose, "estimated pose", required=False)}
    OUTPUT_PORTS = {"track": port(tuple, "the track driven, loops dropped: (x, y) points, m")}

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        self.track: tuple[tuple[float, float], ...] = ()

    def update(self) -> Status:
        pose = self.read("pose")
        if pose is not None and math.isfinite(pose.x) and math.isfinite(pose.y):
            self.track = extended(self.track, pose.x, pose.y, self.ctx.params.home_track_step)
        self._set_output("track", self.track)
        self.feedback_message = f"{len(self.track)} points"
        return Status.SUCCESS


class GoHome(AroaBehaviour):
    """Turns the route for home, once: when the battery is low, when the operator asks
    (``asked``), or when the mission has been given up (``abort_reason``) and the mission says
    ``on_failure: home``. Not when the battery is critical, nor while the rover is held
    (``unsafe_reason``: the pose, the link or the camera cannot be trusted, so driving home is no
    safer than stopping). The reason given up is cleared and kept in ``homing``; the way home is
    guarded as any leg, and a mission given up on the way home ends there. Always SUCCESS:
    ``MissionNotAborted`` after it ends what it leaves aborted."""

    #: A mission's ``on_failure: home`` needs a tree with this node.
    DOES = "home"

    INPUT_PORTS = {**ROUTE_IN, "pose": port(Pose, "estimated pose", required=False),
                   "track": port(tuple, "the track driven", required=False),
                   "battery": port(Battery, "the battery's level", required=False),
                   "abort_reason": port(str, "why the mission must end", required=False),
                   "unsafe_reason": port(str, "why the rover is held stopped", required=False),
                   "asked": port(bool, "the operator asked the rover to go home", required=False)}
    OUTPUT_PORTS = {**ROUTE_OUT, "abort_reason_out": port(str, "the reason, cleared when the rover goes home",
                                                          required=False),
                    "homing": port(str, "why the rover is on its way home (empty: it is not)")}

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        self.why = ""

    def update(self) -> Status:
        self._set_output("homing", self.why)
        home = self.ctx.home
        if self.why or home is None:
            self.feedback_message = self.why or "no home"
            return Status.SUCCESS
        abort, battery = self.read("abort_reason"), self.read("battery")
        level = battery.level if battery is not None else None
        if level == CRITICAL:
            return Status.SUCCESS
        if abort and home.on_failure == HOME and not self.read("unsafe_reason"):
            why = abort
        elif level == LOW and not abort:
            why = battery.reason
        elif self.read("asked") and not abort:
            why = "the operator asked"
        else:
            return Status.SUCCESS
        pose: Pose | None = self.read("pose")
        if pose is None:
            return Status.SUCCESS
        p = self.ctx.params
        route: Route = self.get_input("route")
        way = way_home(home, self.read("track") or (), (pose.x, pose.y), p.home_retrace_tolerance, p.waypoint_radius)
        self._set_output("route_out", route.heading_home(way))
        if abort:
            self._set_output("abort_reason_out", "")
        self.why = why
        self._set_output("homing", why)
        self.ctx.record.event(HOMING, f"going home to ({home.x:.2f}, {home.y:.2f}) by {home.via}: {why}")
        self.feedback_message = why
        return Status.SUCCESS
