"""The geometry core against brute force: each vectorised query of ``aroa_bt.perception.footprint``
agrees, cell by cell, with a slow test written another way (polygon overlap by corners and edge
crossings, distances by dense sampling), on random cells, shapes and maps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from aroa_bt.drivers.rover import Pose
from aroa_bt.core.frames import mission_to_rover, rover_to_mission, wrap_deg
from aroa_bt.core.params import Params
from aroa_bt.perception import footprint as fp
from aroa_bt.testing.maps import centred_map, free_box, occupy

P = Params()
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

coord = st.floats(-1.0, 1.0, allow_nan=False)
length = st.floats(0.0, 0.8, allow_nan=False)
heading = st.floats(-180.0, 180.0, allow_nan=False)
side = st.sampled_from([0.0, 0.02, 0.04, 0.1])
# Rectangles that a hair's shrinking leaves rectangles, and offsets from a corner that are none or
# more than a hair (the brute force is asked at a hair's change of the shape either way).
extents = st.floats(0.01, 0.8, allow_nan=False)
half_widths = st.floats(0.01, 0.4, allow_nan=False)
offset = st.one_of(st.just(0.0), st.floats(1e-4, 0.08), st.floats(-0.08, -1e-4))


# ---------------------------------------------------------------------------------- brute force
def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _inside(pt, poly) -> bool:
    """pt in the convex polygon (counter-clockwise or clockwise), boundary included."""
    signs = [_cross(poly[i], poly[(i + 1) % len(poly)], pt) for i in range(len(poly))]
    return all(s >= 0 for s in signs) or all(s <= 0 for s in signs)


def _crosses(a, b, c, d) -> bool:
    """Segments a-b and c-d meet."""
    d1, d2 = _cross(c, d, a), _cross(c, d, b)
    d3, d4 = _cross(a, b, c), _cross(a, b, d)
    return (d1 * d2 <= 0) and (d3 * d4 <= 0) and not (d1 == d2 == 0 and d3 == d4 == 0)


def overlap(poly_a, poly_b) -> bool:
    """Two convex polygons share a point: a corner of one inside the other, or two edges cross."""
    if any(_inside(p, poly_b) for p in poly_a) or any(_inside(q, poly_a) for q in poly_b):
        return True
    return any(_crosses(poly_a[i], poly_a[(i + 1) % len(poly_a)], poly_b[j], poly_b[(j + 1) % len(poly_b)])
               for i in range(len(poly_a)) for j in range(len(poly_b)))


def square(cx, cy, s):
    h = s / 2.0
    if h == 0.0:
        return [(cx, cy)]
    return [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)]


def rectangle(x, y, hdg, f0, f1, hw):
    """The rover-frame rectangle's corners in the mission frame, in order round it."""
    return [rover_to_mission(x, y, hdg, o, f) for o, f in ((-hw, f0), (hw, f0), (hw, f1), (-hw, f1))]


def cell_in_rectangle(cx, cy, s, x, y, hdg, f0, f1, hw) -> bool:
    sq, rect = square(cx, cy, s), rectangle(x, y, hdg, f0, f1, hw)
    if len(sq) == 1:
        return _inside(sq[0], rect)
    return overlap(sq, rect)


def sample_square(cx, cy, s, n=41):
    h = s / 2.0
    g = np.linspace(-h, h, n) if h else np.zeros(1)
    xx, yy = np.meshgrid(cx + g, cy + g)
    return xx.ravel(), yy.ravel()


def robust(check, *variants) -> bool:
    """The brute-force answer, when a hair's change of the shape does not change it."""
    answers = {check(v) for v in variants}
    assume(len(answers) == 1)
    return answers.pop()


# ---------------------------------------------------------------------------------- the primitives
@SETTINGS
@given(cx=coord, cy=coord, s=side, x=coord, y=coord, hdg=heading, f0=st.floats(-0.5, 0.3), extent=extents,
       hw=half_widths)
def test_in_rectangle_is_polygon_overlap(cx, cy, s, x, y, hdg, f0, extent, hw):
    f1 = f0 + extent
    got = bool(fp.in_rectangle(np.array([cx]), np.array([cy]), s, x, y, hdg, f0, f1, hw)[0])
    want = robust(lambda e: cell_in_rectangle(cx, cy, s, x, y, hdg, f0 - e, f1 + e, hw + e), -1e-6, 1e-6)
    assert got == want


@SETTINGS
@given(corner=st.integers(0, 3), ox=offset, oy=offset, s=side, x=coord, y=coord,
       hdg=heading, f0=st.floats(-0.5, 0.3), extent=extents, hw=half_widths)
