"""The map that lasts the mission: the local map's window keeps what it leaves and finds it again."""

from __future__ import annotations

import numpy as np
import pytest

from aroa_bt.core.params import Params
from aroa_bt.drivers.rover import Pose
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.mission_map import TILE, Layer, MissionMap
from aroa_bt.testing.maps import centred_map, occupy

PARAMS = Params(map_decay=0.0)


def test_blocks_round_trip_across_tiles_at_any_corner():
    rng = np.random.default_rng(3)
    m = MissionMap(0.04, {"v": Layer(np.float32, 0.0)})
    ix0, iy0, side = -260, -260, 620
    want = np.zeros((side, side), np.float32)
    written = np.zeros((side, side), bool)
    for _ in range(30):
        ix, iy = (int(v) for v in rng.integers(-200, 200, 2))
        rows, cols = (int(v) for v in rng.integers(1, 150, 2))
        block = rng.normal(size=(rows, cols)).astype(np.float32)
        m.write("v", (ix, iy), block)
        want[iy - iy0:iy - iy0 + rows, ix - ix0:ix - ix0 + cols] = block
        written[iy - iy0:iy - iy0 + rows, ix - ix0:ix - ix0 + cols] = True
    np.testing.assert_array_equal(m.read("v", (ix0, iy0), (side, side)), want)
    ys, xs = np.nonzero(written)
    (ex, ey), (rows, cols) = m.extent()
    assert ex % TILE == 0 and ey % TILE == 0
    assert xs.min() + ix0 >= ex and xs.max() + ix0 < ex + cols
    assert ys.min() + iy0 >= ey and ys.max() + iy0 < ey + rows


def test_unknown_blocks_make_no_tiles():
    m = MissionMap(0.04, {"v": Layer(np.float32, 0.0), "b": Layer(np.bool_, False)})
    m.write("v", (0, 0), np.zeros((300, 300), np.float32))
    assert m.extent() is None and m.nbytes == 0


def test_what_the_window_left_is_there_when_the_rover_comes_back():
    m = centred_map(PARAMS, Pose(0.0, 0.0, 0.0))
    occupy(m, [(0.5, 1.0), (-0.7, -0.3)])
    before = m.logodds.copy()
    origin = m.origin
    # Far enough that the window no longer holds those cells at all, then back.
    for y in np.arange(0.0, 12.01, 0.1):
        m.update(Pose(0.0, float(y), 0.0), None, (), 0.0)
    assert m.cell_of(0.5, 1.0) is None
    for y in np.arange(12.0, -0.01, -0.1):
        m.update(Pose(0.0, float(y), 0.0), None, (), 0.0)
    assert m.origin == origin
    np.testing.assert_array_equal(m.logodds, before)
    assert m.occupied()[m.cell_of(0.5, 1.0)] and m.occupied()[m.cell_of(-0.7, -0.3)]


def test_lasting_holds_the_window_and_what_it_left():
    m = centred_map(PARAMS, Pose(0.0, 0.0, 0.0))
    occupy(m, [(0.1, 0.1)])
    for y in np.arange(0.0, 8.01, 0.1):
        m.update(Pose(0.0, float(y), 0.0), None, (), 0.0)
    occupy(m, [(0.1, 8.1)])  # seen now, only in the window so far
    res = PARAMS.map_resolution
    (ix0, iy0), shape = m.lasting_extent()
    block = m.lasting((ix0, iy0), shape)
    for x, y in ((0.1, 0.1), (0.1, 8.1)):
        ix, iy = int(np.floor(x / res)), int(np.floor(y / res))
        assert block[iy - iy0, ix - ix0] == PARAMS.map_logodds_max
    assert np.count_nonzero(block) == 2


def test_a_loaded_map_is_what_evidence_fades_back_to():
    p = Params(map_decay=1.0)
    m = LocalMap(p)
    res = p.map_resolution
    prior = np.zeros((50, 50), np.float32)
    prior[25, 25] = p.map_logodds_max  # a wall cell at about (0, 0) + 25 cells
    m.load_prior(prior, (0, 0))
    m.update(Pose(1.0, 1.0, 0.0), None, (), 0.0)
    cell = m.cell_of(25.5 * res, 25.5 * res)
    assert m.occupied()[cell]
    # A person's hit elsewhere fades to unknown; the loaded wall, out of view, stays.
    occupy(m, [(1.5, 1.5)], p.map_logodds_max)
    m.update(Pose(1.0, 1.0, 0.0), None, (), 10.0)
    assert m.occupied()[cell]
    assert m.logodds[m.cell_of(1.5, 1.5)] == 0.0


@pytest.mark.parametrize("side", [50.0])
def test_a_large_mission_map_fits_its_memory_budget(side):
    """Every cell of a side x side m mission known, with every layer the local map keeps: at most
    50 MB (issue's budget)."""
    p = Params()
    m = LocalMap(p).lasting_map
    n = int(side / p.map_resolution)
    for name, layer in m.layers.items():
        m.write(name, (0, 0), np.ones((n, n), layer.dtype))
    assert m.nbytes <= 50e6, f"{m.nbytes / 1e6:.1f} MB"


def test_the_views_lasting_snapshot_keeps_what_the_window_left():
    m = centred_map(PARAMS, Pose(0.0, 0.0, 0.0))
    occupy(m, [(0.5, 1.0)])
    for y in np.arange(0.0, 12.01, 0.1):
        m.update(Pose(0.0, float(y), 0.0), None, (), 0.0)
    assert m.cell_of(0.5, 1.0) is None  # the window has left it
    snap = m.lasting_snapshot()
    res = snap.resolution
    assert res == PARAMS.map_resolution
    ix, iy = int((0.5 - snap.origin[0]) / res), int((1.0 - snap.origin[1]) / res)
    assert snap.grid[iy, ix] == 255 and np.count_nonzero(snap.grid == 255) == 1
    assert snap.grid.shape[0] * res >= 12.0  # the whole way
    # Coarser when large: a block shows its occupied cell (a wall stays drawn).
    coarse = m.lasting_snapshot(max_cells=64)
    assert coarse.resolution > res and max(coarse.grid.shape) <= 64
    k = round(coarse.resolution / res)
    cx, cy = int((0.5 - coarse.origin[0]) / (res * k)), int((1.0 - coarse.origin[1]) / (res * k))
    assert coarse.grid[cy, cx] == 255 and np.count_nonzero(coarse.grid == 255) == 1


def test_the_console_draws_the_window_over_the_map_that_lasts():
    from aroa_bt.app.console.wire import shown_map

    m = centred_map(PARAMS, Pose(0.0, 0.0, 0.0))
    occupy(m, [(0.5, 1.0)])
    for y in np.arange(0.0, 8.01, 0.1):
        m.update(Pose(0.0, float(y), 0.0), None, (), 0.0)
    lasting = m.lasting_snapshot()
    occupy(m, [(0.3, 9.02)])  # new since: only in the window
    window = m.snapshot()
    shown = shown_map(window, lasting)
    res = shown.resolution

    def at(x, y):
        return shown.grid[int((y - shown.origin[1]) / res), int((x - shown.origin[0]) / res)]

    assert at(0.5, 1.0) == 255 and at(0.3, 9.02) == 255
    assert shown_map(window, None) is window and shown_map(None, lasting) is lasting
