"""Avoidance on the local obstacle map: the same card as the thesis's (detect -> confirm static
-> choose side -> scan-turn -> insert waypoint) with each step seeing and remembering more.

* detect on evidence: the map's occupied cells (each confirmed by several frames or the IR
  rangers) in the corridor the rover is about to sweep, not one frame's points;
* confirm static by tracking the obstacle over the frames of the wait;
* choose the side by planning on the inflated map: the free way nearest the goal, through gaps
  wider than the rover plus a margin, over the whole view and what the map remembers;
* turn straight to that way (checking the footprint it sweeps) and check it with a fresh frame;
* insert the plan's corners as the detour, replacing any earlier detour.

A leg found blocked on the way is planned again once what blocks it has stayed put (a person
crossing is waited for, not planned round); route waypoints that turn out to lie inside an
obstacle are skipped (or end the mission, as the ``unreachable`` parameter says).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from aroa_bt.behaviours.avoidance import detecting
from aroa_bt.behaviours.base import COMMAND_PORT, AroaBehaviour, Status, port, tunable
from aroa_bt.behaviours.following import detect_half_width, reach
from aroa_bt.behaviours.path import MAP_PORT, ROUTE_IN, ROUTE_OUT, TURN_INPUTS, Turn, distance
from aroa_bt.drivers.rover import Command, Pose

from aroa_bt.core.frames import bearing_deg, wrap_deg
from aroa_bt.core.record import DYNAMIC, SIDE_CHOSEN, STATIC, WAYPOINT_INSERTED, WAYPOINT_SKIPPED
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.perception.footprint import cell_side, clearance_grid, corridor_nearest, in_disc, near_segment, swept_clear
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.planner import Planner, inflation_radius
from aroa_bt.perception.scan import ObstacleScan


def blocked_on_the_way(p, m: LocalMap, pose: Pose, length: float) -> tuple[float, float] | None:
    """PathBlocked's test: (forward, offset) of the nearest solid cell in the corridor ``length``
    ahead of ``pose``, as wide as the rover plus half the plan's margin; None when it is clear."""
    return corridor_nearest(m, pose, detect_half_width(p), length)


class PathBlocked(AroaBehaviour):
    """SUCCESS when the rover drives forward, or is still and about to (facing the next waypoint),
    and the map shows an obstacle in the corridor it would sweep, within ``detect_range`` and
    before the waypoint. The corridor is as wide as the rover plus the plan's margin."""

    KIND = "Condition"
    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), **ROUTE_IN,
                   "sent": TURN_INPUTS["sent"], "telemetry": TURN_INPUTS["telemetry"],
                   "detect_range": tunable("obstacles this far ahead on the way stop the rover, m")}
    OUTPUT_PORTS = {"obstacle_distance": port(float, "forward distance of the nearest obstacle, m"),
                    "obstacle_offset": port(float, "its lateral offset, m, + right", required=False)}

    def update(self) -> Status:
        if not detecting(self):
            self.feedback_message = "not driving"
            return Status.FAILURE
        pose, front = self.get_input("pose"), self.get_input("route").front
        length = min(reach(self.ctx.params, pose, front), self.tunable("detect_range"))
        hit = blocked_on_the_way(self.ctx.params, self.get_input("local_map"), pose, length)
        if hit is None:
            self.feedback_message = f"clear for {length:.2f} m"
            return Status.FAILURE
        self._set_output("obstacle_distance", hit[0])
        self._set_output("obstacle_offset", hit[1])
        self.feedback_message = f"obstacle at {hit[0]:.2f} m"
        return Status.SUCCESS


