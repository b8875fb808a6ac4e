"""A rolling log-odds evidence grid of the obstacles around the rover, in the mission frame.

The grid (``map_size`` square, ``map_resolution`` cells) is centred on the rover and moves with
it by whole cells, so a cell always stands for the same patch of floor. It is built from:

* every new wide scan: the cells along each bearing bin's ray, from the nearest distance the
  camera measures to how far the view is known free, lose ``map_miss``; the cell of the bin's
  hit gains ``map_hit``. The camera's blind zone (nearer than its minimum range) is never
  cleared by the camera: an obstacle seen while approaching stays there when it comes too near
  to be measured;
* the two front IR rangers, which do see that blind zone: the same along their beams, with a
  weaker ``map_ir_miss`` for the free beam (it sees only at its own height, not what is lower);
  no reading counts as free from ``ir_min_range`` to ``ir_max_range``. A free beam clears
  neither what the camera made solid nor the depth behind any hit (it passes through a cell
  along a line; what fills the rest of it stays); a hit a ranger alone saw, it may clear;
* time: evidence fades towards unknown at ``map_decay`` per second, so a person who walks away
  out of view leaves the map within ``(map_logodds_max - map_occupied) / map_decay`` seconds (in
  view, the free rays clear it within a few frames). That is 100 s by default: long enough that
  a wall seen on the way in is still there when the rover turns or backs up beside it. Where a
  map was loaded (``load_prior``), evidence fades towards the loaded map instead.

The window is the live part of the map that lasts the mission (``mission_map.py``): the cells it
leaves as it moves are kept there, the cells it comes to are read back from there (what was
seen of a room is known again when the rover returns; what is outside the window does not fade),
and ``lasting`` reads any block of it, the window's newest evidence included. The camera sees
farther (``max_range``) than the window reaches: a hit beyond the window goes straight into the
map that lasts, as a hit (its free ray there is not kept), so a wall 4 m off is on the map.

``standing`` (``lasting_standing``) marks the cells that were occupied and have not been seen
free since, however their evidence has faded: what the localisation matches scans against. The
fading is for what moves; a wall the rover has not looked at for two minutes is still there.
``seen_from`` keeps, per cell, the directions (bits of ``VIEW_SECTORS`` sectors) from which the
camera hit it, until it is seen free: the side of a surface that was seen. A thin wall seen from
one room has only that room's face on the map, one cell line; its other face, seen from the next
room 8 cm away, must not be matched onto it (``MatchField``). ``hit_x``, ``hit_y`` keep where in
each cell the camera's first hits fell (their mean from the cell's centre, ``lasting_hit_offset``),
until it is seen free: a face 1 cm inside a cell is there, not at the cell's centre (a wall face
on a cell border was matched 2 cm into the room, and the rover pulled so). ``floor`` marks the
cells seen free and not occupied since; ``remembered`` is the log-odds with both put back where
they faded: what a saved map holds (the room seen at the start of a long mission is still floor
in the map it saves, and the wall beside it still a wall).

One frame never makes a cell occupied (``map_hit < map_occupied``), and two always do: a hit
first forgets that the cell was seen free, so an obstacle that appears where the floor was seen
is in the map as quickly as one seen where nothing was known. The other way round too: two
frames in a row of the camera seeing through a cell forget that it was hit, so where a person
walked is not occupied after two frames and free after three (a moving thing leaves no wall
behind it), except next to a cell that stays solid (the edge of a thin pole a ray sees past). A cell is hit or cleared at
most once per frame, however many rays cross it. The rays are precomputed sample points (half a
cell apart) in the rover frame; per frame they are only rotated, binned and masked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from aroa_bt.core.frames import rover_to_mission
from aroa_bt.core.params import Params
from aroa_bt.perception.mission_map import Layer, MissionMap
from aroa_bt.perception.scan import ObstacleScan, WideScan

#: A cell's snapshot value where nothing is known.
UNKNOWN = 128
#: The directions a cell was seen from are kept as the bits of this many sectors (45 deg each).
VIEW_SECTORS = 8
#: A cell's hit position is the mean of its first this many hits, and then stays: the later ones
#: are folded in at an estimate that may have drifted since, and a running mean moved the map
#: with the estimate (bench_localisation table_laps seed 2: 0.037 -> 0.066 m at waypoints).
HIT_MEMORY = 8


def view_sector(theta: np.ndarray) -> np.ndarray:
    """The sector (0 .. VIEW_SECTORS - 1, centred on multiples of 360 / VIEW_SECTORS deg) of each
    direction ``theta`` (radians, clockwise from +y as the mission frame's headings)."""
    k = np.floor(np.asarray(theta, np.float64) * (VIEW_SECTORS / (2.0 * math.pi)) + 0.5).astype(np.int64)
    return k % VIEW_SECTORS


class PoseLike(Protocol):
    """Mission frame: x right, y forward (m), heading clockwise from +y (deg)."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class MapSnapshot:
    """The map as an image for views and recordings: 0 free ... 128 unknown ... 255 occupied."""

    grid: np.ndarray  # uint8 [iy, ix]
    origin: tuple[float, float]  # mission x, y of the corner of cell [0, 0], m
    resolution: float  # m
    stamp: float


class LocalMap:
    """Rolling evidence grid; ``grid[iy, ix]`` has its centre at
    ``(origin_x + (ix + .5) * res, origin_y + (iy + .5) * res)``."""

    def __init__(self, params: Params = Params()) -> None:
        self.params = params
        self.resolution = float(params.map_resolution)
        n = max(4, int(round(params.map_size / self.resolution)))
        self.shape = (n, n)
        self._l = np.zeros(self.shape, dtype=np.float32)
        # Cells just behind a surface the camera or a ranger hit, as seen from where it looked:
        # an obstacle goes on behind its face (a wall has depth), in front of it it does not.
        self._behind = np.zeros(self.shape, dtype=bool)
        # Cells the camera hit or saw just behind a hit, until it sees them free: an IR ranger's
        # free beam does not clear them (below).
        self._camera_solid = np.zeros(self.shape, dtype=bool)
        # Cells occupied once and not seen free since: what stands, for the localisation, which
        # must not lose a wall that faded out of view (the evidence's decay is for what moves).
        self._standing = np.zeros(self.shape, dtype=bool)
        # Cells seen free and not occupied since: the floor a saved map keeps however it faded.
        self._floor = np.zeros(self.shape, dtype=bool)
        # The sectors (bits) of the directions from which the camera hit each cell, until seen free.
        self._seen_from = np.zeros(self.shape, dtype=np.uint8)
        # The mean of the camera's first hits in each cell (m from its centre) and their count (at
        # most HIT_MEMORY), until seen free.
        self._hit_x = np.zeros(self.shape, dtype=np.float16)
        self._hit_y = np.zeros(self.shape, dtype=np.float16)
        self._hits = np.zeros(self.shape, dtype=np.uint8)
        # Cells the camera's last frame saw through (and did not hit): a second frame in a row
        # that sees through one clears what was hit there (_forget_hits).
        self._seen_free = np.zeros(self.shape, dtype=bool)
        # Where nothing was seen, evidence fades towards this: 0 (unknown), or a loaded map's.
        self._prior = np.zeros(self.shape, dtype=np.float32)
        self._has_prior = False
        self.lasting_map = MissionMap(self.resolution, _LASTING_LAYERS)
        self._cell0: tuple[int, int] | None = None  # integer cell of the corner (x, y)
        self._stamp: float | None = None
        self._seq: int | None = None
        self._upd = np.zeros(n * n, dtype=np.float32)  # per-frame evidence, reused
        self._ring = np.ones((3, 3), np.uint8)
        self._kernels: dict[float, np.ndarray] = {}
        self._centres: tuple[np.ndarray, np.ndarray] | None = None
        self._solid = self._occupied = self._free = None
        res = self.resolution
        p = params
        # Samples of a ray, half a cell apart, out to the map's corners from a rover off centre.
        reach = n * res * math.sqrt(0.5) + p.map_recentre + res
        self._steps = ((np.arange(int(math.ceil(reach / (res / 2)))) + 0.5) * (res / 2)).astype(np.float32)
        side = p.robot_width / 2.0 - p.ir_inset
        self._ir_pos = ((side, p.robot_length / 2.0), (-side, p.robot_length / 2.0))  # right, left
        self._ir_steps = self._steps[self._steps < p.ir_max_range]
        # Samples beyond a hit, half a cell apart, out to the obstacle's unseen depth.
        self._behind_steps = np.arange(1, int(p.obstacle_thickness / (res / 2)) + 1,
                                       dtype=np.float32) * np.float32(res / 2)

    # ------------------------------------------------------------------ geometry
    @property
    def origin(self) -> tuple[float, float]:
        """Mission x, y of the corner of cell [0, 0], m (0, 0 before the first update)."""
        if self._cell0 is None:
            return (0.0, 0.0)
        return (self._cell0[0] * self.resolution, self._cell0[1] * self.resolution)

    @property
    def stamp(self) -> float | None:
        return self._stamp

    def cell_of(self, x: float, y: float) -> tuple[int, int] | None:
        ox, oy = self.origin
        ix, iy = math.floor((x - ox) / self.resolution), math.floor((y - oy) / self.resolution)
        if 0 <= ix < self.shape[1] and 0 <= iy < self.shape[0]:
            return iy, ix
        return None

    def center_of(self, iy: int, ix: int) -> tuple[float, float]:
        ox, oy = self.origin
        return ox + (ix + 0.5) * self.resolution, oy + (iy + 0.5) * self.resolution

    # ------------------------------------------------------------------ reading
    @property
    def logodds(self) -> np.ndarray:
        """The evidence, float32 [iy, ix]: a read-only view (changes with the next update)."""
        v = self._l.view()
        v.flags.writeable = False
        return v

    def occupied(self) -> np.ndarray:
        """bool [iy, ix], read-only (worked out once per update)."""
        if self._occupied is None:
            self._occupied = _read_only(self._l >= self.params.map_occupied)
        return self._occupied

    def free(self) -> np.ndarray:
        """bool [iy, ix], read-only (worked out once per update)."""
        if self._free is None:
            self._free = _read_only(self._l <= self.params.map_free)
        return self._free

    def unknown(self) -> np.ndarray:
        return ~(self.occupied() | self.free())

    def inflated(self, radius_m: float) -> np.ndarray:
        """Occupied dilated by a disc: the cells whose centre is within ``radius_m`` of an
        occupied cell's centre."""
        occ = self.occupied().view(np.uint8)
        if radius_m <= 0:
            return occ.astype(bool)  # a copy: the caller's to change
        kernel = self._kernels.get(radius_m)
        if kernel is None:
            k = int(math.floor(radius_m / self.resolution + 1e-9))
            yy, xx = np.mgrid[-k:k + 1, -k:k + 1]
            kernel = ((xx * xx + yy * yy) * self.resolution ** 2 <= radius_m ** 2 + 1e-12).astype(np.uint8)
            self._kernels[radius_m] = kernel
        out = np.zeros(self.shape, bool)
        x, y, w, h = cv2.boundingRect(occ)
        if w == 0:
            return out
        # Only around what is occupied: a disc kernel costs per cell, and most of the map is not.
        k = kernel.shape[0] // 2
        x0, y0 = max(0, x - k), max(0, y - k)
        x1, y1 = min(self.shape[1], x + w + k), min(self.shape[0], y + h + k)
        roi = cv2.dilate(occ[y0:y1, x0:x1], kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        out[y0:y1, x0:x1] = roi.view(bool)
        return out

    def changed(self) -> None:
        """Forget what was worked out from the evidence since the last update (for code that
        writes the evidence itself, as tests do)."""
        self._centres = self._solid = self._occupied = self._free = None

    def occupied_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Mission x, y of the centres of the occupied cells, m (worked out once per update: every
        query of a tick shares them)."""
        if self._centres is None:
            self._centres = self._occupied_centres()
        return self._centres

    def solid_centres(self, thickness: float) -> tuple[np.ndarray, np.ndarray]:
        """Centres of the occupied cells and of the unknown cells within ``thickness`` of one and
        behind it as it was seen: the camera sees an obstacle's faces, not its depth, and a wall
        seen from the front goes on behind its face (for checks of the footprint beside the
        rover, which nothing sees). In front of a face, where the camera has not yet looked,
        nothing is assumed."""
        self.solid(thickness)
        if self._solid[2] is None:
            self._solid = (thickness, self._solid[1], self._centres_of(self._solid[1]))
        return self._solid[2]

    def solid(self, thickness: float) -> np.ndarray:
        """bool [iy, ix]: the occupied cells and the unknown ones within ``thickness`` of one and
        behind it (``solid_centres``; worked out once per update)."""
        if self._solid is None or self._solid[0] != thickness:
            behind = self.inflated(thickness) & self._behind & ~self.free()
            self._solid = (thickness, self.occupied() | behind, None)
        return self._solid[1]

    def _occupied_centres(self) -> tuple[np.ndarray, np.ndarray]:
        return self._centres_of(self.occupied())

    def _centres_of(self, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # flatnonzero: np.nonzero on a 2-D mask costs ten times as much, every tick.
        return self._centres_of_flat(np.flatnonzero(mask))

    def _centres_of_flat(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mission x, y of the centres of the window's cells at flat indices ``flat``, m."""
        iy, ix = np.divmod(flat, self.shape[1])
        ox, oy = self.origin
        return ox + (ix + 0.5) * self.resolution, oy + (iy + 0.5) * self.resolution

    def snapshot(self) -> MapSnapshot:
        return MapSnapshot(self._grey(self._l), self.origin, self.resolution, float(self._stamp or 0.0))

    def lasting_snapshot(self, max_cells: int = 512) -> MapSnapshot | None:
        """The map that lasts as the rover remembers it (``remembered``: what ``--save-map`` saves)
        as far as it has seen (the window included), for the views: at most
        ``max_cells`` a side, in blocks of k x k cells where it is larger (a block shows its most
        occupied cell where one is occupied, else its most free: a wall stays drawn); None before
        the first update."""
        extent = self.lasting_extent()
        if extent is None:
            return None
        (ix0, iy0), (rows, cols) = extent
        k = max(1, -(-max(rows, cols) // max_cells))
        rows, cols = -(-rows // k) * k, -(-cols // k) * k
        grid = self._grey(self.remembered((ix0, iy0), (rows, cols)))
        if k > 1:
            blocks = grid.reshape(rows // k, k, cols // k, k)
            hi, lo = blocks.max(axis=(1, 3)), blocks.min(axis=(1, 3))
            occ = UNKNOWN + self.params.map_occupied * 127.0 / self.params.map_logodds_max
            grid = np.where(hi >= occ, hi, lo)
        res = self.resolution
        return MapSnapshot(grid, (ix0 * res, iy0 * res), res * k, float(self._stamp or 0.0))

    def _grey(self, l: np.ndarray) -> np.ndarray:
        """Log-odds as the views' grey: 0 free, 128 unknown, 255 occupied."""
        p = self.params
        grid = np.where(l >= 0, UNKNOWN + l * (127.0 / p.map_logodds_max),
                        UNKNOWN - l * (UNKNOWN / p.map_logodds_min))
        return np.clip(grid, 0, 255).astype(np.uint8)

    # ------------------------------------------------------------------ writing
    def update(self, pose: PoseLike, scan: ObstacleScan | None, ir_ranges: tuple[float, ...] = (),
               stamp: float = 0.0, scan_pose: PoseLike | None = None) -> None:
        """Integrates a new scan (its wide scan; a scan already seen is skipped) seen from
        ``scan_pose`` (the pose at the frame's time; ``pose`` when not given), the front IR
        rangers (front-right, front-left; NaN: nothing within ``ir_max_range``; integrated at
        every call, so call once per tick) and the decay up to ``stamp``; moves the map when the
        rover is off its centre."""
        p = self.params
        self.changed()
        if self._stamp is not None and p.map_decay > 0:
            d = np.float32(p.map_decay * max(0.0, stamp - self._stamp))
            if d > 0 and self._has_prior:
                self._l -= np.clip(self._l - self._prior, -d, d)
            elif d > 0:
                self._l -= np.clip(self._l, -d, d)
        self._stamp = float(stamp)
        self._recentre(pose)
        upd = self._upd
        upd.fill(0.0)
        touched = False
        seen_free = None
        if scan is not None and scan.seq != self._seq and scan.wide is not None:
            self._seq = scan.seq
            touched |= self._rays_from_scan(pose if scan_pose is None else scan_pose, scan.wide, upd)
            seen_free = upd < 0  # by the camera (the IR rangers' weaker beams come next)
        if ir_ranges:
            touched |= self._rays_from_ir(pose, ir_ranges, upd)
        if touched:
            flat = self._l.reshape(-1)
            # A hit first forgets that the cell was seen free: something that appears where the
            # floor was is as quickly occupied (two frames) as where nothing was known.
            hit = upd > 0
            np.maximum(flat, 0.0, out=flat, where=hit)
            if seen_free is not None:
                self._forget_hits(flat, seen_free, hit)
            flat += upd
            np.clip(flat, p.map_logodds_min, p.map_logodds_max, out=flat)
            free = self._l <= p.map_free  # once per frame: every layer below clears on it
            self._camera_solid &= ~free
            self._standing |= self._l >= p.map_occupied
            self._standing &= ~free
            self._floor |= free
            self._floor &= self._l < p.map_occupied
            self._seen_from[free] = 0
            self._hits[free] = 0

    def _forget_hits(self, flat: np.ndarray, seen_free: np.ndarray, hit: np.ndarray) -> None:
        """The camera seeing through a cell in two frames in a row forgets that it was hit: where
        a person stood is no longer occupied after two frames, and free after three, not the ten
        a clamped cell takes (the trail of a person who crossed was confirmed a static obstacle).
        One frame never does (as one hit never makes a cell occupied): the edge of the view,
        sweeping past a pole as the rover turns, grazes the cell of the pole's face once. Nor
        next to a cell that stays solid (hit this frame, or occupied and not seen through): a
        ray seeing past a thin pole's edge passes through the cell of that edge."""
        last = self._seen_free.reshape(-1)
        seen = seen_free & last & (flat > 0)
        last[:] = seen_free & ~hit
        if not seen.any():
            return
        stays = hit | ((flat >= self.params.map_occupied) & ~seen)
        near = cv2.dilate(stays.reshape(self.shape).view(np.uint8), self._ring).view(bool).reshape(-1)
        np.minimum(flat, 0.0, out=flat, where=seen & ~near)

    def _recentre(self, pose: PoseLike) -> None:
        n = self.shape[0]
        res = self.resolution
        want = (int(math.floor(pose.x / res)) - n // 2, int(math.floor(pose.y / res)) - n // 2)
        if self._cell0 is None:
            self._cell0 = want
            self._read_window()
            return
        cx, cy = self.center_of(n // 2, n // 2)
        if max(abs(pose.x - cx), abs(pose.y - cy)) <= self.params.map_recentre:
            return
        self._store_window()
        self._cell0 = want
        self._read_window()

    def _window_layers(self) -> dict[str, np.ndarray]:
        return {"logodds": self._l, "behind": self._behind, "camera_solid": self._camera_solid,
                "standing": self._standing, "floor": self._floor, "seen_from": self._seen_from,
                "hit_x": self._hit_x, "hit_y": self._hit_y, "hits": self._hits}

    def _store_window(self) -> None:
        for name, layer in self._window_layers().items():
            self.lasting_map.write(name, self._cell0, layer)

    def _read_window(self) -> None:
        """The window at ``_cell0`` from the map that lasts (unknown where nothing was seen)."""
        for name, layer in self._window_layers().items():
            self.lasting_map.read(name, self._cell0, self.shape, out=layer)
        if self._has_prior:
            self.lasting_map.read("prior", self._cell0, self.shape, out=self._prior)
        self._seen_free.fill(False)  # of the last frame: the cells it saw are elsewhere now

    # ------------------------------------------------------------------ the map that lasts
    def lasting(self, cell0: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
        """Log-odds of the block of the map that lasts with its corner at mission cell
        ``cell0 = (ix, iy)`` (cell ``(ix, iy)`` spans ``[ix * res, (ix + 1) * res)``) and
        ``shape = (rows, cols)``, the window's newest evidence included; float32 [iy, ix]."""
        return self._with_window(self.lasting_map.read("logodds", cell0, shape), cell0, self._l)

    def lasting_standing(self, cell0: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
        """bool block of the map that lasts, as ``lasting``: the cells that were occupied and have
        not been seen free since, however their evidence has faded out of view (a loaded map's
        occupied cells too). What the localisation matches scans against."""
        out = self._with_window(self.lasting_map.read("standing", cell0, shape), cell0, self._standing)
        if self._has_prior:
            out |= self.lasting_map.read("prior", cell0, shape) >= self.params.map_occupied
        return out

    def lasting_seen_from(self, cell0: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
        """uint8 block of the map that lasts, as ``lasting``: per cell, the bits of the sectors
        (``view_sector``) of the directions from the cell to the camera when it was hit, since it
        was last seen free (0: never hit by the camera, or the direction is not known, as on a
        loaded map)."""
        return self._with_window(self.lasting_map.read("seen_from", cell0, shape), cell0, self._seen_from)

    def lasting_hit_offset(self, cell0: tuple[int, int],
                           shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """float32 blocks of the map that lasts, as ``lasting``: per cell, the mean of the camera's
        first ``HIT_MEMORY`` hits in it since it was last seen free, m from the cell's centre in x
        and y (0 where the camera has not hit it, as on a loaded map: its centre)."""
        n = self._with_window(self.lasting_map.read("hits", cell0, shape), cell0, self._hits) > 0
        dx = self._with_window(self.lasting_map.read("hit_x", cell0, shape), cell0, self._hit_x)
        dy = self._with_window(self.lasting_map.read("hit_y", cell0, shape), cell0, self._hit_y)
        return np.where(n, dx, 0.0).astype(np.float32), np.where(n, dy, 0.0).astype(np.float32)

    def remembered(self, cell0: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
        """``lasting`` as the rover remembers it, for a map that is kept (``--save-map``): where the
        evidence has faded, the cells that stand back at ``map_occupied`` and the floor (seen free
        and not occupied since) back at ``map_free``. The fading is for what moves while the rover
        drives; a saved map would otherwise lose the room it saw first and the walls beside it."""
        p = self.params
        l = self.lasting(cell0, shape)
        standing = self.lasting_standing(cell0, shape)
        floor = self._with_window(self.lasting_map.read("floor", cell0, shape), cell0, self._floor)
        np.copyto(l, np.float32(p.map_occupied), where=standing & (l >= 0.0) & (l < p.map_occupied))
        np.copyto(l, np.float32(p.map_free), where=floor & ~standing & (l <= 0.0) & (l > p.map_free))
        return l

    def _with_window(self, block: np.ndarray, cell0: tuple[int, int], layer: np.ndarray) -> np.ndarray:
        """``block`` (of the map that lasts, corner at mission cell ``cell0``) with the window's
        newest ``layer`` over the cells they share."""
        if self._cell0 is not None:
            wx, wy = self._cell0[0] - cell0[0], self._cell0[1] - cell0[1]
            n = self.shape[0]
            y0, y1 = max(0, wy), min(block.shape[0], wy + n)
            x0, x1 = max(0, wx), min(block.shape[1], wx + n)
            if y0 < y1 and x0 < x1:
                block[y0:y1, x0:x1] = layer[y0 - wy:y1 - wy, x0 - wx:x1 - wx]
        return block

    def lasting_extent(self) -> tuple[tuple[int, int], tuple[int, int]] | None:
        """``((ix0, iy0), (rows, cols))`` of a block holding all the map that lasts has seen,
        the window included; None before the first update."""
        ext = self.lasting_map.extent()
        if self._cell0 is None:
            return ext
        n = self.shape[0]
        if ext is None:
            return self._cell0, self.shape
        (ix0, iy0), (rows, cols) = ext
        x0, y0 = min(ix0, self._cell0[0]), min(iy0, self._cell0[1])
        x1, y1 = max(ix0 + cols, self._cell0[0] + n), max(iy0 + rows, self._cell0[1] + n)
        return (x0, y0), (y1 - y0, x1 - x0)

    def load_prior(self, logodds: np.ndarray, cell0: tuple[int, int]) -> None:
        """Starts from a loaded map: ``logodds`` float [iy, ix] with its corner at mission cell
        ``cell0``, at this map's resolution. It is both the evidence to start from and what
        evidence fades back to."""
        block = np.asarray(logodds, np.float32)
        self.lasting_map.write("prior", cell0, block)
        self.lasting_map.write("logodds", cell0, block)
        self._has_prior = True
        if self._cell0 is not None:
            self._read_window()
        self.changed()

    def _cells(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat cell index of mission points and which of them lie in the map."""
        ox, oy = self.origin
        inv = 1.0 / self.resolution
        fx = (x - np.float32(ox)) * np.float32(inv)
        fy = (y - np.float32(oy)) * np.float32(inv)
        n = self.shape[0]
        inside = (fx >= 0) & (fx < n) & (fy >= 0) & (fy < n)
        return fy.astype(np.intp) * n + fx.astype(np.intp), inside

    def _rays_from_scan(self, pose: PoseLike, wide: WideScan, upd: np.ndarray) -> bool:
        p = self.params
        h = math.radians(pose.heading)
        ox, oy = wide.origin  # the camera's floor point in the rover frame
        x0, y0 = rover_to_mission(pose.x, pose.y, pose.heading, ox, oy)
        theta = np.radians(wide.free_bearings()) + h
        st, ct = np.sin(theta).astype(np.float32), np.cos(theta).astype(np.float32)
        steps = self._steps
        x = np.float32(x0) + np.multiply.outer(st, steps)
        y = np.float32(y0) + np.multiply.outer(ct, steps)
        idx, inside = self._cells(x, y)
        # Known free from the nearest measurable distance up to the free range.
        clear = inside
        clear &= steps[None, :] >= wide.near_range.astype(np.float32)[:, None]
        clear &= steps[None, :] < wide.free_range.astype(np.float32)[:, None]
        upd[idx[clear]] = -p.map_miss
        hit = np.isfinite(wide.hit_range)
        if hit.any():
            r = wide.hit_range[hit]
            theta_hit = np.radians(wide.hit_bearings()[hit]) + h  # a hit lies at its own bearing in the bin
            sh, ch = np.sin(theta_hit).astype(np.float32), np.cos(theta_hit).astype(np.float32)
            hx = np.float32(x0) + (sh * r).astype(np.float32)
            hy = np.float32(y0) + (ch * r).astype(np.float32)
            hidx, hin = self._cells(hx, hy)
            upd[hidx[hin]] = p.map_hit
            self._camera_solid.reshape(-1)[hidx[hin]] = True
            # Seen from the camera: the direction back along the ray.
            bits = np.left_shift(1, view_sector(theta_hit + math.pi)).astype(np.uint8)
            np.bitwise_or.at(self._seen_from.reshape(-1), hidx[hin], bits[hin])
            cells, which = np.unique(hidx[hin], return_inverse=True)
            cx, cy = self._centres_of_flat(cells)
            which = which.ravel()
            hits, hit_x, hit_y = (a.reshape(-1) for a in (self._hits, self._hit_x, self._hit_y))
            hits[cells], hit_x[cells], hit_y[cells] = _hit_means(
                hits[cells], hit_x[cells], hit_y[cells], which, hx[hin] - cx[which], hy[hin] - cy[which])
            if not hin.all():
                self._far_hits(hx[~hin], hy[~hin], bits[~hin])
            self._mark_behind(np.float32(x0), np.float32(y0), sh, ch, r.astype(np.float32),
                              self._camera_solid)
        return True

    def _far_hits(self, x: np.ndarray, y: np.ndarray, seen_from: np.ndarray) -> None:
        """Hits beyond the window (the camera sees farther than the window reaches) go to the map
        that lasts, as a hit in the window would, with the sectors they were seen from
        (``seen_from``, bits per hit): a wall 4 m off is there to match against when the rover
        looks at it again. Only hits: the free rays beyond the window are not kept."""
        p = self.params
        cells, which = np.unique((np.floor(x / self.resolution).astype(np.int64) << 32)
                                 + np.floor(y / self.resolution).astype(np.int64) + (1 << 31),
                                 return_inverse=True)
        ix, iy = cells >> 32, (cells & 0xFFFFFFFF) - (1 << 31)
        which = which.ravel()
        bits = np.zeros(cells.size, np.uint8)
        np.bitwise_or.at(bits, which, seen_from)
        res = self.resolution
        dx, dy = x - (ix[which] + 0.5) * res, y - (iy[which] + 0.5) * res
        hit, top = np.float32(p.map_hit), np.float32(p.map_logodds_max)

        def gain(cells: dict[str, np.ndarray], at: np.ndarray) -> dict[str, np.ndarray]:
            l = np.minimum(np.maximum(cells["logodds"], 0.0) + hit, top)
            mine = np.isin(which, at)  # this tile's hits, numbered as its cells
            n, mx, my = _hit_means(cells["hits"], cells["hit_x"], cells["hit_y"],
                                   np.searchsorted(at, which[mine]), dx[mine], dy[mine])
            return {"logodds": l, "camera_solid": np.ones_like(cells["camera_solid"]),
                    "standing": cells["standing"] | (l >= p.map_occupied),
                    "floor": cells["floor"] & (l < p.map_occupied),
                    "seen_from": cells["seen_from"] | bits[at], "hits": n, "hit_x": mx, "hit_y": my}

        self.lasting_map.update_cells(ix, iy, gain)

    def _mark_behind(self, x0, y0, st: np.ndarray, ct: np.ndarray, r: np.ndarray,
                     also: np.ndarray | None = None) -> None:
        """Flags the cells up to ``obstacle_thickness`` beyond each hit along its ray (in ``also``
        too, when given)."""
        depth = self._behind_steps
        if not depth.size:
            return
        reach = r[:, None] + depth[None, :]
        idx, inside = self._cells(x0 + st[:, None] * reach, y0 + ct[:, None] * reach)
        self._behind.reshape(-1)[idx[inside]] = True
        if also is not None:
            also.reshape(-1)[idx[inside]] = True

    def _rays_from_ir(self, pose: PoseLike, ranges: tuple[float, ...], upd: np.ndarray) -> bool:
        p = self.params
        h = math.radians(pose.heading)
        s, c = math.sin(h), math.cos(h)
        done = False
        flat_l = self._l.reshape(-1)
        for (off, fwd), r in zip(self._ir_pos, ranges[:2]):
            x0, y0 = rover_to_mission(pose.x, pose.y, pose.heading, off, fwd)
            r = float(r)
            seen = not (math.isnan(r) or r > p.ir_max_range)
            reach = max(r, p.ir_min_range) if seen else p.ir_max_range
            steps = self._ir_steps
            steps = steps[(steps >= p.ir_min_range) & (steps < reach)]
            if steps.size:
                idx, inside = self._cells(np.float32(x0) + np.float32(s) * steps,
                                          np.float32(y0) + np.float32(c) * steps)
                free_idx = idx[inside]
                # A cell the camera or the other ranger hit this frame stays hit. What the camera
                # made solid stays solid, and so does the depth behind any hit: the beam is a line
                # through a 4 cm cell, and a door jamb's corner beside it is still there when it
                # passes by. What a ranger alone saw (its hit), a ranger may clear.
                occupied = flat_l[free_idx] >= p.map_occupied
                keep = ((upd[free_idx] <= 0) & ~self._camera_solid.reshape(-1)[free_idx]
                        & ~(self._behind.reshape(-1)[free_idx] & ~occupied))
                upd[free_idx[keep]] = np.minimum(upd[free_idx[keep]], -p.map_ir_miss)
            if seen:
                idx, inside = self._cells(np.array([x0 + reach * s], np.float32),
                                          np.array([y0 + reach * c], np.float32))
                upd[idx[inside]] = p.map_hit
                self._mark_behind(np.float32(x0), np.float32(y0), np.array([s], np.float32),
                                  np.array([c], np.float32), np.array([reach], np.float32))
            done = True
        return done


def _hit_means(n: np.ndarray, mx: np.ndarray, my: np.ndarray, which: np.ndarray, dx: np.ndarray,
               dy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells' hit counts and mean positions (``n``, ``mx``, ``my``) with new hits at ``(dx, dy)``
    in cell ``which`` of them: the mean of the first HIT_MEMORY hits (those of one frame
    together), then as it was."""
    cnt = np.bincount(which, minlength=n.size)
    sx = np.bincount(which, weights=dx, minlength=n.size)
    sy = np.bincount(which, weights=dy, minlength=n.size)
    old = n.astype(np.float64)
    total = np.maximum(old + cnt, 1.0)
    frozen = old >= HIT_MEMORY
    new_x = np.where(frozen, mx, (old * mx + sx) / total)
    new_y = np.where(frozen, my, (old * my + sy) / total)
    return np.minimum(old + cnt, HIT_MEMORY).astype(np.uint8), new_x.astype(mx.dtype), new_y.astype(my.dtype)


#: What the map that lasts keeps of each cell (the last frame's seen-through cells are not kept).
_LASTING_LAYERS = {"logodds": Layer(np.float32, 0.0), "behind": Layer(np.bool_, False),
                   "camera_solid": Layer(np.bool_, False), "prior": Layer(np.float32, 0.0),
                   "standing": Layer(np.bool_, False), "floor": Layer(np.bool_, False),
                   "seen_from": Layer(np.uint8, 0), "hit_x": Layer(np.float16, 0.0),
                   "hit_y": Layer(np.float16, 0.0), "hits": Layer(np.uint8, 0)}


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a
