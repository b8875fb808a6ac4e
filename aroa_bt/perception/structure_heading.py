"""The heading from the lines of the building: walls meet at right angles.

Scan matching against a map built as the rover goes holds the heading only as well as the map
does. The camera looks ahead: after a turn, and at every new stretch of a corridor, it sees
walls the map does not hold yet, folds them in at the heading it has, and from then on agrees
with itself. A gyro that drifts a tenth of a degree a second, or a turn that ends 1.5 deg off,
bends the map, and the matches follow it.

Indoors the walls, and most of what stands along them, run in two directions at right angles.
The direction of the straight runs in one scan, modulo 90 deg, is a measure of the heading that
owes nothing to the map: ``reference`` (the mission-frame direction of the lines, modulo 90)
less the scan's own (rover frame) is the heading, modulo 90; the branch nearest the estimate is
taken. The reference is learnt at the start, while the heading is the one given with the start
pose (before ``loc_structure_learn_turn`` turned and ``loc_structure_learn_distance`` driven),
so rooms at any angle to the mission frame serve. A scan without enough straight runs, or whose
lines do not agree, says nothing; one whose heading lies more than ``loc_structure_gate`` from
the estimate (a table at 30 deg, a room that is not square) is not taken (``PoseFilter``).

Frames and units as ``aroa_bt.core.frames``: rover frame (offset + right, forward), m; headings
in deg, clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aroa_bt.core.frames import wrap_deg
from aroa_bt.core.params import Params

#: Points this far apart at most (m) make a straight run's piece; farther, another surface.
RUN_GAP = 0.35
#: The middle point of a piece lies within this of the line through its ends (m): a corner or
#: the edge of a box is no piece of a line.
RUN_STRAIGHT = 0.015
#: A piece of a straight run is at least this long (m) ...
PIECE_LENGTH = 0.12
#: ... spanning at most this many points (beyond, the points are too far apart to be one surface).
MAX_SPAN = 16
#: Pieces whose direction lies within this of the strongest direction (deg, modulo 90) count.
PEAK_WIDTH = 6.0
#: Histogram bins over the 90 deg period.
BINS = 90


@dataclass(frozen=True)
class Lines:
    """The straight runs of one scan: their direction modulo 90 deg, rover frame, in
    [-45, 45) (0: along the rover's heading, or across it), the total length of the pieces that
    agree with it (m), and the standard deviation of the direction (deg)."""

    direction: float
    length: float
    sigma: float


def scan_lines(offset: np.ndarray, forward: np.ndarray) -> Lines | None:
    """The straight runs of a scan (rover-frame points in bearing order), or None when there
    are none. Each piece runs from a point to the first one at least ``PIECE_LENGTH`` further
    along the same surface (no gap over ``RUN_GAP`` between), with the point halfway on the
    line: near a wall the points lie a centimetre apart, and their noise would turn so short
    a piece any way."""
    off = np.asarray(offset, dtype=np.float64)
    fwd = np.asarray(forward, dtype=np.float64)
    n = off.size
    if n < 3:
        return None
    gap = np.hypot(np.diff(off), np.diff(fwd))
    breaks = np.concatenate([[0], np.cumsum(gap > RUN_GAP)])
    i = np.arange(n)
    end = np.full(n, -1)
    for k in range(2, min(MAX_SPAN, n - 1) + 1):
        j = i[:-k]
        far = np.hypot(off[j + k] - off[j], fwd[j + k] - fwd[j]) >= PIECE_LENGTH
        take = (end[j] < 0) & far & (breaks[j + k] == breaks[j])
        end[j[take]] = j[take] + k
    a = np.flatnonzero(end >= 0)
    if a.size == 0:
        return None
    b = end[a]
    m = (a + b) // 2
    ax, ay, bx, by, mx, my = off[a], fwd[a], off[b], fwd[b], off[m], fwd[m]
    dx, dy = bx - ax, by - ay
    length = np.hypot(dx, dy)
    # Distance of the middle point from the line through the ends: a corner or the edge of a
    # box is no piece of a line.
    off_line = np.abs(dx * (my - ay) - dy * (mx - ax)) / length
    ok = off_line <= RUN_STRAIGHT
    if not ok.any():
        return None
    # Each piece weighs the surface from its first point to the next: overlapping pieces count
    # each stretch of wall once.
    dx, dy, length = dx[ok], dy[ok], gap[a[ok]]
    # Direction in deg, clockwise from forward (as headings), folded to [0, 90).
    theta = np.degrees(np.arctan2(dx, dy)) % 90.0
    hist = np.bincount((theta * (BINS / 90.0)).astype(np.intp) % BINS, weights=length, minlength=BINS)
    # The strongest direction, smoothed over its neighbours (circularly).
    smooth = hist + np.roll(hist, 1) + np.roll(hist, -1)
    peak = (int(np.argmax(smooth)) + 0.5) * (90.0 / BINS)
    dev = (theta - peak + 45.0) % 90.0 - 45.0
    near = np.abs(dev) <= PEAK_WIDTH
    w = length[near]
    total = float(w.sum())
    if total <= 0.0:
        return None
    mean = float(w @ dev[near]) / total
    spread = math.sqrt(max(0.0, float(w @ (dev[near] - mean) ** 2) / total))
    return Lines(direction=wrap90(peak + mean), length=total, sigma=spread)


def wrap90(angle: float) -> float:
    """An angle modulo 90 deg, in [-45, 45)."""
    return (angle + 45.0) % 90.0 - 45.0


class StructureHeading:
    """The lines' mission-frame direction (learnt at the start) and the heading each scan's
    lines then give."""

    def __init__(self, params: Params = Params()) -> None:
        p = params
        self.enabled = p.loc_structure == "on"
        self.min_length = p.loc_structure_min_length
        self.floor = p.loc_structure_sigma
        self.learn_turn = p.loc_structure_learn_turn
        self.learn_distance = p.loc_structure_learn_distance
        #: The lines' direction in the mission frame modulo 90 (deg), None until learnt.
        self.reference: float | None = None
        self._sum = np.zeros(2)  # weighted (cos 4a, sin 4a) of the directions seen while learning
        self._turned = 0.0
        self._driven = 0.0
        self._last: tuple[float, float, float] | None = None

    @property
    def learning(self) -> bool:
        """Still within the start's turn and distance, where the heading is the one given."""
        return self.enabled and self._turned <= self.learn_turn and self._driven <= self.learn_distance

    def moved(self, x: float, y: float, heading: float) -> None:
        """The rover's pose (odometry): counts what it has turned and driven."""
        if self._last is not None:
            lx, ly, lh = self._last
            self._turned += abs(wrap_deg(heading - lh))
            self._driven += math.hypot(x - lx, y - ly)
        self._last = (x, y, heading)
        if self.reference is None and not self.learning and self._sum.any():
            self.reference = wrap90(math.degrees(math.atan2(self._sum[1], self._sum[0])) / 4.0)

    def restart(self) -> None:
        """The heading was given again (a relocalisation, an operator's estimate) and no reference
        was learnt yet: learning starts again from here."""
        if self.reference is None:
            self._sum[:] = 0.0
            self._turned = self._driven = 0.0

    def observe(self, lines: Lines | None, heading: float) -> tuple[float, float] | None:
        """While learning: the scan's lines go into the reference; None. Else the heading (deg)
        the lines say, the branch nearest ``heading`` (the estimate), and its standard deviation;
        None without a reference or with too few lines."""
        if not self.enabled or lines is None or lines.length < self.min_length:
            return None
        if self.reference is None:
            if self.learning:
                a = math.radians(4.0 * wrap90(heading + lines.direction))
                self._sum += lines.length * np.array([math.cos(a), math.sin(a)])
            return None
        measured = heading + wrap90(self.reference - lines.direction - heading)
        # Each piece is some 0.1-0.3 m long: its direction's spread over the pieces' count.
        pieces = max(1.0, lines.length / 0.15)
        sigma = math.hypot(self.floor, lines.sigma / math.sqrt(pieces))
        return wrap_deg(measured), sigma