class TrackStatic(AroaBehaviour):
    """Confirm static by tracking: with the rover stopped, follows the nearest obstacle in the
    corridor over the frames of the wait (as the map sees it; what the camera cannot see now is
    followed as the map remembers it). SUCCESS when it was there in at
    least ``confirm_frames`` of them and its near side stayed within ``static_tolerance`` of where
    it was first seen (static); FAILURE when it left the corridor or came nearer or went farther
    (dynamic: the route resumes)."""

    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), **ROUTE_IN,
                   "scan": port(ObstacleScan, "latest obstacle scan", required=False),
                   "confirm_wait": tunable("watch this long before calling it static, s")}
    OUTPUT_PORTS = {**COMMAND_PORT,
                    "confirmed_distance": port(float, "distance at which the obstacle was confirmed, m")}

    def initialise(self) -> None:
        self.until = self.ctx.clock.now() + self.tunable("confirm_wait")
        self.seen: list[tuple[float, float]] = []
        self.missing = 0
        self.last_seq = -1

    def update(self) -> Status:
        p = self.ctx.params
        self.request(Command.STOP, why="watching the obstacle")
        pose = self.get_input("pose")
        scan: ObstacleScan | None = self.read("scan")
        if scan is not None and scan.seq != self.last_seq:
            self.last_seq = scan.seq
            front = self.get_input("route").front
            length = min(distance(pose, front), self.ctx.params.detect_range) if front else p.detect_range
            m = self.get_input("local_map")
            hit = corridor_nearest(m, pose, detect_half_width(p), length + 0.2, seen_only=True)
            if hit is None:
                # What the camera cannot see now (too near, or the unseen depth behind a face) is
                # still on the map: it has not left the way, and it cannot be watched moving.
                hit = corridor_nearest(m, pose, detect_half_width(p), length + 0.2)
            if hit is None and self.seen and self.seen[-1][0] < camera_reach(p):
                # Last seen nearer than the camera measures: it cannot be seen leaving. Gone
                # from the map there is no proof that it went (a pole 0.37 m ahead was called
                # dynamic and driven into): it is still where it was last seen.
                hit = self.seen[-1]
            if hit is None:
                self.missing += 1
            else:
                self.seen.append(hit)
        # Its near side: a static obstacle's stays where it is while the rover stands still (which
        # point of that side is nearest may change as the map fills in).
        if self.seen and any(abs(f - self.seen[0][0]) > p.static_tolerance for f, _ in self.seen[-3:]):
            return self._dynamic("it moved")
        if self.missing >= 3:
            return self._dynamic("it left the way")
        if self.ctx.clock.now() < self.until or len(self.seen) < p.confirm_frames:
            self.feedback_message = f"watching: {len(self.seen)} frames"
            return Status.RUNNING
        d = min(f for f, _ in self.seen[-3:])
        self._set_output("confirmed_distance", d)
        self.ctx.record.event(STATIC, f"static obstacle at {d:.2f} m (tracked over {len(self.seen)} frames)")
        self.feedback_message = f"static at {d:.2f} m"
        return Status.SUCCESS

    def _dynamic(self, why: str) -> Status:
        self.ctx.record.event(DYNAMIC, f"obstacle dynamic ({why}): resuming the route")
        self.feedback_message = f"dynamic: {why}"
        return Status.FAILURE


def camera_reach(p) -> float:
    """Forward distance from the reference point (m) nearer than which the camera measures
    nothing: its minimum range from where it is mounted."""
    return p.min_range + p.camera_offset_y


class FarEnoughToSee(AroaBehaviour):
    """SUCCESS when the confirmed obstacle is far enough for the camera to see it whole (beyond
    its minimum range, with ``see_margin``): nearer, only the IR rangers' two beams know of it, and
    a detour planned from that would be planned blind (the rover backs up to see it first)."""

    KIND = "Condition"
    INPUT_PORTS = {"confirmed_distance": port(float, "distance at which the obstacle was confirmed, m")}

    def update(self) -> Status:
        p = self.ctx.params
        need = camera_reach(p) + p.see_margin
        d = self.get_input("confirmed_distance")
        self.feedback_message = f"obstacle at {d:.2f} m, the camera sees from {need:.2f} m"
        return Status.SUCCESS if d >= need else Status.FAILURE


