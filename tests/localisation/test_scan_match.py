"""The correlative scan matcher on synthetic rooms: offsets recovered, the multi-resolution search
against the exhaustive one and against an independent brute force, the covariance's shape."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from localisation_synth import RES, Room, corridor, living_room

from aroa_bt.core.frames import rover_to_mission
from aroa_bt.core.params import Params
from aroa_bt.perception.scan import WideScan
from aroa_bt.perception.local_map import VIEW_SECTORS
from aroa_bt.perception.scan_match import (
    VIEW_REACH,
    MatchField,
    MatchWindow,
    ScanMatcher,
    scan_points,
)

PARAMS = Params()
ORIGIN = (-3.513, -2.527)  # faces inside cells, not on their borders


def pose(x, y, h):
    return SimpleNamespace(x=x, y=y, heading=h)


@pytest.fixture(scope="module")
def room_field():
    room = living_room()
    occ = room.grid(ORIGIN, (150, 175))
    return room, MatchField(occ, ORIGIN, RES, PARAMS.loc_match_sigma, int(PARAMS.loc_match_levels),
                            max(PARAMS.loc_reloc_window, PARAMS.loc_window_max))


TRUE_POSES = [pose(0.3, -1.2, 20.0), pose(-1.0, -0.5, -60.0), pose(1.5, -1.0, 30.0),
              pose(-0.5, 0.4, 150.0), pose(1.9, 1.5, -170.0)]


@pytest.mark.parametrize("true", TRUE_POSES)
@pytest.mark.parametrize("offset", [(0.12, -0.08, 3.0), (-0.16, 0.04, -4.5), (0.0, 0.15, 1.0)])
def test_known_offsets_are_recovered_within_a_cell(room_field, true, offset):
    room, field = room_field
    rng = np.random.default_rng(1)
    off, fwd = room.cast(true.x, true.y, true.heading, noise=0.01, rng=rng)
    pred = pose(true.x - offset[0], true.y - offset[1], true.heading - offset[2])
    m = ScanMatcher(PARAMS).match(field, off, fwd, pred, MatchWindow(0.2, 0.2, 6.0))
    assert m is not None and not m.at_edge
    assert m.score > 0.8 and m.matched >= 0.8 * m.points
    sd = np.sqrt(np.diag(m.covariance))
    # Within a cell and a degree, or its own three sigma where it says it is less sure.
    for err, s, cell in ((m.x - true.x, sd[0], RES), (m.y - true.y, sd[1], RES), (m.heading - true.heading, sd[2], 1.0)):
        assert abs(err) <= max(cell, 3 * s)
    if sd[0] < PARAMS.loc_constrained_sigma and sd[1] < PARAMS.loc_constrained_sigma:
        assert math.hypot(m.x - true.x, m.y - true.y) <= RES


@pytest.mark.parametrize("true", TRUE_POSES)
def test_grid_offsets_come_back(room_field, true):
    """Truth on the search grid and noise-free points: the truth scores the best (walls a few
    cells thick may tie it with a neighbour) and the pose found is within a cell and a degree."""
    room, field = room_field
    off, fwd = room.cast(true.x, true.y, true.heading)
    matcher = ScanMatcher(PARAMS)
    pred = pose(true.x - 3 * RES, true.y + 2 * RES, true.heading - 4 * matcher.angle_step)
    m = matcher.match(field, off, fwd, pred, MatchWindow(0.2, 0.2, 5.0))
    at_truth = matcher.match(field, off, fwd, true, MatchWindow(0.0, 0.0, 0.0))
    assert at_truth.score == pytest.approx(m.score, abs=1e-6)
    assert abs(m.offset[0] - 3) <= 1 and abs(m.offset[1] + 2) <= 1 and abs(m.offset[2] - 4) <= 2
    assert math.hypot(m.x - true.x, m.y - true.y) <= RES and abs(m.heading - true.heading) <= 1.0


@pytest.mark.parametrize("window", [MatchWindow(0.2, 0.2, 5.0), MatchWindow(0.6, 0.6, 30.0)])
def test_multi_resolution_equals_exhaustive(room_field, window):
    room, field = room_field
    matcher = ScanMatcher(PARAMS)
    for true in TRUE_POSES[:3]:
        off, fwd = room.cast(true.x, true.y, true.heading, noise=0.01, rng=np.random.default_rng(2))
        pred = pose(true.x + 0.07, true.y - 0.05, true.heading + 2.0)
        fast = matcher.match(field, off, fwd, pred, window)
        full = matcher.match(field, off, fwd, pred, window, exhaustive=True)
        assert fast.evaluated < full.evaluated / 3  # the bounds prune most of the window
        assert fast.score == pytest.approx(full.score, abs=1e-9)
        assert fast.offset == full.offset
        # Olson's covariance: what was not scored weighs next to nothing.
        np.testing.assert_allclose(fast.covariance, full.covariance, rtol=0.02, atol=1e-5)


def test_corridor_is_constrained_across_not_along():
    room = corridor(20.0, 1.6)
    origin = (-1.5, -10.5)
    field = MatchField(room.grid(origin, (525, 75)), origin, RES, PARAMS.loc_match_sigma)
    true = pose(0.1, 0.0, 0.0)  # looking along the corridor: both walls, no end in range
    off, fwd = room.cast(true.x, true.y, true.heading, noise=0.01, rng=np.random.default_rng(3))
    assert off.size > 30
    m = ScanMatcher(PARAMS).match(field, off, fwd, pose(0.05, 0.1, 1.0), MatchWindow(0.2, 0.2, 4.0))
    sd = np.sqrt(np.diag(m.covariance))
    assert sd[1] > 0.08  # along the axis: spread over the window (0.2 / sqrt 3 = 0.115)
    assert sd[0] < PARAMS.loc_constrained_sigma  # across: the walls
    assert abs(m.x - true.x) <= RES


def test_no_points_no_match_and_window_bounds(room_field):
    _, field = room_field
    matcher = ScanMatcher(PARAMS)
    assert matcher.match(field, np.zeros(0), np.zeros(0), pose(0, 0, 0), MatchWindow(0.1, 0.1, 2)) is None
    with pytest.raises(ValueError, match="wider than the field"):
        matcher.match(field, np.ones(3), np.ones(3), pose(0, 0, 0), MatchWindow(2.0, 0.1, 2))


def test_inside_says_whether_a_scan_from_there_falls_on_the_grid(room_field):
    _, field = room_field  # the grid spans x -3.513 .. 3.487, y -2.527 .. 3.473
    assert field.inside(0.0, 0.0, 2.5)
    assert not field.inside(0.0, 0.0, 2.6)  # y: 0 - 2.527 is 2.527 from the bottom edge
    assert field.inside(3.4, 3.4, 0.05) and not field.inside(3.5, 0.0, 0.0)


def test_points_far_off_the_map_score_nothing(room_field):
    _, field = room_field
    m = ScanMatcher(PARAMS).match(field, np.array([0.0, 0.5]), np.array([1.0, 1.0]), pose(40.0, 40.0, 0.0),
                                  MatchWindow(0.2, 0.2, 5.0))
    assert m.score == 0.0 and m.matched == 0


def test_scan_points_are_the_wide_scans_hits():
    bearings = np.array([-10.5, -0.5, 0.5, 10.5])
    hit = np.array([2.0, np.inf, 1.0, 5.0])
    wide = WideScan(stamp=0.0, seq=1, origin=(-0.03, -0.10), bearings=bearings, hit_range=hit,
                    free_range=np.minimum(hit, 4.0), near_range=np.full(4, 0.5))
    off, fwd = scan_points(wide, max_range=4.5)
    assert off.size == 2
    b = np.radians([-10.5, 0.5])
    np.testing.assert_allclose(off, -0.03 + np.array([2.0, 1.0]) * np.sin(b))
    np.testing.assert_allclose(fwd, -0.10 + np.array([2.0, 1.0]) * np.cos(b))
    assert scan_points(wide)[0].size == 3


# ---------------------------------------------------------------- against brute force
def brute_force(occ, origin, sigma, off, fwd, pred, wx, wy, wr, step):
    """Every pose of the grid scored on its own: the field from scratch, each point through
    frames.rover_to_mission and a bounds check."""
    h, w = occ.shape
    cy, cx = np.nonzero(occ)
    ys, xs = np.mgrid[0:h, 0:w]
    if cy.size:
        d2 = np.min((xs[..., None] - cx) ** 2 + (ys[..., None] - cy) ** 2, axis=-1) * RES * RES
        field = np.exp(-0.5 * d2 / sigma ** 2)
        field[field < 0.01] = 0.0
    else:
        field = np.zeros(occ.shape)
    best = -1.0
    for r in range(-wr, wr + 1):
        for ty in range(-wy, wy + 1):
            for tx in range(-wx, wx + 1):
                mx, my = rover_to_mission(pred.x + tx * RES, pred.y + ty * RES, pred.heading + r * step, off, fwd)
                ix = np.floor((mx - origin[0]) / RES).astype(int)
                iy = np.floor((my - origin[1]) / RES).astype(int)
                ok = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
                best = max(best, float(field[iy[ok], ix[ok]].sum()))
    return best


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), n_boxes=st.integers(0, 8), levels=st.integers(1, 4),
       wx=st.integers(0, 5), wy=st.integers(0, 5), wr=st.integers(0, 4))
def test_matcher_equals_brute_force_on_random_maps(seed, n_boxes, levels, wx, wy, wr):
    rng = np.random.default_rng(seed)
    origin = (-1.0, -1.0)
    shape = (40, 48)
    room = Room()
    for _ in range(n_boxes):
        x0, y0 = rng.uniform(-1.0, 0.9), rng.uniform(-1.0, 0.5)
        room.box(x0, y0, x0 + rng.uniform(0.02, 0.6), y0 + rng.uniform(0.02, 0.6))
    occ = room.grid(origin, shape)
    occ |= rng.random(shape) < 0.01  # speckle
    field = MatchField(occ, origin, RES, 0.05, levels=levels, max_window=0.25)
    # Points: some from the map's cells (seen from a random pose), some anywhere (clutter).
    true = pose(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.3), rng.uniform(-180, 180))
    cy, cx = np.nonzero(occ)
    k = rng.choice(cy.size, size=min(cy.size, 40), replace=False) if cy.size else np.zeros(0, int)
    px = origin[0] + (cx[k] + rng.uniform(0, 1, k.size)) * RES
    py = origin[1] + (cy[k] + rng.uniform(0, 1, k.size)) * RES
    from aroa_bt.core.frames import mission_to_rover
    fwd, off = mission_to_rover(px, py, true.x, true.y, true.heading)
    off = np.concatenate([off, rng.uniform(-2, 2, 10)])
    fwd = np.concatenate([fwd, rng.uniform(-2, 2, 10)])
    pred = pose(true.x + rng.uniform(-0.1, 0.1), true.y + rng.uniform(-0.1, 0.1), true.heading + rng.uniform(-2, 2))
    matcher = ScanMatcher(PARAMS)
    window = MatchWindow(wx * RES, wy * RES, wr * matcher.angle_step)
    m = matcher.match(field, off, fwd, pred, window)
    want = brute_force(occ, origin, 0.05, off, fwd, pred, wx, wy, wr, matcher.angle_step)
    # Float32 field against float64: equal to a few parts in a million.
    assert m.score * m.points == pytest.approx(want, rel=1e-5, abs=1e-4)
    # The pose reported scores that best too (scored on its own, at the grid pose).
    tx, ty, r = m.offset
    assert brute_force(occ, origin, 0.05, off, fwd,
                       pose(pred.x + tx * RES, pred.y + ty * RES, pred.heading + r * matcher.angle_step),
                       0, 0, 0, matcher.angle_step) == pytest.approx(want, rel=1e-5, abs=1e-4)


def _random_cells_and_sides(rng: np.random.Generator, origin: tuple[float, float], shape: tuple[int, int],
                            n_boxes: int) -> tuple[np.ndarray, np.ndarray]:
    """Occupied cells (boxes and scattered cells) and the view sectors each was seen from (0: none
    known, a fifth of them)."""
    room = Room()
    for _ in range(n_boxes):
        x0, y0 = rng.uniform(-1.0, 0.3), rng.uniform(-1.0, 0.1)
        room.box(x0, y0, x0 + rng.uniform(0.02, 0.5), y0 + rng.uniform(0.02, 0.5))
    occ = room.grid(origin, shape) | (rng.random(shape) < 0.02)
    seen = np.where(rng.random(shape) < 0.2, 0, rng.integers(1, 256, shape)).astype(np.uint8)
    return occ, seen


def _planes(field: MatchField, occ: np.ndarray, seen: np.ndarray):
    """Per view plane: the field on the grid (its border cut off) and the occupied cells it scores
    on (rows, columns): seen from within VIEW_REACH sectors of it, or from no known side."""
    b, (h, w) = field.border, occ.shape
    for j in range(VIEW_SECTORS):
        near = [(j + d) % VIEW_SECTORS for d in range(-VIEW_REACH, VIEW_REACH + 1)]
        mine = occ & ((seen == 0) | np.any([(seen >> k) & 1 for k in near], axis=0).astype(bool))
        got = field.pooled[1][j * field.plane:(j + 1) * field.plane].reshape(field.shape)[b:b + h, b:b + w]
        yield got, np.nonzero(mine)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), n_boxes=st.integers(0, 6))
def test_view_planes_against_brute_force(seed, n_boxes):
    """A field with the sides each cell was seen from: on each view plane, the field at a cell is
    that of the distance to the nearest occupied cell seen from within VIEW_REACH sectors of the
    plane's (or from no known side), computed here from scratch; a point's plane is the sector
    of its direction back to the camera."""
    rng = np.random.default_rng(seed)
    origin, shape, sigma = (-1.0, -1.0), (30, 36), 0.05
    occ, seen = _random_cells_and_sides(rng, origin, shape, n_boxes)
    field = MatchField(occ, origin, RES, sigma, levels=2, max_window=0.1, seen_from=seen)
    assert field.planes == VIEW_SECTORS
    ys, xs = np.mgrid[0:shape[0], 0:shape[1]]
    for got, (cy, cx) in _planes(field, occ, seen):
        want = np.zeros(shape)
        if cy.size:
            d2 = np.min((xs[..., None] - cx) ** 2 + (ys[..., None] - cy) ** 2, axis=-1) * RES * RES
            want = np.exp(-0.5 * d2 / sigma ** 2)
            want[want < 0.01] = 0.0
        assert got == pytest.approx(want, rel=1e-5, abs=1e-6)
    # A point's plane: the sector of the direction from it back to the camera (clockwise from +y).
    theta = rng.uniform(-10.0, 10.0, 50)
    k = field.view_offsets(theta) // field.plane
    centre = k * (2 * math.pi / VIEW_SECTORS)
    assert np.all(np.abs(np.angle(np.exp(1j * (theta - centre)))) <= math.pi / VIEW_SECTORS + 1e-9)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), n_boxes=st.integers(0, 6))
def test_hit_points_against_brute_force(seed, n_boxes):
    """A field with where each cell's hits fell (and the sides it was seen from): on each view
    plane, the field at a cell is that of the distance to the nearest mean hit point of the plane's
    cells. The field takes the cell nearest by centre (cv2's labels, within half a cell of the
    nearest), so its distance is never shorter, and longer by at most that and the two hit
    points' offsets; on an occupied cell of the plane it is its own hit point's."""
    rng = np.random.default_rng(seed)
    origin, shape, sigma = (-1.0, -1.0), (30, 36), 0.05
    occ, seen = _random_cells_and_sides(rng, origin, shape, n_boxes)
    off = (rng.uniform(-0.02, 0.02, shape), rng.uniform(-0.02, 0.02, shape))
    field = MatchField(occ, origin, RES, sigma, levels=2, max_window=0.1, seen_from=seen, hit_offset=off)
    ys, xs = np.mgrid[0:shape[0], 0:shape[1]]
    for got, (cy, cx) in _planes(field, occ, seen):
        if cy.size == 0:
            assert not got.any()
            continue
        hx, hy = (cx + 0.5) * RES + off[0][cy, cx], (cy + 0.5) * RES + off[1][cy, cx]
        d = np.sqrt(np.min(((xs[..., None] + 0.5) * RES - hx) ** 2 + ((ys[..., None] + 0.5) * RES - hy) ** 2, axis=-1))
        hi = np.exp(-0.5 * (d / sigma) ** 2)
        lo = np.exp(-0.5 * ((d + 2 * math.hypot(0.02, 0.02) + RES / 2) / sigma) ** 2)
        assert np.all(got <= hi + 1e-5)
        assert np.all((got >= lo - 1e-5) | (lo < 0.01))
        own = np.exp(-0.5 * (off[0][cy, cx] ** 2 + off[1][cy, cx] ** 2) / sigma ** 2)
        assert got[cy, cx] == pytest.approx(own, rel=1e-5)
