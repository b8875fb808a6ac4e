"""Correlative scan-to-map matching (Olson, "Real-time correlative scan matching", ICRA 2009).

The map becomes a likelihood field once (:class:`MatchField`): each cell holds
``exp(-d^2 / (2 sigma^2))``, ``d`` the distance (m) from its centre to the nearest occupied cell's
centre, or, given where in each cell its hits fell (``hit_offset``,
``LocalMap.lasting_hit_offset``), to that mean hit point of the nearest occupied cell
(``cv2.distanceTransformWithLabels`` names it): the field's values then say where the face is,
not only which cells it crosses. A pose's score is the sum of the field at the cells of the
scan's points placed at that pose; :meth:`ScanMatcher.match` finds the best pose on a discrete grid around a predicted pose:
whole cells in x and y, ``angle_step`` in heading, within a window (half-widths) given by the
odometry's uncertainty.

Multi-resolution, exactly (Olson's two-level search; Cartographer's branch and bound): the field
is max-pooled into blocks of ``b`` x ``b`` cells at full resolution (``cv2.dilate`` anchored at
the corner), so a block's score bounds from above the score of every translation inside it. The
coarsest blocks are scored for every heading; the best one is followed down to its cells for a
first exact score; then level by level only the blocks whose bound is within ``prune`` of the
best exact score are split. Every pose left out scores at most ``best - prune``: the best pose is
the best of the whole grid (the tests check it against a brute-force search), and the poses left
out carry at most ``exp(-prune / (temperature * n))`` of the best's weight in the covariance.

The covariance is Olson's: the weighted second moments of the poses scored at full resolution,
each weighted by ``exp((score - best) / (temperature * n))`` for ``n`` points, plus the grid's own
quantisation (a uniform over one step). Along a direction where the scan fits equally well (a
corridor along its axis) it spreads over the window: the window's own ``half^2 / 3``, which says
"not constrained here". The best grid pose is then refined below one step by Gauss-Newton on the
bilinearly interpolated field (Hector SLAM's fit), within two steps of it.

Given a mask of where the map knows something (``known``: seen free or occupied, within
``loc_window_max``), only the scan's points that fall there at the predicted pose are matched: a
point on floor nobody has seen is neither for nor against a pose, and scoring it as a miss made
every view that turns into a room not yet seen a failed match (the score is the mean over the
points matched, so it counted them all as misses).

Given the directions each cell was seen from (``seen_from``: ``LocalMap.lasting_seen_from``), the
field is one plane per view sector (``VIEW_SECTORS``): a point scores on the plane of the
direction it is seen from (from it back to the camera), built from the cells seen from within
``VIEW_REACH`` sectors of it (and those whose direction is not known). A thin wall seen from one
room is one line of cells on its near face; seen from the next room its far face lies 8 cm
behind that line, within the field's reach, and was pulled onto it (the rover 8-10 cm off along
its way, in two rooms through a door, and the map then drawn so). The planes are stacked in one
array, each with its own zero border, so a point's plane is a constant added to its cell index.

No loop over points in Python: per heading the points are placed once (``frames.rover_to_mission``)
as flat cell indices; every candidate translation adds one integer to them and sums a gather.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from aroa_bt.core.frames import rover_to_mission, wrap_deg
from aroa_bt.core.params import Params
from aroa_bt.perception.local_map import VIEW_SECTORS, LocalMap, PoseLike, view_sector
from aroa_bt.perception.scan import WideScan

#: A point whose field value at the best pose is at least this (within one sigma of an occupied
#: cell) counts as matched.
MATCHED_LEVEL = math.exp(-0.5)
#: Field values below this are 0 (beyond ~3 sigma: no evidence either way).
FIELD_FLOOR = 0.01
#: Windows of fewer poses than this are scored exhaustively: there the bounds cost more than
#: they save (measured in bench/bench_scan_match.py).
EXHAUSTIVE_BELOW = 2000
#: A point scores on the cells seen from within this many sectors of the direction it is seen
#: from (sectors of 45 deg: every cell seen from within 90 deg of it, none seen from 135 deg or
#: more away, as a thin wall's far face is).
VIEW_REACH = 2


@dataclass(frozen=True)
class MatchWindow:
    """Half-widths of the search around the predicted pose: x, y in m, heading in deg."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class MatchResult:
    """The best pose of a match (mission frame: m, m, deg clockwise from +y).

    ``covariance`` is 3 x 3 over (x m, y m, heading deg). ``score`` is the mean field value of the
    points at the best grid pose (0..1; 1: every point on an occupied cell); ``matched`` the points
    within one sigma of an occupied cell there, of ``points``. ``offset`` is the best grid pose in
    steps from the predicted one (cells x, cells y, heading steps); ``edge`` says, per axis (x,
    y, heading), that it lies on the window's border there (the best may be outside; along a
    direction the scan does not constrain the border is as good as anywhere). ``evaluated``: full-resolution poses scored, of
    ``candidates`` in the window. ``offered``: the scan's points, ``points`` of them where the map
    knows something.
    """

    x: float
    y: float
    heading: float
    covariance: np.ndarray
    score: float
    matched: int
    points: int
    offset: tuple[int, int, int]
    edge: tuple[bool, bool, bool]
    evaluated: int
    candidates: int
    #: The scan's points before those where the map knows nothing were left out (None: unknown).
    offered: int | None = None

    @property
    def at_edge(self) -> bool:
        return any(self.edge)