class PlanDetour(AroaBehaviour):
    """Choose the side: plans on the inflated map from the rover to the route's next waypoint.
    Writes the detour's corners, the heading of its first leg and the side that is. FAILURE, with
    ``no_way`` naming the waypoint, when the map shows no way there."""

    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), **ROUTE_IN,
                   "detect_range": tunable("PathBlocked's reach: a first leg it would stop on at once is not chosen, m")}
    OUTPUT_PORTS = {"detour": port(tuple, "corners of the planned way, mission frame, the goal last"),
                    "free_heading": port(float, "heading of the detour's first leg, deg"),
                    "turn_side": port(str, "LEFT or RIGHT"),
                    "no_way": port(Waypoint, "a route waypoint the map shows no way to", required=False)}

    def update(self) -> Status:
        pose, route = self.get_input("pose"), self.get_input("route")
        goal = route.goal
        if goal is None:
            return Status.FAILURE
        m = self.get_input("local_map")
        planner = Planner(m, self.ctx.params, self.ctx.keepout_mask(m, pose), turns=True)
        plan = planner.plan((pose.x, pose.y), (goal.x, goal.y))
        if plan is None:
            self._set_output("no_way", goal)
            self.feedback_message = f"no way to ({goal.x:.2f}, {goal.y:.2f})"
            return Status.FAILURE
        self.reset_port("no_way")  # a way found: what was found before no longer holds
        kept = self._current_way(planner, pose, route)
        if (kept is not None and plan.length > kept[1] - self.ctx.params.plan_switch_margin
                and self._drivable(m, pose, kept[0][0])):
            # The detour being driven is still clear and the new plan is hardly shorter: keep it
            # (at the edge of a pole field the plan flipped between far left and far right as
            # the map filled in, 9 plans in 11 s). Not when the rover would stop on it again at
            # once: that is the way it just stopped on.
            plan = dataclasses.replace(plan, points=kept[0], length=kept[1])
        if self._straight_ahead(pose, plan) and not self._clear_ahead(planner, m, pose, plan.points[0]):
            # Straight ahead (the rover drives at once), clear for the planner's inflation but
            # with what it stopped for in its envelope, or in PathBlocked's corridor past the
            # leg's end, where its front stops: it would stop for it again at once, confirm it
            # and choose this way again, for ever (a pole 0.20 m beside a straight leg, 140 times
            # in 280 s; a pole 0.16 m past a detour corner, 132 times). Planned again keeping the
            # envelope's margin.
            p = self.ctx.params
            wide = Planner(m, p.with_overrides(plan_margin=max(p.plan_margin, p.envelope_margin)),
                           self.ctx.keepout_mask(m, pose), turns=True)
            plan = wide.plan((pose.x, pose.y), (goal.x, goal.y))
            if plan is None or not self._clear_ahead(planner, m, pose, plan.points[0]):
                self._set_output("no_way", goal)
                self.feedback_message = f"no way to ({goal.x:.2f}, {goal.y:.2f}) clear of the envelope"
                return Status.FAILURE
        first = plan.points[0]
        heading = bearing_deg(pose.x, pose.y, *first)
        turn = wrap_deg(heading - pose.heading)
        side = "RIGHT" if turn >= 0 else "LEFT"
        self._set_output("detour", plan.points)
        self._set_output("free_heading", heading)
        self._set_output("turn_side", side)
        self.ctx.record.event(SIDE_CHOSEN, f"static: avoiding {side.lower()} along a {plan.length:.2f} m way "
                              f"({len(plan.points)} legs)")
        self.feedback_message = f"{side} to {heading:.1f} deg"
        return Status.SUCCESS

    def _straight_ahead(self, pose: Pose, plan) -> bool:
        """The plan's first leg lies ahead, within the heading tolerance: no turn first, so
        PathBlocked looks along it at once."""
        return abs(wrap_deg(bearing_deg(pose.x, pose.y, *plan.points[0]) - pose.heading)) <= self.ctx.params.heading_tolerance

    def _clear_ahead(self, planner: Planner, m: LocalMap, pose: Pose, first: tuple[float, float]) -> bool:
        """The first leg, to ``first``, keeps every solid cell outside the rover's obstacle
        envelope (its half width and ``envelope_margin``, beyond the cells beside where it
        stands), and PathBlocked lets the rover drive it."""
        return (planner.segment_clear((pose.x, pose.y), first, self.ctx.params.envelope_half_width, beside_start=False)
                and self._drivable(m, pose, first))

    def _drivable(self, m: LocalMap, pose: Pose, first: tuple[float, float]) -> bool:
        """Facing ``first``, PathBlocked would not stop the rover at once: its corridor along the
        leg, out to where the front stops past the leg's end, is clear."""
        p = self.ctx.params
        facing = dataclasses.replace(pose, heading=bearing_deg(pose.x, pose.y, *first))
        length = min(reach(p, facing, Waypoint(*first)), self.tunable("detect_range"))
        return blocked_on_the_way(p, m, facing, length) is None

    def _current_way(self, planner: Planner, pose: Pose, route: Route) -> tuple[tuple, float] | None:
        """The detour being driven (the inserted corners before the route's next waypoint, that
        waypoint last) and its length from the rover, when the map shows every leg of it clear;
        None when there is none or it is blocked."""
        corners = []
        for w in route.points:
            corners.append((w.x, w.y))
            if not w.inserted:
                break
        if len(corners) < 2:
            return None
        r = inflation_radius(self.ctx.params)
        a, length = (pose.x, pose.y), 0.0
        for i, b in enumerate(corners):
            if not planner.segment_clear(a, b, r, beside_start=i > 0):
                return None
            length += math.hypot(b[0] - a[0], b[1] - a[1])
            a = b
        return tuple(corners), length


