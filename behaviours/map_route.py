"""The way to the next waypoint over the whole map (``aroa_bt.perception.map_route``): when the
leg there is blocked on the map that lasts, the way round is planned over all of it, through
doors into other rooms, and its corners go before the waypoint as a detour does; following and
the local map's detours do the rest (what is new, a box, a person, is theirs)."""

from __future__ import annotations

import math

from aroa_bt.behaviours.base import COMMAND_PORT, AroaBehaviour, Status, port
from aroa_bt.behaviours.detours import give_up
from aroa_bt.behaviours.path import MAP_PORT, ROUTE_IN, ROUTE_OUT
from aroa_bt.drivers.rover import Command, Pose

from aroa_bt.core.clock import ManualClock
from aroa_bt.core.record import WAYPOINT_INSERTED
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.map_route import ALL, LASTING, SEEN, GridBuilder, MapRoute, MapRouter, route_blocked

#: The kind of the event of a waypoint the whole map shows no way to.
NO_WAY_ON_MAP = "no_way_on_map"


class RouteOnMap(AroaBehaviour):
    """With a map loaded (``map_route``): when the route ahead to the next mission waypoint (the
    legs from the rover through any detour's corners) is blocked on the whole map, plans the way
    there over all of it (the map read a strip a tick, then planned on a worker thread), the
    rover held still (STOP, RUNNING) until the plan is there, and puts its corners before the waypoint, replacing any detour (SUCCESS, that
    tick). The route ahead is checked when the waypoint becomes the next, then every
    ``map_route_period`` against what lasts (beyond the local window, and a loaded map's walls in
    it), and planned again when the local map finds no way there (``no_way``: the way may be
    beyond its window). When the whole map shows no way, says so (an event naming the waypoint)
    and holds the rover still; planned again ``unreachable_confirm`` later and still no way, the
    waypoint is given up as ``SkipUnreachable`` gives one up: skipped, or with ``unreachable`` =
    fail the mission ends (``abort_reason``). FAILURE while there is nothing to do."""

    INPUT_PORTS = {**MAP_PORT, "pose": port(Pose, "estimated pose"), **ROUTE_IN,
                   "no_way": port(Waypoint, "a route waypoint the local map shows no way to", required=False)}
    OUTPUT_PORTS = {**ROUTE_OUT, **COMMAND_PORT,
                    "no_way_out": port(Waypoint, "cleared when the whole map shows a way", required=False),
                    "abort_reason": port(str, "why the mission must end", required=False)}

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        self.router = MapRouter()
        self._goal: Waypoint | None = None
        #: The waypoint the whole map showed no way to, and since when.
        self._no_way: tuple[Waypoint, float] | None = None
        self._checked_at = -math.inf
        self._planned_at = -math.inf
        #: The grid being read for a plan to this waypoint, a strip a tick.
        self._building: tuple[Waypoint, GridBuilder] | None = None

    def shutdown(self) -> None:
        self.router.close()

    def update(self) -> Status:
        p = self.ctx.params
        if p.map_route == "off" or (p.map_route == "map" and self.ctx.prior_map is None):
            self.feedback_message = "no map loaded"
            return Status.FAILURE
        route: Route = self.get_input("route")
        pose: Pose = self.get_input("pose")
        goal = route.goal
        if goal is None or not all(math.isfinite(v) for v in (pose.x, pose.y)):
            self.feedback_message = "no waypoint ahead"
            return Status.FAILURE
        if self.router.pending == goal and _simulated(self.ctx.clock):
            self.router.wait()
        done = self.router.poll()
        if done is not None and done[0] == goal:
            return self._taken(route, goal, done[1])
        if self.router.pending == goal:
            return self._hold("planning the way on the whole map")
        now = self.ctx.clock.now()
        m: LocalMap = self.get_input("local_map")
        if self._building is not None and self._building[0] == goal:
            return self._build(goal, pose, m, now)
        self._building = None
        if goal != self._goal:
            self._goal, self._no_way, self._checked_at = goal, None, now
            need = self._blocked(m, pose, route, goal)
        elif self._no_way is not None and self._no_way[0] == goal:
            if now - self._no_way[1] < p.unreachable_confirm:
                return self._hold(f"no way to {_named(goal)} on the whole map: watching")
            need = True  # once more, on what the map shows now
        elif now - self._planned_at < p.map_route_period:
            need = False
        elif self.read("no_way") == goal:
            need = True
        elif now - self._checked_at >= p.map_route_period:
            self._checked_at = now
            need = self._blocked(m, pose, route, goal)
        else:
            need = False
        if not need:
            self.feedback_message = "the route ahead is clear on the map"
            return Status.FAILURE
        if m.lasting_extent() is None:
            self.feedback_message = "no map yet"
            return Status.FAILURE
        builder = GridBuilder(m, p, (pose.x, pose.y), (goal.x, goal.y), loaded=self.ctx.prior_map is not None)
        self._building = (goal, builder)
        return self._build(goal, pose, m, now)

    def _build(self, goal: Waypoint, pose: Pose, m: LocalMap, now: float) -> Status:
        """A strip more of the whole map's grid (a large map takes several ticks); once it is
        whole, the plan handed to the worker."""
        grid = self._building[1].step(m)
        if grid is None:
            return self._hold("reading the whole map")
        self._building = None
        grid = grid.with_solid(self.ctx.keepout_mask(grid, pose))  # type: ignore[arg-type]
        self.router.submit(goal, grid, self.ctx.params, (pose.x, pose.y), (goal.x, goal.y))
        self._planned_at = now
        return self._hold("planning the way on the whole map")

    def _blocked(self, m: LocalMap, pose: Pose, route: Route, goal: Waypoint) -> bool:
        """The route ahead (the rover, the detour's corners, the goal) would bring the footprint
        onto a solid cell that lasts. The footprint, not the plan's inflation: a way planned on
        the map keeps that margin, and the rover drifting off it a little is no cause to plan
        again."""
        points = [(pose.x, pose.y)]
        for w in route.points:
            points.append((w.x, w.y))
            if w == goal:
                break
        return route_blocked(m, self.ctx.params, points, loaded=self.ctx.prior_map is not None,
                             extra=lambda grid: self.ctx.keepout_mask(grid, pose))  # type: ignore[arg-type]

    def _taken(self, route: Route, goal: Waypoint, way: MapRoute | None) -> Status:
        """The plan done: its corners before the goal; or no way, said, then given up."""
        p, now = self.ctx.params, self.ctx.clock.now()
        if way is None:
            if self._no_way is None or self._no_way[0] != goal:
                self._no_way = (goal, now)
                self.ctx.record.event(NO_WAY_ON_MAP, f"no way to waypoint {_named(goal)} on the whole map")
                return self._hold(f"no way to {_named(goal)} on the whole map")
            if now - self._no_way[1] < p.unreachable_confirm:
                return self._hold(f"no way to {_named(goal)} on the whole map: watching")
            return self._give_up(route, goal)
        self._no_way = None
        if self.read("no_way") == goal:
            self.reset_port("no_way_out")  # a way found: what the local map found no longer holds
        corners = [c for c in way.points if math.hypot(c[0] - goal.x, c[1] - goal.y) > 1e-6]
        self._set_output("route_out", route.with_detour(corners))
        text = ", ".join(f"({x:.2f}, {y:.2f})" for x, y in corners) or "none (straight there)"
        unseen = {SEEN: "", ALL: " (through cells nobody has seen)",
                  LASTING: " (as the map that lasts has it: the view from here closes it)"}[way.counts]
        self.ctx.record.event(WAYPOINT_INSERTED, f"way to {_named(goal)} on the whole map, {way.length:.1f} m"
                              f"{unseen}: new waypoints {text}")
        self.feedback_message = f"{len(corners)} corners on the way to {_named(goal)}"
        return Status.SUCCESS

    def _give_up(self, route: Route, goal: Waypoint) -> Status:
        """As ``SkipUnreachable`` gives a waypoint up: skipped, or the mission ended."""
        self._no_way = None
        return give_up(self, route, goal, "no way to it on the whole map")

    def _hold(self, why: str) -> Status:
        self.request(Command.STOP, why=why)
        self.feedback_message = why
        return Status.RUNNING


def _simulated(clock) -> bool:
    """The rover's time runs only as the ticks advance it (a simulation as fast as the machine
    goes, a test): a tick may wait there for the plan handed over the tick before, so that a
    simulated run is the same each time (it was not, the plan landing a tick or two apart). On
    the rover's clock, or a simulation kept to real time, no tick ever waits for it."""
    return isinstance(clock, ManualClock) and clock.pace == 0


def _named(w: Waypoint) -> str:
    """The waypoint as an event names it: where, and its name when it has one."""
    return f"({w.x:.2f}, {w.y:.2f})" + (f" {w.name}" if w.name else "")
