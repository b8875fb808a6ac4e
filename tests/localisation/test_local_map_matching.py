"""The pieces as the executive joins them: wide scans into the rolling ``LocalMap``, its log-odds
into a ``MatchField`` (same corner, same cells), the next wide scan's hits (``scan_points``)
matched on it round a wrong pose."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from localisation_synth import RES, Room, living_room, wide_scan

from aroa_bt.core.params import Params
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.pose_filter import TRACKING, PoseFilter
from aroa_bt.perception.scan import ObstacleScan
from aroa_bt.perception.scan_match import MatchField, MatchWindow, ScanMatcher, scan_points


def obstacle_scan(wide) -> ObstacleScan:
    return ObstacleScan(stamp=wide.stamp, seq=wide.seq, column_offsets=np.zeros(1), column_nearest=np.full(1, np.inf),
                        valid_fraction=1.0, blind=False, wide=wide)


def test_a_scan_matches_the_local_map_it_helped_build():
    params = Params(map_size=10.0, map_decay=0.0)
    room = living_room()
    rng = np.random.default_rng(4)
    local = LocalMap(params)
    # The rover turns on the spot, then drives a little: the map of what it saw.
    seq = 0
    poses = [SimpleNamespace(x=0.0, y=-1.0, heading=h) for h in range(-180, 180, 6)]
    poses += [SimpleNamespace(x=0.02 * k, y=-1.0, heading=60.0) for k in range(20)]
    for p in poses:
        seq += 1
        w = wide_scan(room, p.x, p.y, p.heading, seq * 0.2, seq, noise=0.01, rng=rng)
        local.update(p, obstacle_scan(w), (), seq * 0.2)
    assert local.occupied().sum() > 300
    field = MatchField.from_logodds(local.logodds, local.origin, local.resolution, params)
    assert field.inside(0.4, -1.0, params.max_range)
    # A new view from a pose the map has not been built at, matched round a wrong guess.
    true = SimpleNamespace(x=0.5, y=-0.9, heading=40.0)
    off, fwd = scan_points(wide_scan(room, true.x, true.y, true.heading, 99.0, 999, noise=0.01, rng=rng),
                           params.max_range)
    guess = SimpleNamespace(x=0.58, y=-0.97, heading=43.0)
    filt = PoseFilter(guess, params.with_overrides(loc_start_sigma=0.05, loc_start_heading_sigma=2.0))
    m = ScanMatcher(params).match(field, off, fwd, guess, filt.search_window())
    assert m.score > 0.8
    assert math.hypot(m.x - true.x, m.y - true.y) < params.map_resolution
    assert abs(m.heading - true.heading) < 1.0
    out = filt.update(m)
    assert out.kind in ("accepted", "partial") and filt.state == TRACKING
    assert math.hypot(filt.pose.x - true.x, filt.pose.y - true.y) < params.map_resolution


# ---------------------------------------------------------------- the sides seen
def mapped(room, poses, params, rng=None, noise=0.0, frames=2) -> LocalMap:
    """The map of the room seen from each pose ``frames`` times (two hits make a cell occupied)."""
    local = LocalMap(params)
    seq = 0
    for p in poses:
        for _ in range(frames):
            seq += 1
            w = wide_scan(room, p.x, p.y, p.heading, seq * 0.1, seq, noise=noise, rng=rng)
            local.update(p, obstacle_scan(w), (), seq * 0.1)
    return local


def whole(local: LocalMap) -> tuple[tuple[int, int], tuple[int, int]]:
    (ix0, iy0), shape = local.lasting_extent()
    return (ix0, iy0), shape


@pytest.mark.parametrize("map_size", [10.0, 2.0])  # 2 m: the wall lies beyond the window (far hits)
def test_a_cell_keeps_the_sides_it_was_seen_from_until_seen_free(map_size):
    params = Params(map_size=map_size, map_decay=0.0)
    wall = Room().box(-1.5, 1.0, 1.5, 1.1)
    poses = [SimpleNamespace(x=0.0, y=-1.0, heading=h) for h in (-20.0, 0.0, 20.0)]
    local = mapped(wall, poses, params)
    cell0, shape = whole(local)
    occ = local.lasting_standing(cell0, shape)
    seen = local.lasting_seen_from(cell0, shape)
    assert occ.sum() > 40
    # Seen from the south: the directions back to the camera lie within 55 deg (the half view and
    # the turn) of 180 deg (clockwise from +y), sectors 3 to 5 of 45 deg; a cell seen from both
    # sides of the rover's axis has both.
    assert np.all(seen[occ] != 0) and not np.any(seen[occ] & ~np.uint8(0b111000))
    assert np.any(seen[occ] & 0b001000) and np.any(seen[occ] & 0b100000)
    if map_size < 4.0:
        return  # far hits are kept, their free rays are not: only the window is seen free
    # The wall taken away and seen through: its cells are free and forget the sides.
    for k in range(3):
        w = wide_scan(Room().box(-1.5, 3.0, 1.5, 3.1), 0.0, -1.0, 0.0, 10.0 + k, 100 + k)
        local.update(poses[1], obstacle_scan(w), (), 10.0 + k)
    free = local.lasting(cell0, shape) <= params.map_free
    assert free[occ].mean() > 0.5
    assert not local.lasting_seen_from(cell0, shape)[free].any()


@pytest.mark.parametrize("true", [SimpleNamespace(x=4.0, y=0.0, heading=-110.0),
                                  SimpleNamespace(x=3.8, y=0.3, heading=-115.0),
                                  SimpleNamespace(x=4.2, y=-0.2, heading=-105.0)])
def test_a_thin_wall_seen_from_its_far_side_is_not_matched_onto_its_near_face(true):
    """A 0.1 m partition mapped from the west: seen from the east its east face lies 10 cm from the
    west face the map has, within the field's reach. It must not pull the rover west (matched
    on the near face it did, by 5-6 cm here, 8-10 cm in the two-rooms bench); a pillar's east
    face, mapped from the east, holds x."""
    params = Params(map_size=10.0, map_decay=0.0)
    room = Room().walls(-2.0, -1.5, 5.5, 1.5).box(0.0, -0.6, 0.1, 0.6).box(2.0, -1.2, 2.3, -0.8)
    west = [SimpleNamespace(x=-1.5, y=y, heading=h) for y in (-0.8, 0.8) for h in (60.0, 90.0, 120.0)]
    # From the east the partition is beyond the camera's range: the map has its west face only.
    east = [SimpleNamespace(x=5.0, y=-1.0, heading=h) for h in (-60.0, -90.0, -120.0)]
    local = mapped(room, west + east, params, rng=np.random.default_rng(2), noise=0.003)
    cell0, shape = whole(local)
    field = MatchField.from_map(local, cell0, shape, params)
    w = wide_scan(room, true.x, true.y, true.heading, 99.0, 999, noise=0.003, rng=np.random.default_rng(7))
    off, fwd = scan_points(w, params.max_range)
    m = ScanMatcher(params).match(field, off, fwd, true, MatchWindow(0.2, 0.2, 4.0), eye=w.origin)
    assert abs(m.x - true.x) < RES



# ---------------------------------------------------------------- where the hits fell
@pytest.mark.parametrize("map_size", [10.0, 2.0])  # 2 m: the wall lies beyond the window (far hits)
@pytest.mark.parametrize("face", [1.013, 1.0, 1.035])
def test_a_cell_keeps_where_its_hits_fell(map_size, face):
    """A face 1.3 cm inside a cell (or on a cell border, or 0.5 cm from the next) is there in the
    map, not at the cells' centres: the mean of the hits from each cell's centre."""
    params = Params(map_size=map_size, map_decay=0.0)
    wall = Room().box(-1.0, face, 1.0, face + 0.1)
    poses = [SimpleNamespace(x=0.1 * k, y=-0.8, heading=2.0 * k) for k in range(-3, 4)]
    local = mapped(wall, poses, params, rng=np.random.default_rng(5), noise=0.002)
    cell0, shape = whole(local)
    occ = local.lasting_standing(cell0, shape)
    dx, dy = local.lasting_hit_offset(cell0, shape)
    iy, ix = np.nonzero(occ)
    assert iy.size > 30
    hit_y = (cell0[1] + iy + 0.5) * RES + dy[iy, ix]
    # On the face within the noise, where the cells' centres are up to half a cell off it.
    assert np.median(np.abs(hit_y - face)) < 0.002
    assert np.all(np.abs(hit_y - face) < 0.008)
    assert np.all(np.abs(dx[iy, ix]) <= RES / 2 + 1e-3)


@pytest.mark.parametrize("map_size", [10.0, 2.0])
def test_later_hits_do_not_move_where_a_cell_was_seen(map_size):
    """Hits folded in at a pose 3 cm off (the estimate drifted) do not move the cells' hit points
    once they are made of HIT_MEMORY hits: a running mean moved the map with the estimate."""
    params = Params(map_size=map_size, map_decay=0.0)
    wall = Room().box(-1.0, 1.013, 1.0, 1.113)  # the face 1.3 cm inside its cells: one row of them
    poses = [SimpleNamespace(x=0.1 * k, y=-0.8, heading=2.0 * k) for k in range(-3, 4)]
    local = mapped(wall, poses, params, rng=np.random.default_rng(5), noise=0.002, frames=8)
    cell0, shape = whole(local)
    occ = local.lasting_standing(cell0, shape)
    dx, dy = local.lasting_hit_offset(cell0, shape)
    for k in range(4):
        w = wide_scan(wall, 0.0, -0.8, 0.0, 50.0 + k, 500 + k, noise=0.002, rng=np.random.default_rng(k))
        local.update(SimpleNamespace(x=0.0, y=-0.77, heading=0.0), obstacle_scan(w), (), 50.0 + k)
    dx2, dy2 = local.lasting_hit_offset(cell0, shape)
    again = local.lasting_standing(cell0, shape) & occ
    assert again.sum() > 20
    assert np.array_equal(dy2[again], dy[again]) and np.array_equal(dx2[again], dx[again])
