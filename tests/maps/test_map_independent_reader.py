"""What ``write_map`` writes, read back by a reader written here from the map_server spec alone
(OpenCV for the image, as Pillow is not a dependency, and PyYAML), not by the project's reader: it
must agree cell by cell with the log-odds grid under the mission's thresholds, and put each cell
where the mission frame has it."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import yaml

from aroa_bt.core.params import Params
from aroa_bt.perception.map_file import write_map


def map_server_load(yaml_file: Path) -> dict:
    """nav_msgs/OccupancyGrid as map_server's loader makes it from a map YAML: ``data`` row-major
    from the bottom-left cell, -1 / 0 / 100, with ``info`` width, height, resolution, origin."""
    meta = yaml.safe_load(yaml_file.read_text())
    image = Path(meta["image"])
    if not image.is_absolute():
        image = yaml_file.parent / image
    img = cv2.imread(str(image), cv2.IMREAD_UNCHANGED)
    assert img is not None and img.dtype == np.uint8
    height, width = img.shape[:2]
    mode = meta.get("mode", "trinary")
    assert mode == "trinary"
    data = [None] * (width * height)
    for y in range(height):
        for x in range(width):
            pixel = img[y, x]
            channels = [int(c) for c in np.atleast_1d(pixel)]
            shade = sum(channels) / len(channels) / 255.0
            occ = shade if meta["negate"] else 1.0 - shade
            if occ > meta["occupied_thresh"]:
                value = 100
            elif occ < meta["free_thresh"]:
                value = 0
            else:
                value = -1
            data[width * (height - y - 1) + x] = value  # image row 0 is the map's top row
    ox, oy, yaw = meta["origin"]
    return {"width": width, "height": height, "resolution": meta["resolution"], "origin": (ox, oy, yaw), "data": data}


def test_an_independent_reader_agrees_cell_by_cell(tmp_path):
    p = Params()
    rng = np.random.default_rng(7)
    rows, cols = 23, 31
    l = rng.uniform(p.map_logodds_min, p.map_logodds_max, (rows, cols)).astype(np.float32)
    l[rng.random((rows, cols)) < 0.3] = 0.0
    origin, res = (-0.62, 1.48), 0.04
    write_map(tmp_path / "office.yaml", l, origin, res, p)

    grid = map_server_load(tmp_path / "office.yaml")
    assert (grid["width"], grid["height"]) == (cols, rows)
    assert grid["resolution"] == res and grid["origin"] == (origin[0], origin[1], 0.0)
    counts = {-1: 0, 0: 0, 100: 0}
    for iy in range(rows):
        for ix in range(cols):
            v = grid["data"][iy * cols + ix]
            expected = 100 if l[iy, ix] >= p.map_occupied else 0 if l[iy, ix] <= p.map_free else -1
            assert v == expected, (ix, iy, float(l[iy, ix]))
            counts[v] += 1
    assert min(counts.values()) > 20  # each kind of cell was checked


def test_the_independent_reader_puts_a_wall_where_the_mission_frame_has_it(tmp_path):
    """A wall at mission y = 1.0 .. 1.1 m, x >= 0 on a map from (-0.5, -0.5): in the OccupancyGrid
    the cells whose centres (origin + (i + 0.5) resolution, as the costmaps place them) are there."""
    res, origin = 0.05, (-0.5, -0.5)
    rows, cols = 40, 30
    l = np.full((rows, cols), -2.0, np.float32)
    cy = origin[1] + (np.arange(rows) + 0.5) * res
    cx = origin[0] + (np.arange(cols) + 0.5) * res
    wall = (cy[:, None] > 1.0) & (cy[:, None] < 1.1) & (cx[None, :] > 0.0)
    l[wall] = 3.0
    write_map(tmp_path / "wall.yaml", l, origin, res)

    grid = map_server_load(tmp_path / "wall.yaml")
    ox, oy, _ = grid["origin"]
    hits = []
    for i, v in enumerate(grid["data"]):
        if v == 100:
            gx, gy = i % grid["width"], i // grid["width"]
            hits.append((ox + (gx + 0.5) * grid["resolution"], oy + (gy + 0.5) * grid["resolution"]))
    assert len(hits) == int(wall.sum()) == 2 * 20
    assert all(1.0 < y < 1.1 and x > 0.0 for x, y in hits)
    assert math.isclose(min(x for x, _ in hits), 0.025) and math.isclose(max(x for x, _ in hits), 0.975)