def scan_points(wide: WideScan, max_range: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """The wide scan's hits as rover-frame points (offset + right, forward; m), those nearer than
    ``max_range`` (from the camera's floor point)."""
    off, fwd = wide.hit_points()
    if math.isfinite(max_range):
        keep = wide.hit_range[np.isfinite(wide.hit_range)] <= max_range
        off, fwd = off[keep], fwd[keep]
    return np.asarray(off, dtype=np.float64), np.asarray(fwd, dtype=np.float64)


class MatchField:
    """The likelihood field of an occupancy grid and its max-pooled levels.

    ``grid[iy, ix]`` has its corner at ``origin + (ix, iy) * resolution`` (as ``LocalMap``). The
    field carries a zero border wide enough for windows up to ``max_window`` (m, cells added on
    every side), so no lookup is ever bounds-checked point by point. With ``seen_from`` (per
    cell, the bits of the view sectors it was seen from; 0: not known) it has one plane per
    sector (``planes``; else one), each ``plane`` values long in the flat arrays.
    """

    def __init__(self, occupied: np.ndarray, origin: tuple[float, float], resolution: float,
                 sigma: float, levels: int = 3, max_window: float = 0.6,
                 known: np.ndarray | None = None, known_reach: float = 0.0,
                 seen_from: np.ndarray | None = None,
                 hit_offset: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        occ = np.asarray(occupied, dtype=bool)
        if occ.ndim != 2:
            raise ValueError("occupied must be a 2-D [iy, ix] grid")
        if levels < 1:
            raise ValueError("levels must be at least 1")
        self.resolution = float(resolution)
        self.sigma = float(sigma)
        #: Block sizes, coarsest first, down to 1 (every level halves the one above).
        self.blocks = tuple(2 ** k for k in range(levels - 1, -1, -1))
        self.max_window_cells = _steps(max_window, self.resolution)
        # The zero border: a window of w cells and a block of b reach w + b cells from a point,
        # and a point that could reach past the array is sent to a cell w inside the corner,
        # whose reach stays in the border.
        self.border = 2 * self.max_window_cells + self.blocks[0] + 2
        b = self.border
        h, w = occ.shape
        self.shape = (h + 2 * b, w + 2 * b)
        self.origin = (float(origin[0]) - b * self.resolution, float(origin[1]) - b * self.resolution)
        self.planes = 1 if seen_from is None else VIEW_SECTORS
        self.plane = self.shape[0] * self.shape[1]
        # The planes one above the other, each inside its own zero border: the border keeps a
        # plane's values, and its blocks' maxima, to itself.
        field = np.zeros((self.planes, *self.shape), np.float32)
        offset = None if hit_offset is None else tuple(np.asarray(a, np.float32) for a in hit_offset)
        seen = None if seen_from is None else np.asarray(seen_from, np.uint8)
        for j in range(self.planes):
            mine = occ
            if seen is not None:
                mask = sum(1 << ((j + d) % VIEW_SECTORS) for d in range(-VIEW_REACH, VIEW_REACH + 1))
                mine = occ & (((seen & mask) != 0) | (seen == 0))
            _likelihood(mine, offset, self.resolution, self.sigma, field[j, b:b + h, b:b + w])
        field = field.reshape(-1, self.shape[1])
        #: Per block size, the field max-pooled over [iy, iy + b) x [ix, ix + b), flattened.
        self.pooled: dict[int, np.ndarray] = {}
        for blk in self.blocks:
            if blk == 1:
                grid = field
            else:
                grid = cv2.dilate(field, np.ones((blk, blk), np.uint8), anchor=(0, 0),
                                  borderType=cv2.BORDER_CONSTANT, borderValue=0)
            self.pooled[blk] = np.ascontiguousarray(grid).reshape(-1)
        #: Flat: the cells within ``known_reach`` of one the map has evidence of (None: all).
        self.known: np.ndarray | None = None
        if known is not None:
            kpad = np.zeros(self.shape, np.uint8)
            kpad[b:b + h, b:b + w] = np.asarray(known, dtype=bool) | occ
            k = _steps(known_reach, self.resolution)
            if k > 0:
                kpad = cv2.dilate(kpad, np.ones((2 * k + 1, 2 * k + 1), np.uint8))
            self.known = kpad.reshape(-1).view(bool)

    @classmethod
    def from_logodds(cls, logodds: np.ndarray, origin: tuple[float, float], resolution: float,
                     params: Params = Params(), standing: np.ndarray | None = None,
                     seen_from: np.ndarray | None = None,
                     hit_offset: tuple[np.ndarray, np.ndarray] | None = None) -> MatchField:
        """The field of the cells at or above ``map_occupied`` (and of ``standing``, the cells
        once occupied and not seen free since, when given), with the localisation parameters.
        Given ``standing``, a scan's points are matched only where the map knows something
        within ``loc_window_max`` (:meth:`known_at`): a point on floor nobody has seen says
        nothing of the pose. Given ``seen_from``, one plane per view sector; given
        ``hit_offset``, the distances are to the occupied cells' mean hit points."""
        p = params
        l = np.asarray(logodds)
        occ = l >= p.map_occupied
        known = None
        if standing is not None:
            occ |= standing
            known = l != 0.0
        return cls(occ, origin, resolution, p.loc_match_sigma, int(p.loc_match_levels),
                   max(p.loc_reloc_window, p.loc_window_max), known, p.loc_window_max, seen_from,
                   hit_offset)

    @classmethod
    def from_map(cls, m: LocalMap, cell0: tuple[int, int], shape: tuple[int, int],
                 params: Params = Params()) -> MatchField:
        """The field of the block of the map that lasts with its corner at mission cell ``cell0``
        (``LocalMap.lasting``): its standing cells, the sides they were seen from and where
        their hits fell."""
        res = m.resolution
        return cls.from_logodds(m.lasting(cell0, shape), (cell0[0] * res, cell0[1] * res), res, params,
                                m.lasting_standing(cell0, shape), m.lasting_seen_from(cell0, shape),
                                m.lasting_hit_offset(cell0, shape))

    def view_offsets(self, theta: np.ndarray) -> np.ndarray:
        """The flat offset of the plane each point scores on, from the direction it is seen
        from (radians, mission frame, from the point to the camera); 0 with one plane."""
        if self.planes == 1:
            return np.zeros(np.shape(theta), np.intp)
        return view_sector(theta).astype(np.intp) * self.plane

    def inside(self, x: float, y: float, margin: float) -> bool:
        """The mission point lies at least ``margin`` (m) inside the grid the field was built from
        (a scan from there, out to ``margin``, falls on it): when not, build the field again
        round the rover."""
        b, res = self.border, self.resolution
        x0, y0 = self.origin[0] + b * res, self.origin[1] + b * res
        x1 = self.origin[0] + (self.shape[1] - b) * res
        y1 = self.origin[1] + (self.shape[0] - b) * res
        return x0 + margin <= x <= x1 - margin and y0 + margin <= y <= y1 - margin

    def known_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether the map knows something near each mission point (all True without a mask;
        False off the array)."""
        ix = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(np.intp)
        iy = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(np.intp)
        h, w = self.shape
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        if self.known is None:
            return inside
        out = np.zeros(ix.shape, bool)
        out[inside] = self.known[iy[inside] * w + ix[inside]]
        return out

    def value_at(self, x: np.ndarray, y: np.ndarray, planes: np.ndarray | int = 0) -> np.ndarray:
        """The field at mission points (0 outside), on the planes at flat offsets ``planes``
        (:meth:`view_offsets`)."""
        ix = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(np.intp)
        iy = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(np.intp)
        h, w = self.shape
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        flat = iy * w + ix + planes
        out = np.zeros(ix.shape, np.float32)
        out[inside] = self.pooled[1][flat[inside]]
        return out


class ScanMatcher:
    """Matches rover-frame points against a :class:`MatchField` (parameters: ``loc_*``)."""

    def __init__(self, params: Params = Params()) -> None:
        self.angle_step = float(params.loc_match_angle_step)
        self.temperature = float(params.loc_match_temperature)
        self.prune_weight = float(params.loc_match_prune_weight)
        #: Gauss-Newton iterations below the grid's steps (0: the best grid pose as it is).
        self.refine_steps = 2

    def match(self, field: MatchField, offset: np.ndarray, forward: np.ndarray, predicted: PoseLike,
              window: MatchWindow, exhaustive: bool = False,
              eye: tuple[float, float] = (0.0, 0.0)) -> MatchResult | None:
        """The best pose of the points (rover frame, m) near ``predicted`` (mission frame), or None
        with no point. ``exhaustive`` scores every pose of the grid at full resolution (the
        baseline the multi-resolution search is measured against; windows of fewer than
        ``EXHAUSTIVE_BELOW`` poses are always scored so). ``eye``: the camera's point the
        points were seen from (rover frame, m), for a field with view planes."""
        off = np.asarray(offset, dtype=np.float64).ravel()
        fwd = np.asarray(forward, dtype=np.float64).ravel()
        offered = off.size
        if field.known is not None:
            # Only the points that fall where the map knows something: those beyond it are new
            # floor, neither for nor against the pose (a view turning into a room not yet seen
            # still fixes the pose by the part it shares with the map).
            keep = field.known_at(*rover_to_mission(predicted.x, predicted.y, predicted.heading, off, fwd))
            off, fwd = off[keep], fwd[keep]
        n = off.size
        if n == 0:
            return None
        # Each point's plane, by the direction back to the camera at the predicted heading (the
        # window turns it by a few degrees; the planes are 45 deg wide and reach 90 deg).
        planes = field.view_offsets(math.radians(predicted.heading)
                                    + np.arctan2(eye[0] - off, eye[1] - fwd))
        res = field.resolution
        # Whole steps covering the window (a half-width of 0.5 m at 0.04 m is 13 cells).
        wx, wy = _steps(window.x, res), _steps(window.y, res)
        wr = _steps(window.heading, self.angle_step)
        if max(wx, wy) > field.max_window_cells:
            raise ValueError(f"window {max(window.x, window.y):g} m is wider than the field's "
                             f"{field.max_window_cells * res:g} m")
        nx, ny, nr = 2 * wx + 1, 2 * wy + 1, 2 * wr + 1
        base = self._place(field, off, fwd, predicted, wx, wy, wr, planes)
        temp = self.temperature * n
        prune = temp * math.log(1.0 / self.prune_weight)
        W = field.shape[1]
        if exhaustive or nx * ny * nr < EXHAUSTIVE_BELOW:
            r, ty, tx = (a.ravel() for a in np.meshgrid(np.arange(nr), np.arange(ny) - wy,
                                                        np.arange(nx) - wx, indexing="ij"))
            fine = (r, ty, tx, _scores(field.pooled[1], base, r, ty * W + tx))
        else:
            fine = self._search(field, base, wx, wy, nr, prune)
        return self._result(field, off, fwd, planes, predicted, fine, (wx, wy, wr), temp, n, offered)

    # ------------------------------------------------------------------ search
    def _place(self, field: MatchField, off, fwd, pose: PoseLike, wx: int, wy: int,
               wr: int, planes: np.ndarray) -> np.ndarray:
        """(headings, points) flat cell indices of the points at the predicted position and every
        heading of the window, on their planes; a point that some translation would take off the
        array goes to the zero corner."""
        res = field.resolution
        h, w = field.shape
        ox, oy = field.origin
        nr = 2 * wr + 1
        mx = np.empty((nr, off.size))
        my = np.empty((nr, off.size))
        for k in range(nr):
            mx[k], my[k] = rover_to_mission(pose.x, pose.y, pose.heading + (k - wr) * self.angle_step,
                                            off, fwd)
        ix = np.floor((mx - ox) / res).astype(np.intp)
        iy = np.floor((my - oy) / res).astype(np.intp)
        reach = field.blocks[0]
        ok = (ix >= wx) & (ix < w - wx - reach) & (iy >= wy) & (iy < h - wy - reach)
        corner = field.max_window_cells * (w + 1)
        return np.where(ok, iy * w + ix + planes, corner)

    def _search(self, field: MatchField, base: np.ndarray, wx: int, wy: int, nr: int,
                prune: float):
        """Branch and bound, level by level: (heading index, ty, tx, score) of every pose scored
        at full resolution."""
        W = field.shape[1]
        b0 = field.blocks[0]
        # The coarsest blocks: every heading, every block of the window.
        cy = np.arange(-wy, wy + 1, b0)
        cx = np.arange(-wx, wx + 1, b0)
        r, ty, tx = (a.ravel() for a in np.meshgrid(np.arange(nr), cy, cx, indexing="ij"))
        ub = _scores(field.pooled[b0], base, r, ty * W + tx)
        # A first exact score: the best block followed down to its cells.
        i = int(np.argmax(ub))
        dr, dty, dtx = _children(r[i:i + 1], ty[i:i + 1], tx[i:i + 1], b0, 1, wx, wy)
        dive = (dr, dty, dtx, _scores(field.pooled[1], base, dr, dty * W + dtx))
        best = float(dive[3].max())
        # Everything else, level by level, outside the block already scored.
        rest = np.ones(r.size, bool)
        rest[i] = False
        r, ty, tx, ub = r[rest], ty[rest], tx[rest], ub[rest]
        blk = b0
        for nxt in field.blocks[1:]:
            keep = ub >= best - prune
            r, ty, tx = _children(r[keep], ty[keep], tx[keep], blk, nxt, wx, wy)
            ub = _scores(field.pooled[nxt], base, r, ty * W + tx)
            blk = nxt
        if blk != 1:  # one level only: the coarsest blocks were the cells' own bounds
            keep = ub >= best - prune
            r, ty, tx = _children(r[keep], ty[keep], tx[keep], blk, 1, wx, wy)
            ub = _scores(field.pooled[1], base, r, ty * W + tx)
        return (np.concatenate([dive[0], r]), np.concatenate([dive[1], ty]),
                np.concatenate([dive[2], tx]), np.concatenate([dive[3], ub]))

    # ------------------------------------------------------------------ result
    def _result(self, field: MatchField, off, fwd, planes: np.ndarray, predicted: PoseLike, fine,
                half, temp: float, n: int, offered: int) -> MatchResult:
        r, ty, tx, s = fine
        wx, wy, wr = half
        res, step = field.resolution, self.angle_step
        k = int(np.argmax(s))
        best = float(s[k])
        br, bty, btx = int(r[k]), int(ty[k]), int(tx[k])
        # Olson's covariance over the poses scored at full resolution.
        wgt = np.exp((s - best) / temp)
        pts = np.stack([tx * res, ty * res, (r - wr) * step], axis=1)
        total = wgt.sum()
        mean = wgt @ pts / total
        d = pts - mean
        cov = (d.T * wgt) @ d / total
        cov += np.diag([res * res / 12.0, res * res / 12.0, step * step / 12.0])
        gx, gy = predicted.x + btx * res, predicted.y + bty * res
        gh = predicted.heading + (br - wr) * step
        # The points at the best grid pose, for the count of matched ones.
        mx, my = rover_to_mission(gx, gy, gh, off, fwd)
        matched = int(np.count_nonzero(field.value_at(mx, my, planes) >= MATCHED_LEVEL))
        x, y, heading = _refine(field, off, fwd, planes, (gx, gy, gh), (res, res, step), self.refine_steps)
        heading = wrap_deg(heading)
        edge = (wx > 0 and abs(btx) == wx, wy > 0 and abs(bty) == wy, wr > 0 and abs(br - wr) == wr)
        return MatchResult(x=float(x), y=float(y), heading=float(heading), covariance=cov,
                           score=best / n, matched=matched, points=n, offset=(btx, bty, br - wr),
                           edge=edge, evaluated=int(s.size),
                           candidates=(2 * wx + 1) * (2 * wy + 1) * (2 * wr + 1), offered=offered)


def _likelihood(occ: np.ndarray, offset: tuple[np.ndarray, np.ndarray] | None, res: float,
                sigma: float, out: np.ndarray) -> None:
    """``exp(-d^2 / (2 sigma^2))`` into ``out`` (zeros, the shape of ``occ``), ``d`` the distance
    from each cell's centre to the nearest occupied cell's centre, or with ``offset`` (x, y, m
    from its centre) to its mean hit point; 0 below FIELD_FLOOR. Only round what is occupied:
    the field is made again as the rover drives (loc_field_refresh)."""
    reach = int(math.ceil(sigma * math.sqrt(-2.0 * math.log(FIELD_FLOOR)) / res)) + 2
    x, y, w, h = cv2.boundingRect(occ.view(np.uint8))
    if w == 0:
        return
    x0, y0 = max(0, x - reach), max(0, y - reach)
    x1, y1 = min(occ.shape[1], x + w + reach), min(occ.shape[0], y + h + reach)
    src = np.where(occ[y0:y1, x0:x1], np.uint8(0), np.uint8(1))
    if offset is None:
        d2 = cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        d2 *= np.float32(res)
        cv2.multiply(d2, d2, dst=d2)
    else:
        dist, labels = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, cv2.DIST_MASK_5,
                                                       labelType=cv2.DIST_LABEL_PIXEL)
        # Labels number the occupied cells in raster order; only the cells the field reaches.
        near = np.flatnonzero(dist.reshape(-1) <= reach)
        cells = np.flatnonzero(src.reshape(-1) == 0)[labels.reshape(-1)[near] - 1]
        cw = src.shape[1]
        ny, nx = np.divmod(near, cw)
        oy, ox = np.divmod(cells, cw)
        ddx = (ox - nx) * res + offset[0][y0:y1, x0:x1].reshape(-1)[cells]
        ddy = (oy - ny) * res + offset[1][y0:y1, x0:x1].reshape(-1)[cells]
        d2 = np.full(src.shape, np.float32(np.inf))
        d2.reshape(-1)[near] = ddx * ddx + ddy * ddy
    cv2.exp(d2 * np.float32(-0.5 / (sigma * sigma)), dst=d2)
    cv2.threshold(d2, FIELD_FLOOR, 0.0, cv2.THRESH_TOZERO, dst=d2)
    out[y0:y1, x0:x1] = d2


def _steps(half: float, step: float) -> int:
    return max(0, int(math.ceil(half / step - 1e-9)))


def _scores(flat: np.ndarray, base: np.ndarray, r: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Sum over the points of ``flat`` at the cells of heading ``r[k]`` shifted by ``shift[k]``."""
    if r.size == 0:
        return np.zeros(0)
    idx = base[r]
    idx += shift[:, None]
    return flat.take(idx).sum(axis=1, dtype=np.float64)


def _children(r, ty, tx, blk: int, sub: int, wx: int, wy: int):
    """The blocks of side ``sub`` inside blocks of side ``blk`` (corners ty, tx) within the window."""
    k = np.arange(0, blk, sub)
    jy, jx = np.meshgrid(k, k, indexing="ij")
    cty = (ty[:, None] + jy.ravel()[None, :]).ravel()
    ctx = (tx[:, None] + jx.ravel()[None, :]).ravel()
    cr = np.repeat(r, k.size * k.size)
    inside = (cty <= wy) & (ctx <= wx)
    return cr[inside], cty[inside], ctx[inside]


def _interpolated(field: MatchField, x: np.ndarray, y: np.ndarray, planes: np.ndarray):
    """The field bilinearly interpolated between cell centres at mission points, on their planes,
    and its gradient (per m): value, d/dx, d/dy (0 off the array)."""
    res = field.resolution
    h, w = field.shape
    u = (x - field.origin[0]) / res - 0.5
    v = (y - field.origin[1]) / res - 0.5
    i0, j0 = np.floor(u).astype(np.intp), np.floor(v).astype(np.intp)
    a, b = u - i0, v - j0
    ok = (i0 >= 0) & (i0 < w - 1) & (j0 >= 0) & (j0 < h - 1)
    k = np.where(ok, j0 * w + i0, 0) + planes
    f = field.pooled[1]
    f00, f10, f01, f11 = f[k], f[k + 1], f[k + w], f[k + w + 1]
    val = (1 - b) * ((1 - a) * f00 + a * f10) + b * ((1 - a) * f01 + a * f11)
    dx = ((1 - b) * (f10 - f00) + b * (f11 - f01)) / res
    dy = ((1 - a) * (f01 - f00) + a * (f11 - f10)) / res
    return val * ok, dx * ok, dy * ok


def _refine(field: MatchField, off, fwd, planes: np.ndarray, start: tuple[float, float, float],
            steps: tuple[float, float, float], iterations: int) -> tuple[float, float, float]:
    """Below the grid's steps: Gauss-Newton on the interpolated field from the best grid pose
    (Hector SLAM's fit: minimise sum (1 - M(p))^2), damped, each move kept within two grid steps
    of the start; the pose of the lowest cost seen is kept."""
    x0 = np.array(start, dtype=float)
    lo, hi = x0 - 2.0 * np.array(steps), x0 + 2.0 * np.array(steps)
    pose, best, best_cost = x0, x0, math.inf
    for i in range(iterations + 1):
        mx, my = rover_to_mission(pose[0], pose[1], pose[2], off, fwd)
        val, gx, gy = _interpolated(field, mx, my, planes)
        res = 1.0 - val
        cost = float(res @ res)
        if cost >= best_cost:
            break
        best, best_cost = pose, cost
        if i == iterations:
            break
        # d p / d heading (deg) for a clockwise heading: (p_y - y, -(p_x - x)) * pi / 180.
        gh = (gx * (my - pose[1]) - gy * (mx - pose[0])) * (math.pi / 180.0)
        J = np.stack([gx, gy, gh], axis=1)
        Hm = J.T @ J
        Hm.flat[::4] *= 1.1  # Levenberg-Marquardt damping
        Hm.flat[::4] += 1e-9
        pose = np.minimum(np.maximum(pose + np.linalg.solve(Hm, J.T @ res), lo), hi)
    return float(best[0]), float(best[1]), float(best[2])