def test_in_rectangle_is_polygon_overlap_at_the_corners(corner, ox, oy, s, x, y, hdg, f0, extent, hw):
    """Where the rectangle's own axes alone would count a cell its corner does not reach."""
    f1 = f0 + extent
    cx, cy = rectangle(x, y, hdg, f0, f1, hw)[corner]
    cx, cy = cx + ox, cy + oy
    got = bool(fp.in_rectangle(np.array([cx]), np.array([cy]), s, x, y, hdg, f0, f1, hw)[0])
    want = robust(lambda e: cell_in_rectangle(cx, cy, s, x, y, hdg, f0 - e, f1 + e, hw + e), -1e-6, 1e-6)
    assert got == want


@SETTINGS
@given(cx=coord, cy=coord, s=side, x=coord, y=coord, r=st.floats(0.0, 0.6))
def test_in_disc_is_the_nearest_sample_of_the_square(cx, cy, s, x, y, r):
    got = bool(fp.in_disc(np.array([cx]), np.array([cy]), s, x, y, r)[0])
    sx, sy = sample_square(cx, cy, s)
    d = float(np.min(np.hypot(sx - x, sy - y)))
    step = s / 40.0 * math.sqrt(2.0)  # the samples are this near every point of the square
    assume(abs(d - r) > step + 1e-9)
    assert got == (d <= r)


@SETTINGS
@given(cx=coord, cy=coord, s=side, ax=coord, ay=coord, bx=coord, by=coord, r=st.floats(0.0, 0.5))
def test_near_segment_is_the_nearest_sample_pair(cx, cy, s, ax, ay, bx, by, r):
    got = bool(fp.near_segment(np.array([cx]), np.array([cy]), s, (ax, ay), (bx, by), r)[0])
    sx, sy = sample_square(cx, cy, s, 21)
    t = np.linspace(0.0, 1.0, 801)
    px, py = ax + t * (bx - ax), ay + t * (by - ay)
    d = float(np.min(np.hypot(sx[:, None] - px[None, :], sy[:, None] - py[None, :])))
    step = s / 20.0 * math.sqrt(2.0) + math.hypot(bx - ax, by - ay) / 800.0
    assume(abs(d - r) > step + 1e-9)
    assert got == (d <= r)


@settings(max_examples=60, deadline=None)
@given(cells=st.lists(st.tuples(st.integers(0, 11), st.integers(0, 11)), max_size=12),
       res=st.sampled_from([0.02, 0.04, 0.05]))
def test_clearance_grid_is_the_distance_to_the_nearest_square(cells, res):
    solid = np.zeros((12, 12), dtype=bool)
    for iy, ix in cells:
        solid[iy, ix] = True
    got = fp.clearance_grid(solid, res)
    if not solid.any():
        assert np.isinf(got).all()
        return
    yy, xx = np.mgrid[:12, :12]
    sy, sx = np.nonzero(solid)
    h = 0.5
    dx = np.maximum(np.abs(xx[..., None] - sx) - h, 0.0)
    dy = np.maximum(np.abs(yy[..., None] - sy) - h, 0.0)
    want = np.min(np.hypot(dx, dy), axis=-1) * res
    np.testing.assert_allclose(got, want, atol=1e-4)


@settings(max_examples=60, deadline=None)
@given(cells=st.lists(st.tuples(st.integers(0, 11), st.integers(0, 11)), max_size=12),
       res=st.sampled_from([0.02, 0.04, 0.05]))
def test_clearest_points_are_the_farthest_of_each_squares_nine(cells, res):
    """Each cell's clearest point (its centre, a corner or a side middle) against the brute force
    distance of those nine points to every solid square; the centre where it is as far as any."""
    solid = np.zeros((12, 12), dtype=bool)
    for iy, ix in cells:
        solid[iy, ix] = True
    nodes = fp.clearance_nodes(solid, res)
    got, which = fp.clearest_points(nodes)
    np.testing.assert_allclose(fp.clearance_grid(solid, res), nodes[1::2, 1::2], atol=1e-6)
    if not solid.any():
        assert np.isinf(got).all() and (which == 0).all()
        return
    sy, sx = np.nonzero(solid)

    def far(y, x):  # cell units; distance to the nearest solid square
        dx = np.maximum(np.abs(x - sx) - 0.5, 0.0)
        dy = np.maximum(np.abs(y - sy) - 0.5, 0.0)
        return float(np.min(np.hypot(dx, dy))) * res

    for iy in range(12):
        for ix in range(12):
            each = [far(iy + dy / 2, ix + dx / 2) for dy, dx in fp.CELL_POINTS]
            assert got[iy, ix] == pytest.approx(max(each), abs=1e-4)
            k = int(which[iy, ix])
            assert each[k] == pytest.approx(max(each), abs=1e-4)
            if each[0] >= max(each) - 1e-6:
                assert k == 0


