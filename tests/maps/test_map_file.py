"""Maps written and read in the ROS map_server format: round trips, the frame (row 0 of the image is
the top of the map, the origin the lower-left corner), every load mode of map_io, and the log-odds
the mission map is loaded with."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from aroa_bt.core.params import Params
from aroa_bt.perception.map_file import (SHADE_FREE, SHADE_OCCUPIED, SHADE_UNKNOWN, MapFileContents, image_path_for,
                                         read_map, read_pgm, write_map, write_pgm)

P = Params()


def classes(l: np.ndarray, p: Params = P) -> np.ndarray:
    """-1 / 0 / 100 of each log-odds cell, as the mission's thresholds make them."""
    out = np.full(l.shape, -1, np.int8)
    out[l <= p.map_free] = 0
    out[l >= p.map_occupied] = 100
    return out


def random_log_odds(rng: np.random.Generator, rows: int, cols: int) -> np.ndarray:
    l = rng.uniform(P.map_logodds_min, P.map_logodds_max, (rows, cols)).astype(np.float32)
    l[rng.random((rows, cols)) < 0.2] = 0.0  # never seen
    # Exactly on the thresholds: occupied at map_occupied, free at map_free.
    l[0, 0], l[-1, -1] = P.map_occupied, P.map_free
    return l