class TurnToFree(AroaBehaviour):
    """Scan-turn: turns straight to the free heading (after checking the footprint it sweeps is
    clear), then checks it with a frame taken after the turn: SUCCESS when the map shows the first
    leg clear. Blocked: steps on ``scan_step`` to the chosen side, up to ``scan_max_total``, then
    fails (the avoidance starts again from what the map now shows)."""

    INPUT_PORTS = {**TURN_INPUTS, **MAP_PORT,
                   "scan": port(ObstacleScan, "latest obstacle scan", required=False),
                   "free_heading": port(float, "heading to turn to, deg"),
                   "turn_side": port(str, "LEFT or RIGHT"),
                   "detour": port(tuple, "the planned corners"),
                   "scan_step": tunable("one fallback step of the turn, deg"),
                   "scan_max_total": tunable("fallback steps give up past this total angle, deg")}
    OUTPUT_PORTS = {**COMMAND_PORT, "abort_reason": port(str, "why the mission must end", required=False)}

    def initialise(self) -> None:
        self.total = 0.0
        self.target = float(self.get_input("free_heading"))
        self.turn: Turn | None = None
        self.done_at: float | None = None
        self.refused = ""

    def update(self) -> Status:
        p, now = self.ctx.params, self.ctx.clock.now()
        pose = self.get_input("pose")
        m = self.get_input("local_map")
        if self.turn is None and self.done_at is None:
            if abs(wrap_deg(self.target - pose.heading)) <= p.heading_tolerance:
                self.done_at = now - 1e-6  # already facing it: look now
            elif not swept_clear(m, pose.x, pose.y, pose.heading, self.target, p.plan_margin):
                self.feedback_message = "no room to turn"
                return Status.FAILURE
            else:
                right = wrap_deg(self.target - pose.heading) > 0
                self.turn = Turn(self.target, right, now)
        if self.turn is not None:
            status = self.turn.step(self, m)
            if status == Status.FAILURE:
                if not self.turn.blocked:  # no room to go on: the avoidance fails (MakeRoom), not the mission
                    self._set_output("abort_reason", f"scan {self.turn.failure}")
                self.feedback_message = self.turn.blocked or self.turn.failure
                return Status.FAILURE
            if status == Status.RUNNING:
                self.feedback_message = f"turning to {self.target:.1f} deg"
                return Status.RUNNING
            self.turn, self.done_at = None, self.turn.done_at
        self.request(Command.STOP, why="looking along the new heading")
        scan: ObstacleScan | None = self.read("scan")
        if scan is None or scan.stamp <= self.done_at:
            self.feedback_message = "waiting for a frame taken after the turn"
            return Status.RUNNING
        first = self.get_input("detour")[0]
        # As far as PathBlocked will look along it: to where the front stops past its end.
        leg = min(reach(p, pose, Waypoint(*first)), p.detect_range)
        if blocked_on_the_way(p, m, pose, leg) is None:
            self.feedback_message = f"clear at {pose.heading:.1f} deg"
            return Status.SUCCESS
        step = self.tunable("scan_step")
        if self.total + step > self.tunable("scan_max_total") + 1e-9:
            self.feedback_message = "still blocked: planning again"
            return Status.FAILURE
        self.total += step
        self.target = wrap_deg(pose.heading + (step if self.get_input("turn_side") == "RIGHT" else -step))
        self.done_at = None
        return self.update()