@pytest.mark.parametrize("size", [12, 20, 30, 60])
def test_the_same_map_gives_the_same_clearances_to_the_bit_and_exact_ones(size):
    """Call after call (OpenCV 4.6's distance transform, the rover's, differs in the last bit from
    call to call on some sizes), and exact: the root of a whole number of half cells squared."""
    rng = np.random.default_rng(size)
    res = 0.05
    for density in (0.03, 0.05, 0.1):
        solid = rng.random((size, size)) < density
        first = fp.clearance_nodes(solid, res)
        for _ in range(10):
            assert np.array_equal(fp.clearance_nodes(solid, res), first)
        half_cells = first / np.float32(res / 2.0)
        np.testing.assert_allclose(half_cells * half_cells, np.rint(half_cells * half_cells), atol=1e-3)


# ---------------------------------------------------------------------------------- on random maps
def random_map(seed: int, n: int, spread: float = 0.6):
    """A map of the rover at the origin, the floor seen round it, ``n`` random occupied cells."""
    rng = np.random.default_rng(seed)
    m = centred_map(P, Pose(0.0, 0.0, 0.0))
    free_box(m, -1.5, -1.5, 1.5, 1.5)
    pts = rng.uniform(-spread, spread, size=(n, 2))
    occupy(m, [tuple(p) for p in pts])
    return m


maps = st.tuples(st.integers(0, 10_000), st.integers(0, 25))
poses = st.builds(Pose, st.floats(-0.1, 0.1), st.floats(-0.1, 0.1), heading)


def cells_of(m, seen_only=False):
    x, y = m.occupied_centres() if seen_only else m.solid_centres(P.obstacle_thickness)
    return list(zip(x.tolist(), y.tolist()))


@SETTINGS
@given(seed_n=maps, pose=poses, hw=st.floats(0.05, 0.3), extent=st.floats(0.05, 0.8))
def test_corridor_nearest_is_the_nearest_cell_that_reaches_in(seed_n, pose, hw, extent):
    m = random_map(*seed_n)
    s = fp.cell_side(m)
    got = fp.corridor_nearest(m, pose, hw, extent)
    hits = [(cx, cy) for cx, cy in cells_of(m)
            if robust(lambda e: cell_in_rectangle(cx, cy, s, pose.x, pose.y, pose.heading, -e, extent + e, hw + e),
                      -1e-6, 1e-6)]
    if not hits:
        assert got is None
        return
    fwds = [mission_to_rover(cx, cy, pose.x, pose.y, pose.heading)[0] for cx, cy in hits]
    assert got is not None and got[0] == pytest.approx(min(fwds), abs=1e-9)


@SETTINGS
@given(seed_n=maps, pose=poses, turn=st.floats(-180.0, 180.0), margin=st.floats(0.0, 0.04))
def test_swept_clear_is_the_footprint_overlapping_no_cell_at_any_step_of_the_turn(seed_n, pose, turn, margin):
    m = random_map(*seed_n)
    s = fp.cell_side(m)
    target = pose.heading + turn
    got = fp.swept_clear(m, pose.x, pose.y, pose.heading, target, margin)
    hw, hl = P.robot_width / 2 + margin, P.robot_length / 2 + margin
    short = wrap_deg(target - pose.heading)
    steps = np.linspace(0.0, short, max(2, int(abs(short) / 5.0) + 2))

    def hit(e):
        return any(cell_in_rectangle(cx, cy, s, pose.x, pose.y, pose.heading + float(a), -hl - e, hl + e, hw + e)
                   for cx, cy in cells_of(m) for a in steps)

    assert got == (not robust(hit, -1e-6, 1e-6))


@SETTINGS
@given(seed_n=maps, pose=poses, distance=st.floats(0.05, 0.5), margin=st.floats(0.0, 0.04))
def test_room_behind_leaves_the_grown_footprint_clear_of_every_cell_behind(seed_n, pose, distance, margin):
    m = random_map(*seed_n)
    got = fp.room_behind(m, pose, distance, margin)
    assert 0.0 <= got <= distance
    s = fp.cell_side(m)
    rear = P.robot_length / 2
    hw = P.robot_width / 2 + margin
    cells = cells_of(m)

    def swept(d, e):
        """A cell reaches into what the grown footprint sweeps behind its rear backing up d."""
        return any(cell_in_rectangle(cx, cy, s, pose.x, pose.y, pose.heading, -rear - margin - d - e, -rear + e, hw + e)
                   for cx, cy in cells)

    if got > 1e-6:  # backed up by what it reports, it meets nothing
        assert not swept(got - 1e-6, -1e-6)
    if not robust(lambda e: swept(distance, e), -1e-6, 1e-6):
        assert got == distance  # and nothing behind: the whole way
