"""The way to a waypoint over the whole map that lasts (a loaded map and everything seen since),
through doors into other rooms: the route's corners, which the local map's detours then follow.

**The grid.** The map that lasts (``LocalMap.lasting``) is pooled into coarse cells of
``map_route_resolution`` (a whole number of the map's cells, 0.16 m: four), aligned with the
map's cells. Which fine cells are solid is the local planner's rule (``LocalMap.solid``): the
occupied ones and the unknown ones just behind a surface seen (in the window, the window's own
``solid``: its newest depth behind surfaces); and the standing ones (occupied once and not seen
free since: a wall out of view for two minutes has faded but is still there), except where the
evidence now says free (a loaded map's box that has gone). Keepout zones count as solid. A coarse
cell is solid when at least ``map_route_solid_cells`` (2) of its cells are, known when any other
is seen free, else unknown. Not one: the camera's hits beyond the window go into the map that
lasts without the free rays that would clear them, and a door's jamb seen edge on from across
the room grows a cell or two of range error into the doorway, which one cell of 0.16 m makes
0.16 m; a wall crossing a coarse cell fills four or more. What one cell alone holds (that
error, or a thin table leg) is the local map's, which sees it as the rover comes near.

**What lasts.** Of the solid cells, those that *last* are a loaded map's (where not seen free
since; without a loaded map, those beyond the local window) and the window's own within
``map_route_near`` of the rover. What the camera glimpses farther off does not last: a doorway
seen edge on from across a room fills with the flying pixels of its jambs, frame after frame
while the rover stands, in the window and beyond it (where hits are kept without the free rays
that would clear them). The route ahead is planned again when what lasts, less the rover's
near view (a box, a person there are the local map's), blocks it.

**Unknown cells.** Unknown is not free, and not a wall either: a loaded map has unknown patches
on its floor (behind furniture, under the rover of the run that saved it) and knows nothing of a
room nobody has driven into. Within ``map_route_near`` of the rover they are taken as floor (the
rover stands there, and the camera sees them before it drives on). A way is planned, the first
that exists of:

1. on known floor, every solid cell counted (``SEEN``);
2. on known floor, only the solid cells that last counted (``LASTING``): the map knows a way that
   a glimpse from here closes, and the rover goes to look from near, where its own view counts;
3. through unknown cells too, every solid cell counted (``ALL``): the way may be through what
   nobody has seen; the local map checks it as the camera sees it, and plans again there.

The whole map shows *no way* only when none does.

**The planning** is the local planner's (``Planner``: the same inflation, breadth first by
dilation, legs by line of sight, corners where the rover can turn) on the coarse grid, given as
a map of the few methods it reads (``CoarseMap``). It can take a good part of a second on a
large map: ``MapRouter`` runs it on a worker thread with its own copy of the grid, never on
the tick's. ``bench/bench_map_route.py`` measures both halves.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import cv2
import numpy as np

from aroa_bt.core.params import Params
from aroa_bt.perception.footprint import cell_side, in_disc, near_segment
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.planner import Planner, inflation_radius

Point = tuple[float, float]

#: Which cells a ``CoarseMap`` counts as solid: every solid one and the unknown ones; the solid
#: ones that last and the unknown ones; every solid one (unknown ones not: the module's tiers).
SEEN, LASTING, ALL = "seen", "lasting", "all"


@dataclass(frozen=True)
class CoarseMap:
    """The map that lasts on coarse cells, cell ``[0, 0]``'s corner at ``origin``: ``solid_cells``,
    ``known`` (seen free, not solid), ``fixed`` (the solid cells that last: a loaded map's, or
    without one those beyond the window), ``near`` (the window's solid cells within
    ``map_route_near`` of the rover) and ``around`` (the cells within ``map_route_near`` of it,
    where unknown is floor), all bool ``[iy, ix]``; and the few methods of ``LocalMap`` the
    planner reads, counting as solid what ``counts`` says (``SEEN``, ``LASTING``, ``ALL``)."""

    solid_cells: np.ndarray
    known: np.ndarray
    fixed: np.ndarray
    near: np.ndarray
    around: np.ndarray
    origin: tuple[float, float]
    resolution: float
    counts: str = ALL

    @property
    def shape(self) -> tuple[int, int]:
        return self.solid_cells.shape  # type: ignore[return-value]

    def cell_of(self, x: float, y: float) -> tuple[int, int] | None:
        ix = math.floor((x - self.origin[0]) / self.resolution)
        iy = math.floor((y - self.origin[1]) / self.resolution)
        if 0 <= ix < self.shape[1] and 0 <= iy < self.shape[0]:
            return iy, ix
        return None

    def center_of(self, iy: int, ix: int) -> Point:
        return self.origin[0] + (ix + 0.5) * self.resolution, self.origin[1] + (iy + 0.5) * self.resolution

    def solid(self, thickness: float = 0.0) -> np.ndarray:
        """The cells a way keeps off (``thickness`` is the fine map's: counted already)."""
        if self.counts == SEEN:
            return self.solid_cells | ~(self.known | self.around)
        if self.counts == LASTING:
            return self.fixed | self.near | ~(self.known | self.around | self.solid_cells)
        return self.solid_cells

    def solid_centres(self, thickness: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Centres of the solid cells that touch a cell that is not: the nearest solid cell to any
        point outside the solid ones is one of them, so the legs' checks need no others (with
        unknown cells solid, most of a map's cells are)."""
        solid = self.solid()
        edge = solid & (cv2.erode(solid.view(np.uint8), np.ones((3, 3), np.uint8),
                                  borderType=cv2.BORDER_REPLICATE) == 0)
        iy, ix = np.divmod(np.flatnonzero(edge), edge.shape[1])
        return self.origin[0] + (ix + 0.5) * self.resolution, self.origin[1] + (iy + 0.5) * self.resolution

    def counting(self, counts: str) -> "CoarseMap":
        return dataclasses.replace(self, counts=counts)

    def with_solid(self, mask: np.ndarray | None) -> "CoarseMap":
        """The grid with the cells of ``mask`` (a keepout zones' mask on its cells) solid too, and lasting."""
        if mask is None:
            return self
        return dataclasses.replace(self, solid_cells=self.solid_cells | mask, fixed=self.fixed | mask,
                                   known=self.known & ~mask)


@dataclass(frozen=True)
class MapRoute:
    """Corners (mission frame, m) from the rover to the goal, the goal last; ``counts``: which
    cells the way was planned round (``SEEN``: on known floor)."""

    points: tuple[Point, ...]
    length: float
    counts: str


def coarse_factor(m: LocalMap, p: Params) -> int:
    """Fine cells along a coarse cell's side."""
    return max(1, int(round(p.map_route_resolution / m.resolution)))


def coarse_cells(m: LocalMap, p: Params, rover: Point, goal: Point | None = None,
                 box: tuple[Point, Point] | None = None) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """``((cx0, cy0), (rows, cols))`` in coarse cells (cell ``(cx, cy)`` has its corner at
    ``(cx, cy) * map_route_resolution``): all the map that lasts has seen, grown to hold the
    rover and ``goal`` with room round them; or the block ``box`` = ((x0, y0), (x1, y1)). None
    before the map's first update."""
    extent = m.lasting_extent()
    if extent is None:
        return None
    res, k = m.resolution, coarse_factor(m, p)
    if box is None:
        (ix0, iy0), (rows, cols) = extent
        ix1, iy1 = ix0 + cols, iy0 + rows
        pad = inflation_radius(p) + 3 * k * res
        for x, y in (rover,) if goal is None else (rover, goal):
            ix0, ix1 = min(ix0, math.floor((x - pad) / res)), max(ix1, math.ceil((x + pad) / res))
            iy0, iy1 = min(iy0, math.floor((y - pad) / res)), max(iy1, math.ceil((y + pad) / res))
    else:
        (x0, y0), (x1, y1) = box
        ix0, iy0, ix1, iy1 = math.floor(x0 / res), math.floor(y0 / res), math.ceil(x1 / res), math.ceil(y1 / res)
    cx0, cy0 = ix0 // k, iy0 // k
    return (cx0, cy0), (-(-iy1 // k) - cy0, -(-ix1 // k) - cx0)


def coarse_map(m: LocalMap, p: Params, rover: Point, goal: Point | None = None,
               box: tuple[Point, Point] | None = None, loaded: bool = True) -> CoarseMap | None:
    """The map that lasts on coarse cells (the rules above) over ``coarse_cells``, the rover at
    ``rover``, ``loaded`` whether a map was loaded; None before the map's first update."""
    cells = coarse_cells(m, p, rover, goal, box)
    return None if cells is None else coarse_block(m, p, *cells, rover, loaded)


def coarse_block(m: LocalMap, p: Params, c0: tuple[int, int], cshape: tuple[int, int], rover: Point,
                 loaded: bool = True) -> CoarseMap:
    """The coarse cells ``cshape`` = (rows, cols) from coarse cell ``c0`` = (cx0, cy0)."""
    res, k = m.resolution, coarse_factor(m, p)
    rows, cols = cshape
    cell0 = (c0[0] * k, c0[1] * k)
    solid, free, fixed, near = fine_solid(m, p, cell0, (rows * k, cols * k), rover, loaded)
    least = int(p.map_route_solid_cells)

    def pooled(a: np.ndarray, at_least: int = least) -> np.ndarray:
        # A block's mean by OpenCV (exact for a whole factor): numpy's count over two axes was
        # most of a large map's build.
        mean = cv2.resize(a.astype(np.float32), (cols, rows), interpolation=cv2.INTER_AREA)
        return mean * (k * k) >= at_least - 0.5

    coarse_solid = pooled(solid)
    side = k * res
    ys = cell0[1] * res + (np.arange(rows) + 0.5) * side - rover[1]
    xs = cell0[0] * res + (np.arange(cols) + 0.5) * side - rover[0]
    around = ys[:, None] ** 2 + xs[None, :] ** 2 <= p.map_route_near ** 2
    return CoarseMap(coarse_solid, pooled(free & ~solid, 1) & ~coarse_solid, pooled(fixed) & coarse_solid,
                     pooled(near) & coarse_solid, around, (cell0[0] * res, cell0[1] * res), side)


class GridBuilder:
    """The whole map's coarse grid built a strip at a time, at most ``STRIP_CELLS`` of the map's
    cells a tick (a 50 x 50 m map is 1.6 million: read at once, some 50 ms of a 33 ms tick).
    The strips are blocks of one grid: together they are the grid ``coarse_map`` makes."""

    STRIP_CELLS = 1 << 17

    def __init__(self, m: LocalMap, p: Params, rover: Point, goal: Point, loaded: bool = True) -> None:
        self.p, self.rover, self.loaded = p, rover, loaded
        self.cells = coarse_cells(m, p, rover, goal)
        k = coarse_factor(m, p)
        cols = self.cells[1][1] if self.cells is not None else 1
        self.rows_per_step = max(1, self.STRIP_CELLS // (cols * k * k))
        self.strips: list[CoarseMap] = []

    def step(self, m: LocalMap) -> CoarseMap | None:
        """One more strip; the whole grid once the last is built (None before)."""
        if self.cells is None:
            return None
        (cx0, cy0), (rows, cols) = self.cells
        done = sum(g.shape[0] for g in self.strips)
        n = min(self.rows_per_step, rows - done)
        self.strips.append(coarse_block(m, self.p, (cx0, cy0 + done), (n, cols), self.rover, self.loaded))
        if done + n < rows:
            return None
        first = self.strips[0]
        return dataclasses.replace(first, **{f: np.concatenate([getattr(g, f) for g in self.strips])
                                             for f in ("solid_cells", "known", "fixed", "near", "around")})


def fine_solid(m: LocalMap, p: Params, cell0: tuple[int, int], shape: tuple[int, int],
               rover: Point, loaded: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(solid, free, fixed, near) bool blocks of the map that lasts, corner at mission cell
    ``cell0``: fixed, the loaded map's solid cells not seen free since (``loaded``), or else the
    solid cells beyond the window; near, the window's within ``map_route_near`` of ``rover``."""
    r = int(math.floor(p.obstacle_thickness / m.resolution + 1e-9))
    # Read r cells more all round: the unseen depth behind a surface just outside the block.
    grown0, grown = (cell0[0] - r, cell0[1] - r), (shape[0] + 2 * r, shape[1] + 2 * r)
    inner = (slice(r, r + shape[0]), slice(r, r + shape[1]))
    l = m.lasting(grown0, grown)
    occupied_all, free = l >= p.map_occupied, l[inner] <= p.map_free
    occupied = occupied_all[inner]
    solid = occupied | (m.lasting_standing(cell0, shape) & ~free)
    if r > 0 and occupied_all.any():
        behind = m.lasting_map.read("behind", cell0, shape)
        yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
        # LocalMap.inflated's disc: the cells whose centre is within the thickness of one's centre.
        disc = ((xx * xx + yy * yy) * m.resolution ** 2 <= p.obstacle_thickness ** 2 + 1e-12).astype(np.uint8)
        solid |= cv2.dilate(occupied_all.view(np.uint8), disc).view(bool)[inner] & behind & ~free
    if loaded:
        fixed = (m.lasting_map.read("prior", cell0, shape) >= p.map_occupied) & ~free
    else:
        fixed = solid.copy()
    near = np.zeros(shape, bool)
    # The window as the local planner sees it: its own unseen depth behind surfaces, newest.
    wx0, wy0 = (int(round(v / m.resolution)) for v in m.origin)
    n = m.shape[0]
    bx0, by0 = wx0 - cell0[0], wy0 - cell0[1]
    y0, y1 = max(0, by0), min(shape[0], by0 + n)
    x0, x1 = max(0, bx0), min(shape[1], bx0 + n)
    if y0 < y1 and x0 < x1:
        window = solid[y0:y1, x0:x1]
        window |= m.solid(p.obstacle_thickness)[y0 - by0:y1 - by0, x0 - bx0:x1 - bx0]
        if not loaded:
            fixed[y0:y1, x0:x1] = False
        ys = (cell0[1] + np.arange(y0, y1) + 0.5) * m.resolution - rover[1]
        xs = (cell0[0] + np.arange(x0, x1) + 0.5) * m.resolution - rover[0]
        near[y0:y1, x0:x1] = window & (ys[:, None] ** 2 + xs[None, :] ** 2 <= p.map_route_near ** 2)
    return solid, free, fixed, near


def blocking(grid: CoarseMap, points: Sequence[Point], radius: float, skip_start: bool = True) -> np.ndarray:
    """Centres ((n, 2), m) of the grid's fixed cells (what lasts less the rover's near view: what
    is new there is the local map's) within ``radius`` of the polyline
    ``points``; with ``skip_start``, not those within ``radius`` of its first point (where the
    rover stands is for the checks of its footprint)."""
    px, py = dataclasses.replace(grid, solid_cells=grid.fixed).solid_centres()
    side = cell_side(grid)  # type: ignore[arg-type]
    if skip_start and px.size and points:
        keep = ~in_disc(px, py, side, points[0][0], points[0][1], radius)
        px, py = px[keep], py[keep]
    hit = np.zeros(px.shape, bool)
    for a, b in zip(points, points[1:]):
        hit |= near_segment(px, py, side, a, b, radius)
    return np.stack([px[hit], py[hit]], axis=1)


#: A route ahead is checked in pieces this long, m: a leg across a large map would otherwise
#: read all of it at once on the tick.
CHECK_PIECE = 2.0


def route_blocked(m: LocalMap, p: Params, points: Sequence[Point], loaded: bool = True,
                  extra: Callable[[CoarseMap], np.ndarray | None] | None = None) -> bool:
    """The polyline ``points`` (the rover first) would bring the footprint (``robot_width`` / 2)
    onto a fixed cell (``blocking``), ``extra(grid)`` (keepout zones' cells) counted too; read a
    block round each ``CHECK_PIECE`` of it at a time."""
    pad = inflation_radius(p) + 2 * p.map_route_resolution
    rover, first = points[0], True
    for (ax, ay), (bx, by) in zip(points, points[1:]):
        n = max(1, math.ceil(math.hypot(bx - ax, by - ay) / CHECK_PIECE))
        for i in range(n):
            a = (ax + (bx - ax) * i / n, ay + (by - ay) * i / n)
            b = (ax + (bx - ax) * (i + 1) / n, ay + (by - ay) * (i + 1) / n)
            box = ((min(a[0], b[0]) - pad, min(a[1], b[1]) - pad), (max(a[0], b[0]) + pad, max(a[1], b[1]) + pad))
            grid = coarse_map(m, p, rover, box=box, loaded=loaded)
            if grid is None:
                return False
            if extra is not None:
                grid = grid.with_solid(extra(grid))
            if len(blocking(grid, [a, b], p.robot_width / 2.0, skip_start=first)) > 0:
                return True
            first = False
    return False


def plan_route(grid: CoarseMap, p: Params, start: Point, goal: Point) -> MapRoute | None:
    """The way from ``start`` to ``goal`` on ``grid``: the first of the three above that exists;
    None when there is none."""
    for counts in (SEEN, LASTING, ALL):
        g = grid.counting(counts)
        planner = Planner(g, p)  # type: ignore[arg-type]
        end = _goal_cell_point(planner, g, p, goal)
        if end is None:
            continue
        plan = planner.plan(start, end)
        if plan is None:
            continue
        points = plan.points if end == goal else plan.points + (goal,)
        length = sum(math.dist(a, b) for a, b in zip((start,) + points, points))
        return MapRoute(tuple((float(x), float(y)) for x, y in points), length, counts)
    return None


def _goal_cell_point(planner: Planner, grid: CoarseMap, p: Params, goal: Point) -> Point | None:
    """Where the plan ends: the goal, or where its coarse cell leaves no room (coarse cells are
    coarser than the wall beside a waypoint), the clearest point within a coarse cell of it;
    None when there is none."""
    clearance = planner.clearance()
    r = inflation_radius(p)
    cell = grid.cell_of(*goal)
    if cell is None:
        return None
    if clearance[cell] > r:
        return goal
    iy, ix = cell
    best, at = r, None
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            y, x = iy + dy, ix + dx
            if 0 <= y < grid.shape[0] and 0 <= x < grid.shape[1] and clearance[y, x] > best:
                best, at = float(clearance[y, x]), grid.center_of(y, x)
    return at


class MapRouter:
    """Plans on a worker thread, one plan at a time: ``submit`` hands it a grid (the caller's
    copy, never touched again by the tick) and returns at once; ``poll`` gives the result once
    it is there."""

    def __init__(self) -> None:
        self._pool: concurrent.futures.ThreadPoolExecutor | None = None
        self._job: tuple[object, concurrent.futures.Future] | None = None

    def submit(self, key: object, grid: CoarseMap, p: Params, start: Point, goal: Point) -> None:
        """Plans ``start`` -> ``goal`` for ``key``, replacing a plan not yet taken."""
        if self._pool is None:
            self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="aroa-map-route")
        self._job = (key, self._pool.submit(plan_route, grid, p, start, goal))

    @property
    def pending(self) -> object | None:
        """The key of the plan under way (None: none)."""
        return self._job[0] if self._job is not None else None

    def poll(self) -> tuple[object, MapRoute | None] | None:
        """(key, route or None for no way) once the plan is done, once; None while it runs."""
        if self._job is None or not self._job[1].done():
            return None
        key, future = self._job
        self._job = None
        return key, future.result()

    def wait(self) -> None:
        """Until the plan under way is done (tests tick after it)."""
        if self._job is not None:
            concurrent.futures.wait([self._job[1]])

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