class InsertDetour(AroaBehaviour):
    """Insert waypoint: the plan's corners (the route's own next waypoint excepted) replace any
    detour before the route."""

    INPUT_PORTS = {**ROUTE_IN, "detour": port(tuple, "the planned corners, the goal last")}
    OUTPUT_PORTS = dict(ROUTE_OUT)

    def update(self) -> Status:
        route: Route = self.get_input("route")
        corners = list(self.get_input("detour"))
        goal = route.goal
        if goal is not None and corners and math.hypot(corners[-1][0] - goal.x, corners[-1][1] - goal.y) < 1e-6:
            corners = corners[:-1]
        self._set_output("route_out", route.with_detour(corners))
        text = ", ".join(f"({x:.2f}, {y:.2f})" for x, y in corners) or "none (straight to the goal)"
        self.ctx.record.event(WAYPOINT_INSERTED, f"new waypoints {text}")
        return Status.SUCCESS


class ReplanIfBlocked(AroaBehaviour):
    """Before and while driving a leg: when the map shows the leg to the next waypoint blocked
    (beyond what ``PathBlocked`` stops for) by cells that have stayed solid for ``replan_period``
    (static), plans a new detour to the route's next waypoint and replaces the old one (RUNNING
    for that tick). SUCCESS while the leg is clear, what blocks it is not yet confirmed static
    (a person crossing: each cell of them is solid for a fraction of a second; the rover drives
    on, and stops for them where ``PathBlocked`` does), or no plan helps."""

    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), **ROUTE_IN}
    OUTPUT_PORTS = {**ROUTE_OUT, "no_way": port(Waypoint, "a route waypoint the map shows no way to", required=False)}

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        self._planned_at = -math.inf
        self._solid = SolidSince()

    def update(self) -> Status:
        p = self.ctx.params
        pose, route = self.get_input("pose"), self.get_input("route")
        front, goal = route.front, route.goal
        if front is None or goal is None:
            return Status.SUCCESS
        m = self.get_input("local_map")
        planner = Planner(m, p, self.ctx.keepout_mask(m, pose), turns=True)
        now = self.ctx.clock.now()
        px, py = planner.occupied_points()
        since = self._solid.update(m, px, py, now)
        a, r = (pose.x, pose.y), inflation_radius(p)
        blocking = near_segment(px, py, cell_side(m), a, (front.x, front.y), r)
        blocking &= ~in_disc(px, py, cell_side(m), a[0], a[1], r)  # where it stands is the footprint's
        if not blocking.any():
            self.reset_port("no_way")  # the way on is clear now, whatever blocked it before
            self.feedback_message = "leg clear"
            return Status.SUCCESS
        if now - since[blocking].min() < p.replan_period:
            # Not yet static: what moves (a person crossing) is waited for, not planned around
            # (the corners planned round them were driven after they had gone).
            self.feedback_message = "leg blocked by something not yet static: watching"
            return Status.SUCCESS
        if now - self._planned_at < p.replan_period:
            self.feedback_message = "leg blocked: waiting to plan again"
            return Status.SUCCESS
        self._planned_at = now
        plan = planner.plan((pose.x, pose.y), (goal.x, goal.y))
        if plan is None:
            self._set_output("no_way", goal)
            self.feedback_message = "leg blocked, no way around"
            return Status.SUCCESS
        self.reset_port("no_way")  # a way found: what was found before no longer holds
        corners = [c for c in plan.points if math.hypot(c[0] - goal.x, c[1] - goal.y) > 1e-6]
        current = []
        for w in route.points:
            if not w.inserted:
                break
            current.append((w.x, w.y))
        if len(current) == len(corners) and all(math.hypot(a[0] - b[0], a[1] - b[1]) <= 1e-6
                                                for a, b in zip(current, corners)):
            # The best way is the one being driven: driven on (planning it again, for ever, each
            # time cut short the turn on to it: it waits turn_rest standing still).
            self.feedback_message = "leg blocked: the best way is this one"
            return Status.SUCCESS
        self._set_output("route_out", route.with_detour(corners))
        self.ctx.record.event(WAYPOINT_INSERTED, "way ahead blocked: new waypoints "
                              + (", ".join(f"({x:.2f}, {y:.2f})" for x, y in corners) or "none"))
        self.feedback_message = "replanned"
        return Status.RUNNING


