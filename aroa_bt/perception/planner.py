"""Detours planned on the local obstacle map.

The map's solid cells (occupied, or unknown just behind an occupied one) are inflated by the
rover's half width plus a margin: the rover's reference point may go where its clearance (the
distance to every solid cell) exceeds that, and the footprint then clears the obstacles sideways.
The way is found breadth first over those cells (8-connected, by dilation: OpenCV does the work,
which matters on the rover's 32-bit ARM) from the rover to the goal, and followed back from the
goal through the cells with the most clearance (the middle of a passage). Cells outside the map
are free: a goal outside is reached through the reached border cell nearest it counting the way
there, plus the straight line from there. A way that keeps ``plan_keep_off`` from obstacles is
taken unless it is much longer than the tightest one. The way is then cut into straight legs by
line of sight, each keeping as far off as the cells it replaces (``plan_leg_clearance``), and
the corners where the rover turns in place are kept where its whole turning circle is clear,
or else where the footprint has room for the turn that corner needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from aroa_bt.core.params import Params
from aroa_bt.core.frames import advance, bearing_deg, wrap_deg
from aroa_bt.perception.footprint import (CELL_POINTS, cell_side, clearance_grid, clearance_nodes, clearest_points, in_disc,
                                         in_rectangle, near_segment, turn_clear, turn_reach)
from aroa_bt.perception.local_map import LocalMap

#: The 8 neighbours of a cell, (dy, dx).
_NEIGHBOURS = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


@dataclass(frozen=True)
class Plan:
    """Corner points (mission frame, m) from the rover to the goal, the goal last."""

    points: tuple[tuple[float, float], ...]
    length: float
    #: True when the goal lies outside the map: the last point is where the plan leaves it.
    leaves_map: bool


def inflation_radius(p: Params) -> float:
    """How far the rover's centre line keeps from any part of a solid cell, m: half its width
    plus the margin."""
    return p.robot_width / 2.0 + p.plan_margin


def turn_radius(p: Params) -> float:
    """Radius of the disc the footprint sweeps turning in place, m."""
    return math.hypot(p.robot_width / 2.0, p.robot_length / 2.0)


class Planner:
    """Plans on one ``LocalMap`` (read at each call). ``keepout``, a mask of the map's cells
    (``aroa_bt.perception.keepout``), counts as solid: no plan goes into a keepout zone.
    ``turns``: the corners are chosen for the turns in place the rover makes there (``_simplify``),
    on a map whose cells are as fine as the footprint's checks need; off, where the turning
    circle is clear (else the farthest in sight)."""

    def __init__(self, local_map: LocalMap, params: Params, keepout: np.ndarray | None = None,
                 turns: bool = False) -> None:
        self.map = local_map
        self.p = params
        self.keepout = keepout
        self.turns = turns

    def solid(self) -> np.ndarray:
        """The cells a way keeps off: the map's solid ones and the keepout mask's."""
        solid = self.map.solid(self.p.obstacle_thickness)
        return solid if self.keepout is None else solid | self.keepout

    def clearance(self) -> np.ndarray:
        """Distance (m) from each cell's centre to the nearest point of a solid cell (occupied, or
        unknown just behind an occupied one: what the legs keep off too), by the cell rule of
        ``aroa_bt.perception.footprint``."""
        return clearance_grid(self.solid(), self.map.resolution)

    def occupied_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Mission-frame centres of the cells a leg must keep off: the occupied ones and the unknown
        ones just behind them (``obstacle_thickness``: a wall seen from the front goes on behind
        its face, beside a rover in a doorway, where nothing sees it), and the keepout mask's."""
        if self.keepout is None:
            return self.map.solid_centres(self.p.obstacle_thickness)
        solid = self.solid()
        iy, ix = np.divmod(np.flatnonzero(solid), solid.shape[1])
        ox, oy = self.map.origin
        res = self.map.resolution
        return ox + (ix + 0.5) * res, oy + (iy + 0.5) * res

    def point_clear(self, x: float, y: float, radius: float, occ=None) -> bool:
        """No solid cell reaches within ``radius`` of (x, y)."""
        px, py = self.occupied_points() if occ is None else occ
        return not bool(in_disc(px, py, cell_side(self.map), x, y, radius).any())

    def segment_clear(self, a: tuple[float, float], b: tuple[float, float], radius: float, occ=None,
                      beside_start: bool = True) -> bool:
        """No solid cell reaches within ``radius`` of the segment a-b (the measure of the plan's
        clearance). With ``beside_start`` False the cells within ``radius`` of ``a`` itself are
        left out: where the rover stands now is for the checks of its footprint, not of the way
        ahead."""
        px, py = self.occupied_points() if occ is None else occ
        side = cell_side(self.map)
        if not beside_start and px.size:
            keep = ~in_disc(px, py, side, a[0], a[1], radius)
            px, py = px[keep], py[keep]
        return not bool(near_segment(px, py, side, a, b, radius).any())

    def plan(self, start: tuple[float, float], goal: tuple[float, float]) -> Plan | None:
        """The plan from ``start`` to ``goal``, or None when the map shows no way. A way with
        room to spare (``plan_keep_off`` from obstacles) is taken unless it is much longer than
        the tightest one."""
        nodes = clearance_nodes(self.solid(), self.map.resolution)
        c = (np.ascontiguousarray(nodes[1::2, 1::2]), *clearest_points(nodes))
        r_in = inflation_radius(self.p)
        tight = self._plan(start, goal, c, r_in, r_in)
        if tight is None or self.p.plan_keep_off <= r_in:
            return tight
        roomy = self._plan(start, goal, c, self.p.plan_keep_off, r_in)
        if roomy is not None and roomy.length <= tight.length * 1.25 + 0.3:
            return roomy
        return tight

    def _plan(self, start, goal, clearances: tuple[np.ndarray, np.ndarray, np.ndarray], radius: float,
              r_in: float) -> Plan | None:
        """``clearances``: each cell's centre's clearance, and the clearance and the index (into
        ``CELL_POINTS``) of its square's clearest point."""
        m = self.map
        res = m.resolution
        centre, best, which = clearances
        # Each cell's point of the way: its centre, or where that is within ``radius`` of a solid
        # cell, the clearest point of its square (the middle of a passage an even number of cells
        # wide lies on the cells' sides: through centres alone it was shut by half a cell).
        moved = centre <= radius
        c = np.where(moved, best, centre)
        h, w = c.shape
        s = m.cell_of(*start)
        if s is None:
            return None
        passable = c > radius
        if not passable[s]:
            # The rover stands where it stands: it may leave through the cells of its turning
            # circle that are no nearer an obstacle than its own (it gets no nearer to anything).
            yy, xx = np.ogrid[:h, :w]
            k = turn_radius(self.p) / res
            passable |= (c >= c[s]) & ((yy - s[0]) ** 2 + (xx - s[1]) ** 2 <= k * k)
            passable[s] = True
        g = m.cell_of(*goal)
        if g is not None and not passable[g]:
            return None
        # A way whose corners have no room for their turns is planned again with the stretch where
        # the turns found none shut (``plan_turn_repairs`` times at most); when every way is shut so,
        # the first is taken as it was.
        first: Plan | None = None
        shut = np.zeros((h, w), dtype=bool)
        ox, oy = m.origin
        for _ in range(int(self.p.plan_turn_repairs) + 1 if self.turns else 1):
            way = self._way(s, g, goal, passable & ~shut, c)
            if way is None:
                break
            cells = way
            pts = []
            for iy, ix in cells:
                dy, dx = CELL_POINTS[int(which[iy, ix])] if moved[iy, ix] else (0, 0)
                pts.append((ox + (ix + 0.5 + dx / 2) * res, oy + (iy + 0.5 + dy / 2) * res))
            pts[0] = start
            if g is not None:
                pts[-1] = goal
            corners, stuck = self._simplify(pts, [float(c[cell]) for cell in cells], r_in)
            # A first corner where the rover already stands (within the waypoint radius) is no corner.
            while len(corners) > 2 and math.hypot(corners[1][0] - start[0], corners[1][1] - start[1]) <= self.p.waypoint_radius:
                del corners[1]
            if g is None:
                corners.append(goal)
            length = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(corners, corners[1:]))
            plan = Plan(tuple(corners[1:]), length, g is None)
            if not stuck:
                return plan
            first = first or plan
            for iy, ix in (cells[i] for i in stuck):
                shut[max(0, iy - 1):iy + 2, max(0, ix - 1):ix + 2] = True
            shut[s] = False
            if g is not None:
                shut[g] = False
        return first

    def _way(self, s: tuple[int, int], g: tuple[int, int] | None, goal: tuple[float, float],
             passable: np.ndarray, c: np.ndarray) -> list[tuple[int, int]] | None:
        """The cells from the rover's ``s`` to the goal's ``g`` (or, None, to where the way leaves
        the map for ``goal``) over the ``passable`` ones; None when none reaches it."""
        m = self.map
        res = m.resolution
        h, w = passable.shape
        # Breadth first from the rover over the passable cells (8-connected), by dilation.
        dist = np.full((h, w), -1, dtype=np.int32)
        dist[s] = 0
        reached = np.zeros((h, w), dtype=np.uint8)
        reached[s] = 1
        kernel = np.ones((3, 3), dtype=np.uint8)
        pass8 = passable.astype(np.uint8)
        pass8[s] = 1
        for k in range(1, h * w):
            grown = cv2.dilate(reached, kernel) & pass8 & (1 - reached)
            if not grown.any():
                break
            dist[grown.astype(bool)] = k
            reached |= grown
            if g is not None and reached[g]:
                break
        ox, oy = m.origin
        if g is not None:
            if dist[g] < 0:
                return None
            end = g
        else:
            # The goal is beyond the map: leave it by the reached border cell that is nearest the
            # goal counting the way there.
            border = np.zeros((h, w), dtype=bool)
            border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
            iy, ix = np.nonzero(border & (dist >= 0))
            if iy.size == 0:
                return None
            cx, cy = ox + (ix + 0.5) * res, oy + (iy + 0.5) * res
            total = dist[iy, ix] * res + np.hypot(goal[0] - cx, goal[1] - cy)
            best = int(np.argmin(total))
            end = (int(iy[best]), int(ix[best]))
        return self._descend(dist, c, end)

    @staticmethod
    def _descend(dist: np.ndarray, c: np.ndarray, end: tuple[int, int]) -> list[tuple[int, int]]:
        """Cells from the rover to ``end``, stepping back one wave at a time to the neighbour with
        the most clearance (the path keeps to the middle of a passage)."""
        h, w = dist.shape
        cells = [end]
        iy, ix = end
        while dist[iy, ix] > 0:
            want = dist[iy, ix] - 1
            best, best_c = None, -1.0
            for dy, dx in _NEIGHBOURS:
                ny, nx = iy + dy, ix + dx
                if 0 <= ny < h and 0 <= nx < w and dist[ny, nx] == want and c[ny, nx] > best_c:
                    best, best_c = (ny, nx), float(c[ny, nx])
            iy, ix = best
            cells.append(best)
        cells.reverse()
        return cells

    def _simplify(self, pts: list[tuple[float, float]], clear: list[float],
                  radius: float) -> tuple[list[tuple[float, float]], list[int]]:
        """Straight legs by line of sight: from each corner, on along the path while the leg stays
        clear. A leg keeps as far from obstacles as the path it replaces did (``clear``: each
        point's clearance), up to ``plan_leg_clearance`` more than ``radius``: cutting a corner
        close where there is room leaves nothing for the drift of the pose.

        The rover turns in place at each corner, so the corners are chosen for the turn each
        needs (``_turnable``): the farthest in sight whose turning circle is clear, or else the
        farthest in sight, such that the footprint has room for the turn from the leg it arrives
        on to the next leg (``turn_clear``, where the rover stands on arriving, ``waypoint_radius``
        short, and at the corner itself) and its front stops clear at the corner, searched depth
        first (the turn at the start is the avoidance's, which checks it). Between poles a whole
        turning circle fits nowhere, and the farthest corner in sight was often one with no room
        for its turn: the rover stopped there, blocked. When no choice of corners clears every
        turn, the corners are as they were (the farthest in sight whose circle is clear, else
        the farthest in sight), and the indices of the points where the turns found no room come
        with them (none when every turn is clear)."""
        occ = self.occupied_points()
        r_turn = turn_radius(self.p) + self.p.plan_margin
        # The disc the footprint grown by the margin sweeps (what ``swept_clear`` checks): it
        # reaches farther than the footprint's own turning circle and the margin.
        r_sweep = math.hypot(self.p.robot_width / 2.0 + self.p.plan_margin, self.p.robot_length / 2.0 + self.p.plan_margin)
        cap = radius + self.p.plan_leg_clearance
        last = len(pts) - 1
        sight: dict[int, int] = {}
        circle: dict[int, bool] = {}
        swept: dict[int, bool] = {}

        def in_sight(i: int) -> int:
            """The farthest point the leg from point i reaches."""
            if i not in sight:
                j = i + 1
                keep = min(cap, clear[j])
                while j < last:
                    keep = min(keep, clear[j + 1])
                    # Less a cell: a straight leg passes nearer than the cells of the staircase it replaces.
                    if not self.segment_clear(pts[i], pts[j + 1], max(radius, keep - self.map.resolution), occ):
                        break
                    j += 1
                sight[i] = j
            return sight[i]

        def roomy(k: int) -> bool:
            """Point k's whole turning circle (and the margin) is clear: the corners chosen first."""
            if k not in circle:
                circle[k] = k == last or self.point_clear(*pts[k], r_turn, occ)
            return circle[k]

        def any_turn(k: int) -> bool:
            """Every turn at point k is clear."""
            if k not in swept:
                swept[k] = self.point_clear(*pts[k], r_sweep, occ)
            return swept[k]

        stuck: list[int] = []
        picked, deepest = self._turnable(pts, in_sight, roomy, any_turn, occ) if self.turns else (None, None)
        if picked is not None:
            return [pts[k] for k in picked], []
        if deepest is not None:
            # Where the turns found no room: from the farthest corner reached with room for its
            # turn to the next point with a clear turning circle.
            stuck = list(range(deepest + 1, last))
            stuck = stuck[:next((n for n, k in enumerate(stuck) if roomy(k)), len(stuck))]
        out, i = [0], 0
        while i < last:
            j = in_sight(i)
            k = j
            while k > i and not roomy(k):
                k -= 1
            out.append(j if k == i else k)  # no room to turn anywhere in sight: the farthest in sight
            i = out[-1]
        return [pts[k] for k in out], stuck

    #: The depth-first search for corners whose turns are clear gives up after this many footprint
    #: turns checked (a plan is made at every replan: it must stay quick on the rover's ARM).
    _TURN_CHECKS = 2000

    def _turnable(self, pts, in_sight, roomy, any_turn, occ) -> tuple[list[int] | None, int | None]:
        """Indices of ``pts`` from the first to the last, each corner the farthest in sight (those
        with a clear turning circle first) whose turn from the leg before is clear and where the
        footprint's front stops clear, searched depth first (a corner whose own way on has no
        clear turn is given up for the next nearer); None when there is none, with the farthest
        corner the search reached, or (None, None) when the search ran out of ``_TURN_CHECKS``."""
        p = self.p
        side = cell_side(self.map)
        px, py = occ
        hw, hl = p.robot_width / 2.0 + p.plan_margin, p.robot_length / 2.0 + p.plan_margin
        last = len(pts) - 1
        checks = [0]
        failed: set[tuple[int, int]] = set()  # (i, k): no clear way on from k, arrived from i
        turns: dict[tuple[int | None, int, int], bool] = {}
        reach: dict[tuple[float, float, float], tuple[float, float]] = {}

        def turn_ok(prev: int | None, i: int, k: int) -> bool:
            """Room at point i for the turn from the leg from ``prev`` to the leg to k (at the
            start, ``prev`` None, any turn: where the rover stands is for the avoidance's turn)."""
            if prev is None:
                return True
            if (prev, i, k) not in turns:
                turns[prev, i, k] = turn_at(prev, i, k)
            return turns[prev, i, k]

        def clear_turn(x: float, y: float, h: float, to: tuple[float, float]) -> bool:
            target = bearing_deg(x, y, *to)
            turn = wrap_deg(target - h)
            if (x, y, h) not in reach:  # how far it may turn each way: most turns are refused by that alone
                spend()
                reach[x, y, h] = turn_reach(px, py, side, x, y, h, hw, hl)
            right, left = reach[x, y, h]
            if (turn > right) if turn >= 0 else (-turn > left):
                return False
            spend()
            return turn_clear(px, py, side, x, y, h, target, hw, hl)

        def spend() -> None:
            checks[0] += 1
            if checks[0] > self._TURN_CHECKS:
                raise _OutOfChecks

        def turn_at(prev: int, i: int, k: int) -> bool:
            x, y = pts[i]
            h_in = bearing_deg(*pts[prev], x, y)
            if not any_turn(i) and not clear_turn(x, y, h_in, pts[k]):
                return False
            # Where it stops on arriving, the waypoint radius short along the leg, and turns
            # (a clear circle at the corner does not make that clear).
            ax, ay = advance(x, y, h_in, -p.waypoint_radius)
            return clear_turn(ax, ay, h_in, pts[k])

        def front_clear(i: int, k: int) -> bool:
            """The footprint's front, driven on to corner k from point i, stops clear of every
            cell: the leg's clearance is a disc's at its end, and the front's corners reach past
            it (the corridor the rover stops for reaches there: a leg angled at a wall beside a
            box stopped it short of the corner, again and again)."""
            x, y = pts[k]
            h = bearing_deg(*pts[i], x, y)
            return not bool(in_rectangle(px, py, side, x, y, h, 0.0, hl, hw).any())

        deepest = [0]

        def solve(i: int, prev: int | None) -> list[int] | None:
            deepest[0] = max(deepest[0], i)
            if i == last:
                return [i]
            ahead = range(in_sight(i), i, -1)
            # A corner within the waypoint radius of the one before is reached where the rover
            # stands: it is no corner, and the turn there is the one before's.
            ahead = [k for k in ahead if k == last or math.hypot(pts[k][0] - pts[i][0], pts[k][1] - pts[i][1])
                     > p.waypoint_radius and front_clear(i, k)]
            for k in [k for k in ahead if roomy(k)] + [k for k in ahead if not roomy(k)]:
                if (i, k) in failed or not turn_ok(prev, i, k):
                    continue
                rest = solve(k, i)
                if rest is not None:
                    return [i] + rest
                failed.add((i, k))
            return None

        try:
            return solve(0, None), deepest[0]
        except _OutOfChecks:
            return None, None


class _OutOfChecks(Exception):
    """The corner search used up its footprint checks."""
