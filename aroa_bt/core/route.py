"""The route: where the rover still has to go, in order, in the mission frame.

A ``Route`` is a value: a node that changes it reads it on one port and writes the new one on
another (``route`` in, ``route_out`` out), so every change is visible in the tree's wiring.

A patrol is a route that starts its waypoints again when a lap is done (reached or skipped), for
``laps`` laps or, with ``laps`` None, until the mission is stopped: every tree that pops the
route patrols, and ``lap`` counts the laps done.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterable

from aroa_bt.core.waypoints import Waypoint


@dataclass(frozen=True)
class Route:
    points: tuple[Waypoint, ...] = ()
    #: Waypoints reached, in order.
    reached: tuple[Waypoint, ...] = ()
    #: Every waypoint the avoidance ever put before the route (for the result).
    inserted: tuple[Waypoint, ...] = ()
    #: Route waypoints given up as unreachable, in order.
    skipped: tuple[Waypoint, ...] = ()
    #: The mission's waypoints of one lap (empty: no laps, the route ends where its points do).
    patrol: tuple[Waypoint, ...] = ()
    #: Laps in all (None: until stopped).
    laps: int | None = 1
    #: Laps done.
    lap: int = 0
    #: The mission's waypoint the rover was going to when it turned for home (its index).
    left_at: int | None = None

    @classmethod
    def of(cls, points: Iterable[tuple[float, float]] | Iterable[Waypoint]) -> "Route":
        return cls(tuple(p if isinstance(p, Waypoint) else Waypoint(float(p[0]), float(p[1])) for p in points))

    @classmethod
    def patrolling(cls, points: Iterable[Waypoint], laps: int | None = 1, lap: int = 0,
                   first: int = 0) -> "Route":
        """The mission's route: ``laps`` laps of ``points`` (None: until stopped), ``lap`` of them
        done already and the lap under way at ``points[first]`` (a resumed mission)."""
        patrol = tuple(points)
        return cls(patrol[first:], patrol=patrol, laps=laps, lap=lap)

    def __len__(self) -> int:
        return len(self.points)

    def __iter__(self):
        return iter(self.points)

    @property
    def front(self) -> Waypoint | None:
        return self.points[0] if self.points else None

    @property
    def goal(self) -> Waypoint | None:
        """The first waypoint of the mission's own route (not inserted) still ahead."""
        return next((w for w in self.points if not w.inserted), None)

    def popped(self) -> "Route":
        """The front waypoint reached."""
        return replace(self, points=self.points[1:], reached=self.reached + self.points[:1])._lap_done()

    def _lap_done(self) -> "Route":
        """When no mission waypoint is left of a patrol's lap: the lap counted, and the next begun
        if there is one."""
        if not self.patrol or any(not w.inserted for w in self.points):
            return self
        lap = self.lap + 1
        more = self.laps is None or lap < self.laps
        return replace(self, lap=lap, points=self.points + self.patrol if more else self.points)

    def heading_home(self, points: Iterable[Waypoint]) -> "Route":
        """The route replaced by the way home: no more laps, nothing of the mission left."""
        return replace(self, points=tuple(points), patrol=(), left_at=self.next_index)

    @property
    def next_index(self) -> int | None:
        """The index of the mission's next waypoint still ahead (None: none is: done, or on the
        way home, then ``left_at``)."""
        if self.left_at is not None:
            return self.left_at
        return next((w.index for w in self.points if not w.inserted and w.index >= 0), None)

    def with_front(self, x: float, y: float) -> "Route":
        """A waypoint put before the route, in front of any put there before (the thesis's stack)."""
        wp = Waypoint(x, y, inserted=True)
        return replace(self, points=(wp,) + self.points, inserted=self.inserted + (wp,))

    def with_detour(self, points: Iterable[tuple[float, float]]) -> "Route":
        """The inserted waypoints at the front replaced by ``points``: a new plan replaces the old."""
        new = tuple(Waypoint(float(x), float(y), inserted=True) for x, y in points)
        rest = self.points
        while rest and rest[0].inserted:
            rest = rest[1:]
        return replace(self, points=new + rest, inserted=self.inserted + new)

    def without_detour(self) -> "Route":
        rest = self.points
        while rest and rest[0].inserted:
            rest = rest[1:]
        return replace(self, points=rest)

    def skipping_goal(self) -> "Route":
        """The detour and the next route waypoint given up."""
        rest = self.without_detour()
        if not rest.points:
            return rest
        return replace(rest, points=rest.points[1:], skipped=rest.skipped + rest.points[:1])._lap_done()

    def as_run(self) -> list[list[float]]:
        """The route as finally run (reached, then what is left), for the result."""
        return [[round(w.x, 3), round(w.y, 3)] for w in self.reached + self.points if not w.inserted]