class SolidSince:
    """When each solid cell of the map became solid and has stayed so since, as far as the
    updates seen show (mission-frame cells, so the map may move under it). Updates further apart
    than a few frames start again: what happened between them is not known."""

    GAP = 0.2  # s

    def __init__(self) -> None:
        self._keys = np.zeros(0, dtype=np.int64)
        self._since = np.zeros(0)
        self._at = -math.inf

    def update(self, m: LocalMap, px: np.ndarray, py: np.ndarray, now: float) -> np.ndarray:
        """The time each cell (px, py) has been solid since (``now`` for a new one)."""
        half = m.resolution / 2.0  # centres lie on a grid of half cells, whichever way it is offset
        keys = np.round(px / half).astype(np.int64) * (1 << 32) + np.round(py / half).astype(np.int64)
        since = np.full(keys.shape, now, dtype=float)
        if now - self._at <= self.GAP and self._keys.size:
            i = np.clip(np.searchsorted(self._keys, keys), 0, self._keys.size - 1)
            known = self._keys[i] == keys
            since[known] = self._since[i[known]]
        order = np.argsort(keys)
        self._keys, self._since, self._at = keys[order], since[order], now
        return since


def give_up(node: AroaBehaviour, route: Route, goal: Waypoint, why: str) -> Status:
    """A route waypoint given up as unreachable (``why``), as the ``unreachable`` parameter says:
    skipped (``route_out``, SUCCESS), or with ``fail`` the mission ended (``abort_reason``,
    FAILURE). ``node`` has both outputs."""
    text = f"waypoint ({goal.x:.2f}, {goal.y:.2f}) unreachable: {why}"
    node.feedback_message = text
    if node.ctx.params.unreachable == "fail":
        node._set_output("abort_reason", text)
        return Status.FAILURE
    node._set_output("route_out", route.skipping_goal())
    node.ctx.record.event(WAYPOINT_SKIPPED, text + "; skipped")
    return Status.SUCCESS