def write_yaml(path, **keys) -> None:
    base = {"image": "m.pgm", "mode": "trinary", "resolution": 0.05, "origin": "[0.0, 0.0, 0.0]", "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196}
    base.update(keys)
    path.write_text("".join(f"{k}: {v}\n" for k, v in base.items() if v is not None))


def test_round_trip_keeps_every_cell_the_origin_and_the_resolution(tmp_path):
    l = random_log_odds(np.random.default_rng(1), 37, 52)  # not square: rows and columns cannot swap
    out = tmp_path / "office.yaml"
    image = write_map(out, l, (-3.2, -1.56), 0.04, P)
    assert image == tmp_path / "office.pgm" == image_path_for(out)
    m = read_map(out)
    assert m.shape == (37, 52) and m.origin == (-3.2, -1.56) and m.resolution == 0.04
    assert m.mode == "trinary" and m.path == out and m.image == image
    np.testing.assert_array_equal(m.occupancy, classes(l))
    # Back to log-odds: the same cells occupied, free and unknown under the same thresholds.
    np.testing.assert_array_equal(classes(m.log_odds(P)), classes(l))
    assert m.log_odds(P).dtype == np.float32


@settings(max_examples=30, deadline=None)
@given(rows=st.integers(1, 40), cols=st.integers(1, 40), seed=st.integers(0, 2**32 - 1),
       ox=st.floats(-50, 50), oy=st.floats(-50, 50), res=st.sampled_from([0.01, 0.025, 0.04, 0.05, 0.1]))
def test_round_trip_property(tmp_path_factory, rows, cols, seed, ox, oy, res):
    l = random_log_odds(np.random.default_rng(seed), rows, cols)
    out = tmp_path_factory.mktemp("m") / "m.yaml"
    write_map(out, l, (ox, oy), res, P)
    m = read_map(out)
    assert m.origin == (ox, oy) and m.resolution == res  # written in digits that read back exactly
    np.testing.assert_array_equal(m.occupancy, classes(l))


def test_the_mission_thresholds_decide_the_cells(tmp_path):
    l = np.array([[-0.5, 0.5, 1.5]], np.float32)
    strict = dataclasses.replace(P, map_occupied=2.0, map_free=-1.0)
    loose = dataclasses.replace(P, map_occupied=0.4, map_free=-0.4)
    for p, expected in ((strict, [-1, -1, -1]), (loose, [0, 100, 100])):
        write_map(tmp_path / "t.yaml", l, (0, 0), 0.05, p)
        assert read_map(tmp_path / "t.yaml").occupancy.tolist() == [expected]


def test_nan_is_unknown(tmp_path):
    l = np.array([[np.nan, 3.0, -2.0]], np.float32)
    write_map(tmp_path / "n.yaml", l, (0, 0), 0.05)
    assert read_map(tmp_path / "n.yaml").occupancy.tolist() == [[-1, 100, 0]]


def test_row_zero_of_the_image_is_the_top_of_the_map(tmp_path):
    """A wall along the map's top (largest y) is the image's first row; the corner cell [0, 0] (at
    the origin) is the image's bottom-left pixel."""
    l = np.full((4, 5), -2.0, np.float32)
    l[3, :] = 3.0  # iy = 3: the top
    l[0, 0] = 0.0  # the origin's cell: unknown
    write_map(tmp_path / "w.yaml", l, (1.0, 2.0), 0.1)
    img, maxval = read_pgm(tmp_path / "w.pgm")
    assert maxval == 255 and img.shape == (4, 5)
    assert (img[0] == SHADE_OCCUPIED).all()
    assert img[3, 0] == SHADE_UNKNOWN and (img[1:3] == SHADE_FREE).all()


def test_written_yaml_is_what_map_saver_writes(tmp_path):
    write_map(tmp_path / "office.yaml", np.zeros((2, 2), np.float32), (-1e-17, 2.5), 0.05)
    text = (tmp_path / "office.yaml").read_text()
    assert text.splitlines() == ["image: office.pgm", "mode: trinary", "resolution: 0.05",
                                 "origin: [-0.00000000000000001, 2.5, 0.0]", "negate: 0",
                                 "occupied_thresh: 0.65", "free_thresh: 0.196"]
    assert (tmp_path / "office.pgm").read_bytes().startswith(b"P5\n")


def test_an_image_name_yaml_would_misread_is_quoted(tmp_path):
    out = tmp_path / "a: b #1.yaml"
    write_map(out, np.full((2, 3), 3.0, np.float32), (0, 0), 0.05)
    assert "image: \"a: b #1.pgm\"" in out.read_text()
    assert (read_map(out).occupancy == 100).all()


def test_the_save_path_is_checked_before_the_mission(tmp_path):
    from aroa_bt.core.errors import InputError
    from aroa_bt.perception.map_file import check_map_path

    assert check_map_path(tmp_path / "office.yaml") == tmp_path / "office.yaml"
    with pytest.raises(InputError, match="cannot write the map \\(--save-map\\) here: a map is a YAML file"):
        check_map_path(tmp_path / "office")
    (tmp_path / "taken.pgm").mkdir()  # the image's name is a folder
    with pytest.raises(InputError, match="taken.pgm: cannot write the map \\(--save-map\\)'s image here: it is a folder"):
        check_map_path(tmp_path / "taken.yaml")
    assert not (tmp_path / "office.yaml").exists()  # checking writes nothing


def test_writing_wants_a_yaml_name(tmp_path):
    from aroa_bt.core.errors import InputError

    with pytest.raises(InputError, match="cannot write the map here: a map is a YAML file and an image beside it, "
                                         "expected a name ending .yaml"):
        write_map(tmp_path / "office.pgm", np.zeros((2, 2), np.float32), (0, 0), 0.05)
    with pytest.raises(InputError, match="cannot write the map here: the folder .* does not exist"):
        write_map(tmp_path / "no" / "office.yaml", np.zeros((2, 2), np.float32), (0, 0), 0.05)
    with pytest.raises(ValueError, match="finite origin"):
        write_map(tmp_path / "o.yaml", np.zeros((2, 2), np.float32), (np.nan, 0), 0.05)
    with pytest.raises(ValueError, match="resolution"):
        write_map(tmp_path / "o.yaml", np.zeros((2, 2), np.float32), (0, 0), 0.0)
    assert not list(tmp_path.iterdir())  # nothing half-written


# -- reading maps other tools wrote: every mode of map_io ------------------------------------------


def test_a_hand_made_trinary_map_with_shades_between(tmp_path):
    # Shades near the thresholds: occ = 1 - v/255 against 0.65 and 0.196 (strictly above / below).
    row = np.array([[0, 89, 90, 205, 206, 254, 255]], np.uint8)  # occ: 1, .651, .647, .196, .192, .004, 0
    cv2.imwrite(str(tmp_path / "m.pgm"), row)
    write_yaml(tmp_path / "m.yaml")
    assert read_map(tmp_path / "m.yaml").occupancy.tolist() == [[100, 100, -1, -1, 0, 0, 0]]


def test_a_shade_exactly_on_a_threshold_is_unknown(tmp_path):
    # map_io: occupied strictly above occupied_thresh, free strictly below free_thresh. With negate
    # occ = v / 255, exactly 0.2 for 51 and 0.8 for 204.
    write_pgm(tmp_path / "m.pgm", np.array([[50, 51, 204, 205]], np.uint8))
    write_yaml(tmp_path / "m.yaml", negate=1, free_thresh=0.2, occupied_thresh=0.8)
    assert read_map(tmp_path / "m.yaml").occupancy.tolist() == [[0, -1, -1, 100]]


def test_negate_swaps_black_and_white(tmp_path):
    write_pgm(tmp_path / "m.pgm", np.array([[0, 205, 255]], np.uint8))
    write_yaml(tmp_path / "m.yaml", negate=1)
    assert read_map(tmp_path / "m.yaml").occupancy.tolist() == [[0, 100, 100]]
    write_yaml(tmp_path / "m.yaml", negate="true")  # yaml-cpp reads a bool too
    assert read_map(tmp_path / "m.yaml").occupancy.tolist() == [[0, 100, 100]]


def test_scale_mode_maps_between_the_thresholds_and_transparent_is_unknown(tmp_path):
    # occ = 1 - v/255; between free 0.2 and occupied 0.8: rint(100 (occ - 0.2) / 0.6).
    grey = np.array([[255, 204, 153, 102, 51, 0]], np.uint8)  # occ 0, .2, .4, .6, .8, 1
    bgra = np.dstack([grey, grey, grey, np.array([[255, 255, 255, 255, 255, 128]], np.uint8)])
    cv2.imwrite(str(tmp_path / "m.png"), bgra)
    write_yaml(tmp_path / "m.yaml", image="m.png", mode="scale", occupied_thresh=0.8, free_thresh=0.2)
    m = read_map(tmp_path / "m.yaml")
    assert m.occupancy.tolist() == [[0, 0, 33, 67, 100, -1]]
    l = m.log_odds(P)
    assert l[0, 0] == P.map_logodds_min and l[0, 4] == P.map_logodds_max and l[0, 5] == 0.0
    assert l[0, 2] == pytest.approx(np.log(0.33 / 0.67)) and l[0, 3] == pytest.approx(np.log(0.67 / 0.33))


def test_raw_mode_keeps_the_pixel_value(tmp_path):
    write_pgm(tmp_path / "m.pgm", np.array([[0, 1, 50, 100, 101, 255]], np.uint8))
    write_yaml(tmp_path / "m.yaml", mode="raw")
    assert read_map(tmp_path / "m.yaml").occupancy.tolist() == [[0, 1, 50, 100, -1, -1]]


def test_a_colour_png_is_read_as_the_mean_of_its_channels(tmp_path):
    bgr = np.array([[[0, 0, 0], [255, 255, 255], [0, 255, 255], [255, 0, 0]]], np.uint8)  # occ 1, 0, 1/3, 2/3
    cv2.imwrite(str(tmp_path / "m.png"), bgr)
    write_yaml(tmp_path / "m.yaml", image="m.png")
    assert read_map(tmp_path / "m.yaml").occupancy.tolist() == [[100, 0, -1, 100]]


def test_trinary_averages_alpha_in_as_map_io_does(tmp_path):
    # White but half transparent: shade (1 + 1 + 1 + 0.5) / 4 = 0.875, occ 0.125 < 0.196: free.
    # Black and transparent: shade 0, occ 1: occupied.
    bgra = np.array([[[255, 255, 255, 128], [0, 0, 0, 0]]], np.uint8)
    cv2.imwrite(str(tmp_path / "m.png"), bgra)
    write_yaml(tmp_path / "m.yaml", image="m.png")
    assert read_map(tmp_path / "m.yaml").occupancy.tolist() == [[0, 100]]


def test_a_16_bit_pgm_and_an_absolute_image_path(tmp_path):
    img = np.array([[0, 65535, 13107 * 4]], np.uint16)  # occ 1, 0, 0.2
    cv2.imwrite(str(tmp_path / "m16.pgm"), img)
    (tmp_path / "sub").mkdir()
    write_yaml(tmp_path / "sub" / "m.yaml", image=str(tmp_path / "m16.pgm"))
    assert read_map(tmp_path / "sub" / "m.yaml").occupancy.tolist() == [[100, 0, -1]]


def test_pgm_comments_and_a_small_maxval(tmp_path):
    (tmp_path / "m.pgm").write_bytes(b"P5\n# made by hand\n3 # width\n1\n# maxval\n100\n" + bytes([0, 100, 80]))
    write_yaml(tmp_path / "m.yaml")
    assert read_map(tmp_path / "m.yaml").occupancy.tolist() == [[100, 0, -1]]  # occ 1, 0, 0.2


def test_mode_left_out_is_trinary(tmp_path):
    write_pgm(tmp_path / "m.pgm", np.array([[0, 205, 254]], np.uint8))
    write_yaml(tmp_path / "m.yaml", mode=None)
    m = read_map(tmp_path / "m.yaml")
    assert m.mode == "trinary" and m.occupancy.tolist() == [[100, -1, 0]]


# -- onto the mission frame's cell grid ----------------------------------------------------------


def contents(occ, origin=(0.0, 0.0), res=0.04) -> MapFileContents:
    from pathlib import Path

    return MapFileContents(np.asarray(occ, np.int8), origin, res, Path("m.yaml"), Path("m.pgm"), "trinary")


def test_on_grid_at_the_same_resolution_is_the_map_itself():
    rng = np.random.default_rng(3)
    occ = rng.choice(np.array([-1, 0, 100], np.int8), (9, 13))
    m = contents(occ, origin=(-3.2, 1.2), res=0.04)
    block, cell0 = m.on_grid(P, 0.04)
    assert cell0 == (-80, 30)
    np.testing.assert_array_equal(block, m.log_odds(P))


def test_on_grid_coarser_keeps_every_obstacle_and_nothing_freer():
    occ = np.zeros((4, 4), np.int8)
    occ[0, 0] = 100  # one occupied cell among free ones
    occ[3, 3] = -1  # one unknown among free ones
    block, cell0 = contents(occ, res=0.02).on_grid(P, 0.04)
    assert cell0 == (0, 0) and block.shape == (2, 2)
    assert classes(block).tolist() == [[100, 0], [0, -1]]


def test_on_grid_finer_and_off_the_grid():
    occ = np.array([[100, 0]], np.int8)  # two cells of 0.1 m from x = 0.05
    block, cell0 = contents(occ, origin=(0.05, 0.0), res=0.1).on_grid(P, 0.05)
    assert cell0 == (1, 0) and block.shape == (2, 4)
    assert classes(block).tolist() == [[100, 100, 0, 0]] * 2
    # The default grid is map_resolution's.
    block, cell0 = contents(occ, origin=(0.0, 0.0), res=0.08).on_grid(P)
    assert cell0 == (0, 0) and block.shape == (2, 4)


def brute_force_on_grid(m: MapFileContents, r: float) -> tuple[np.ndarray, tuple[int, int]]:
    """``on_grid`` cell by cell, as its docstring says it."""
    src = m.log_odds(P)
    rows, cols = src.shape
    ox, oy, res = m.origin[0], m.origin[1], m.resolution
    if abs(res - r) <= 1e-9 * r and abs(ox / r - round(ox / r)) <= 1e-6 and abs(oy / r - round(oy / r)) <= 1e-6:
        # An origin on the grid within a float's slip (1e-10 m above a line) is on it: the block
        # as it is, not one more row for the slip.
        return src.astype(np.float32), (int(round(ox / r)), int(round(oy / r)))
    ix0, iy0 = int(np.floor(ox / r + 1e-9)), int(np.floor(oy / r + 1e-9))
    ix1, iy1 = int(np.ceil((ox + cols * res) / r - 1e-9)), int(np.ceil((oy + rows * res) / r - 1e-9))
    cx, cy = ox + (np.arange(cols) + 0.5) * res, oy + (np.arange(rows) + 0.5) * res
    out = np.zeros((iy1 - iy0, ix1 - ix0), np.float32)
    for gy in range(iy1 - iy0):
        for gx in range(ix1 - ix0):
            x0, y0 = (ix0 + gx) * r, (iy0 + gy) * r
            inx = np.flatnonzero((cx >= x0 - 1e-9 * r) & (cx < x0 + r - 1e-9 * r))
            iny = np.flatnonzero((cy >= y0 - 1e-9 * r) & (cy < y0 + r - 1e-9 * r))
            if len(inx) and len(iny):
                out[gy, gx] = src[np.ix_(iny, inx)].max()
                continue
            # The centre of cell ix is at (ix + 0.5) r.
            sx = int(np.floor(((ix0 + gx + 0.5) * r - ox) / res))
            sy = int(np.floor(((iy0 + gy + 0.5) * r - oy) / res))
            out[gy, gx] = src[sy, sx] if 0 <= sx < cols and 0 <= sy < rows else 0.0
    return out, (ix0, iy0)


@settings(max_examples=40, deadline=None)
@given(rows=st.integers(1, 12), cols=st.integers(1, 12), seed=st.integers(0, 2**32 - 1),
       ox=st.floats(-3, 3), oy=st.floats(-3, 3), res=st.sampled_from([0.02, 0.025, 0.04, 0.05, 0.1]),
       r=st.sampled_from([0.02, 0.03, 0.04, 0.05, 0.08]))
def test_on_grid_against_brute_force(rows, cols, seed, ox, oy, res, r):
    occ = np.random.default_rng(seed).choice(np.array([-1, 0, 30, 70, 100], np.int8), (rows, cols))
    m = contents(occ, origin=(ox, oy), res=res)
    block, cell0 = m.on_grid(P, r)
    expected, cell0_expected = brute_force_on_grid(m, r)
    assert cell0 == cell0_expected
    np.testing.assert_array_equal(block, expected)