class SkipUnreachable(AroaBehaviour):
    """SUCCESS after giving up the route's next waypoint (reported with its coordinates) when it
    turns out to lie inside an obstacle (no room for the rover within the waypoint radius, or just
    behind a surface the camera sees) or the plan found no way to it, for ``unreachable_confirm``
    in a row; with ``unreachable`` = fail it ends the mission instead (``abort_reason``). FAILURE
    while there is nothing to give up."""

    INPUT_PORTS = {**MAP_PORT, **ROUTE_IN, "pose": port(Pose, "estimated pose", required=False),
                   "no_way": port(Waypoint, "a route waypoint the plan found no way to", required=False)}
    OUTPUT_PORTS = {**ROUTE_OUT, "abort_reason": port(str, "why the mission must end", required=False)}

    def update(self) -> Status:
        p = self.ctx.params
        route: Route = self.get_input("route")
        goal = route.goal
        if goal is None:
            return Status.FAILURE
        why = ""
        if self.read("no_way") == goal:
            why = "no way to it on the map"
        else:
            m = self.get_input("local_map")
            if m.cell_of(goal.x, goal.y) is not None and not self._room_near(m, goal):
                why = "inside an obstacle"
            elif self._behind_a_surface(m, goal, self.read("pose")):
                why = f"inside an obstacle (within {p.obstacle_depth:g} m behind a surface the camera sees)"
        now = self.ctx.clock.now()
        if not why:
            self._since = None
            self.feedback_message = "next waypoint reachable"
            return Status.FAILURE
        # What moves (a person passing the waypoint) must not make it unreachable: it must last,
        # and for one reason (the watch starts again when the reason changes).
        if self._since is None or self._since[:2] != (goal, why):
            self._since = (goal, why, now)
        if now - self._since[2] < p.unreachable_confirm:
            self.feedback_message = f"waypoint looks unreachable ({why}): watching"
            return Status.FAILURE
        return give_up(self, route, goal, why)

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        self._since: tuple[Waypoint, str, float] | None = None

    def _behind_a_surface(self, m: LocalMap, goal: Waypoint, pose: Pose | None) -> bool:
        """The goal is not known free and, looking from the rover, a surface the map holds lies
        within ``obstacle_depth`` in front of it: things have depth, so a point just behind a face
        is taken to be inside what the face belongs to."""
        cell = m.cell_of(goal.x, goal.y)
        if pose is None or cell is None or m.free()[cell]:
            return False
        d = math.hypot(pose.x - goal.x, pose.y - goal.y)
        if d <= self.ctx.params.obstacle_depth:
            return False
        occ = m.occupied()
        ux, uy = (pose.x - goal.x) / d, (pose.y - goal.y) / d
        for s in np.arange(0.0, self.ctx.params.obstacle_depth, m.resolution / 2):
            c = m.cell_of(goal.x + ux * s, goal.y + uy * s)
            if c is not None and occ[c]:
                return True
        return False

    def _room_near(self, m: LocalMap, goal: Waypoint) -> bool:
        """Some point within the waypoint radius of the goal keeps the rover's half width (plus
        margin) from every occupied cell, as seen so far (unknown counts as room). The clearance
        is worked out on the cells round the goal alone: nothing farther than the window's reach
        plus the inflation can bring a cell of the window within the inflation."""
        p = self.ctx.params
        r = inflation_radius(p)
        res = m.resolution
        k = int(p.waypoint_radius / res) + 1
        pad = k + int(math.ceil(r / res)) + 2
        iy, ix = m.cell_of(goal.x, goal.y)
        solid = m.solid(p.obstacle_thickness)
        y0, y1 = max(0, iy - pad), min(solid.shape[0], iy + pad + 1)
        x0, x1 = max(0, ix - pad), min(solid.shape[1], ix + pad + 1)
        c = clearance_grid(solid[y0:y1, x0:x1], res)
        wy, wx = iy - y0, ix - x0
        return bool(np.any(c[max(0, wy - k):wy + k + 1, max(0, wx - k):wx + k + 1] > r))
