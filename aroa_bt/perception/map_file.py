"""Maps in the ROS map_server format: an image (PGM P5, 8-bit, as map_saver writes it; any image
OpenCV reads, as map_server reads PNG too) and a YAML file naming it::

    image: office.pgm          # relative to the YAML's folder, or absolute
    mode: trinary              # trinary | scale | raw (trinary when absent)
    resolution: 0.04           # m per pixel
    origin: [-3.2, -1.6, 0.0]  # x, y (m) and yaw (rad) of the lower-left pixel's outer corner
    negate: 0
    occupied_thresh: 0.65
    free_thresh: 0.196

Read as nav2's map_io does: a pixel's shade s (0 black .. 1 white; the mean of its colour
channels, and in trinary mode its alpha too) is an occupancy ``occ = 1 - s`` (``s`` with
negate); ``occ > occupied_thresh`` is occupied (100), ``occ < free_thresh`` free (0), else
unknown (-1) in trinary mode or ``rint(100 (occ - free) / (occupied - free))`` in scale mode (a
pixel not opaque is unknown there); raw mode keeps ``round(255 s)`` when it is 0..100. Row 0 of
the image is the top of the map (largest y).

Written as map_saver writes trinary maps: occupied 0, free 254, unknown 205. Which cells are which
is decided here from the log-odds grid with the mission's own thresholds (``map_occupied``,
``map_free``). The YAML's thresholds only have to keep the three shades apart for whoever reads
the file: ROS 1 map_saver's 0.65 and 0.196 do (205 reads as occ = 0.196078, not below 0.196:
unknown). nav2's saver writes free_thresh 0.25, which would make the unknown shade read as free.

Frames: ROS's map frame is x east, y north, z up; the mission frame (``aroa_bt.core.frames``) is
x right, y forward, z up. Both are right-handed with the same axes on the floor, so map x is
mission x and map y is mission y, and the origin is the mission x, y of the corner of cell [0, 0],
as in ``LocalMap``. Only a heading would differ (ROS yaw counter-clockwise from +x in radians,
the mission's heading clockwise from +y in degrees), and no heading is needed: the grids here
are never turned, so the origin's yaw is written 0 and a map turned by a yaw is refused.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import read_yaml
from aroa_bt.core.outputs import check_output_path
from aroa_bt.core.params import Params

MODES = ("trinary", "scale", "raw")
#: Cell values of a ROS OccupancyGrid.
OCCUPIED, FREE, UNKNOWN = 100, 0, -1
#: The shades map_saver writes a trinary map with.
SHADE_OCCUPIED, SHADE_FREE, SHADE_UNKNOWN = 0, 254, 205
#: The thresholds written with a trinary map (ROS 1 map_saver's; the module docstring says why).
WRITTEN_OCCUPIED_THRESH, WRITTEN_FREE_THRESH = 0.65, 0.196
#: The largest origin yaw taken as none, rad (a float written by another tool).
YAW_TOLERANCE = 1e-6
#: The keys a map YAML must have (``mode`` may be left out: trinary).
REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")


@dataclass(frozen=True)
class MapFileContents:
    """A map read from a file: ``occupancy[iy, ix]`` as in a ROS OccupancyGrid (int8: -1 unknown,
    0 free .. 100 occupied), ``iy`` growing towards +y; cell [iy, ix] has its corner at
    ``(origin[0] + ix * resolution, origin[1] + iy * resolution)``."""

    occupancy: np.ndarray
    origin: tuple[float, float]  # mission x, y of the corner of cell [0, 0], m
    resolution: float  # m
    path: Path  # the YAML file
    image: Path
    mode: str

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols): cells along y, along x."""
        return self.occupancy.shape  # type: ignore[return-value]

    def log_odds(self, params: Params = Params()) -> np.ndarray:
        """The map as log-odds (float32, same cells): unknown 0; free and occupied at the clamps
        ``map_logodds_min`` and ``map_logodds_max``; a scale map's 1..99 as ``logit(value / 100)``
        within them, so whatever ``map_occupied`` and ``map_free`` make of it."""
        # A table of the 102 values a cell can hold (-1 .. 100), looked up: a map of millions of
        # cells is converted in milliseconds.
        q = np.arange(-1, 101) / 100.0
        with np.errstate(divide="ignore", invalid="ignore"):
            table = np.clip(np.log(q) - np.log1p(-q), params.map_logodds_min, params.map_logodds_max)
        table[0] = 0.0  # -1: unknown
        return table.astype(np.float32)[self.occupancy.astype(np.intp) + 1]

    def on_grid(self, params: Params = Params(), resolution: float | None = None) -> tuple[np.ndarray, tuple[int, int]]:
        """The log-odds on the mission frame's cell grid of ``resolution`` (``map_resolution`` by
        default), where cell ``(ix, iy)`` has its corner at ``(ix * resolution, iy * resolution)``:
        ``(block[iy, ix] float32, (ix0, iy0))``, the integer cell of the block's corner. Each cell
        takes the largest log-odds of the file's cells whose centres it holds (an occupied one
        wins, unknown wins over free: nothing is made freer than the file says), or, where it holds
        none (a file coarser than the grid), the file's cell under its centre."""
        src = self.log_odds(params)
        r = float(params.map_resolution if resolution is None else resolution)
        ox, oy = self.origin
        rows, cols = src.shape
        eps = 1e-9  # an origin on the grid, as a float, must not slip into the cell before
        ix0, iy0 = math.floor(ox / r + eps), math.floor(oy / r + eps)
        if (math.isclose(r, self.resolution, rel_tol=1e-9) and math.isclose(ox / r, ix0, abs_tol=1e-6)
                and math.isclose(oy / r, iy0, abs_tol=1e-6)):
            return src, (ix0, iy0)  # the file is on the grid already (a map the rover saved)
        ix1 = math.ceil((ox + cols * self.resolution) / r - eps)
        iy1 = math.ceil((oy + rows * self.resolution) / r - eps)
        block = np.full((iy1 - iy0, ix1 - ix0), np.nan, np.float32)
        # The grid cell holding each file cell's centre: non-decreasing along x and along y, so
        # the largest of each group is a reduceat along one axis, then the other.
        tx = np.floor((ox + (np.arange(cols) + 0.5) * self.resolution) / r + eps).astype(np.int64) - ix0
        ty = np.floor((oy + (np.arange(rows) + 0.5) * self.resolution) / r + eps).astype(np.int64) - iy0
        xs = np.flatnonzero(np.diff(tx, prepend=-1))
        ys = np.flatnonzero(np.diff(ty, prepend=-1))
        most = np.maximum.reduceat(np.maximum.reduceat(src, xs, axis=1), ys, axis=0)
        block[np.ix_(ty[ys], tx[xs])] = most
        empty = np.isnan(block)
        if empty.any():
            gy, gx = np.nonzero(empty)
            sx = np.floor(((ix0 + gx + 0.5) * r - ox) / self.resolution).astype(np.int64)
            sy = np.floor(((iy0 + gy + 0.5) * r - oy) / self.resolution).astype(np.int64)
            inside = (sx >= 0) & (sx < cols) & (sy >= 0) & (sy < rows)
            block[gy, gx] = 0.0  # beyond the file: unknown
            block[gy[inside], gx[inside]] = src[sy[inside], sx[inside]]
        return block, (ix0, iy0)


# ---------------------------------------------------------------------------------------- writing


def image_path_for(yaml_path: str | Path) -> Path:
    """The image ``write_map`` writes beside ``yaml_path``: the same name, ``.pgm``."""
    return Path(yaml_path).with_suffix(".pgm")


def check_map_path(path: str | Path, what: str = "map (--save-map)") -> Path:
    """``path`` as a Path when a map can be written there: a name ending ``.yaml`` (or ``.yml``),
    both it and its image writable (``check_output_path``); else an InputError naming the path.
    For checking before the mission starts: a map that cannot be saved is found out before the
    rover drives, not after."""
    yaml_path = check_output_path(path, what)
    if yaml_path.suffix.lower() not in (".yaml", ".yml"):
        raise InputError(yaml_path, None, f"cannot write the {what} here: a map is a YAML file and an image beside "
                         "it, expected a name ending .yaml (e.g. office.yaml)")
    check_output_path(image_path_for(yaml_path), f"{what}'s image")
    return yaml_path


def trinary_shades(log_odds: np.ndarray, params: Params = Params()) -> np.ndarray:
    """The map_saver shade of each cell (uint8, same rows as ``log_odds``, not yet flipped):
    occupied at ``map_occupied`` or more, free at ``map_free`` or less, else (NaN too) unknown."""
    l = np.asarray(log_odds)
    shades = np.full(l.shape, SHADE_UNKNOWN, np.uint8)
    with np.errstate(invalid="ignore"):
        shades[l <= params.map_free] = SHADE_FREE
        shades[l >= params.map_occupied] = SHADE_OCCUPIED  # both (thresholds 0, 0): occupied
    return shades


def write_pgm(path: str | Path, image: np.ndarray) -> None:
    """``image`` (uint8 rows, top row first) as a binary PGM (P5, maxval 255)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    rows, cols = img.shape
    with open(path, "wb") as f:
        f.write(b"P5\n# AROA-BT map\n%d %d\n255\n" % (cols, rows))
        f.write(img.tobytes())


def write_map(path: str | Path, log_odds: np.ndarray, origin: tuple[float, float], resolution: float,
              params: Params = Params()) -> Path:
    """Writes the log-odds grid (``[iy, ix]``, iy towards +y; ``origin`` the mission x, y of the
    corner of cell [0, 0], m) as a trinary map_server map: ``path`` (``.yaml`` or ``.yml``) and
    ``image_path_for(path)`` beside it. Returns the image's path. The image is written first and
    each file whole (through a temporary file), so the YAML never names an image not there."""
    yaml_path = check_map_path(path, "map")
    l = np.asarray(log_odds)
    if l.ndim != 2 or l.size == 0:
        raise ValueError(f"expected a 2-D grid of log-odds with cells, got shape {l.shape}")
    ox, oy = (float(v) for v in origin)
    if not (math.isfinite(ox) and math.isfinite(oy)):
        raise ValueError(f"expected a finite origin, got {origin}")
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"expected a resolution > 0 m, got {resolution}")
    image_path = image_path_for(yaml_path)
    image = np.flipud(trinary_shades(l, params))  # row 0 of the image is the top of the map
    _replace(image_path, lambda tmp: write_pgm(tmp, image))
    name = image_path.name
    text = (f"image: {name if re.fullmatch(r'[A-Za-z0-9_.+-]+', name) else json.dumps(name)}\n"
            f"mode: trinary\n"
            f"resolution: {_decimal(resolution)}\n"
            f"origin: [{_decimal(ox)}, {_decimal(oy)}, 0.0]\n"
            f"negate: 0\n"
            f"occupied_thresh: {_decimal(WRITTEN_OCCUPIED_THRESH)}\n"
            f"free_thresh: {_decimal(WRITTEN_FREE_THRESH)}\n")
    _replace(yaml_path, lambda tmp: Path(tmp).write_text(text))
    return image_path


def _decimal(v: float) -> str:
    """``v`` in the fewest digits that read back the same, never with an exponent (YAML 1.1,
    PyYAML's, reads ``1e-05`` as text)."""
    return np.format_float_positional(float(v), trim="0")


def _replace(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


# ---------------------------------------------------------------------------------------- reading


def read_map(path: str | Path) -> MapFileContents:
    """The map of a map_server YAML file and its image. Anything that makes it unusable is an
    InputError naming the file (the YAML, or the image) and the key."""
    yaml_path = Path(path)
    if not yaml_path.is_file():
        raise InputError(yaml_path, None, "map file not found (expected a map_server YAML file, e.g. office.yaml)")
    doc = read_yaml(yaml_path, "map file")
    if not isinstance(doc, dict):
        raise InputError(yaml_path, None, f"expected a map_server map: a mapping with the keys "
                         f"{', '.join(REQUIRED_KEYS)}, got {type(doc).__name__}")
    for key in REQUIRED_KEYS:
        if key not in doc:
            raise InputError(yaml_path, key, "missing: a map_server map needs " + ", ".join(REQUIRED_KEYS))
    resolution = _number(doc, "resolution", yaml_path, "metres per pixel")
    if resolution <= 0:
        raise InputError(yaml_path, "resolution", f"expected metres per pixel > 0, got {doc['resolution']!r}")
    origin = _origin(doc, yaml_path)
    negate = _negate(doc, yaml_path)
    occupied = _number(doc, "occupied_thresh", yaml_path, "a probability 0..1")
    free = _number(doc, "free_thresh", yaml_path, "a probability 0..1")
    for key, v in (("occupied_thresh", occupied), ("free_thresh", free)):
        if not 0.0 <= v <= 1.0:
            raise InputError(yaml_path, key, f"expected a probability 0..1, got {doc[key]!r}")
    if not free < occupied:
        raise InputError(yaml_path, "free_thresh", f"expected less than occupied_thresh ({occupied:g}), got {free:g}")
    mode = doc.get("mode", "trinary")
    if mode not in MODES:
        raise InputError(yaml_path, "mode", f"expected one of {', '.join(MODES)}, got {mode!r}")
    image_path = _image_path(doc, yaml_path)
    cells = _occupancy(mode, _read_image(image_path, yaml_path, mode), negate, occupied, free)
    return MapFileContents(np.flipud(cells).copy(), origin, resolution, yaml_path, image_path, mode)


def _number(doc: dict, key: str, file: Path, what: str) -> float:
    v = doc[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(file, key, f"expected {what}, got {v!r}")
    return float(v)


def _origin(doc: dict, file: Path) -> tuple[float, float]:
    v = doc["origin"]
    ok = (isinstance(v, list) and len(v) == 3
          and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v))
    if not ok:
        raise InputError(file, "origin", f"expected [x, y, yaw]: the lower-left pixel's pose (m, m, rad), got {v!r}")
    if not all(math.isfinite(c) for c in v):
        raise InputError(file, "origin", f"expected finite numbers [x, y, yaw], got {v!r}")
    if abs(v[2]) > YAW_TOLERANCE:
        raise InputError(file, "origin", f"a map turned by a yaw is not supported: expected yaw 0, got {v[2]!r} rad "
                         "(turn the image instead)")
    return float(v[0]), float(v[1])


def _negate(doc: dict, file: Path) -> bool:
    v = doc["negate"]
    if v in (0, 1) and isinstance(v, (int, bool)):
        return bool(v)
    raise InputError(file, "negate", f"expected 0 or 1, got {v!r}")


def _image_path(doc: dict, file: Path) -> Path:
    v = doc["image"]
    if not isinstance(v, str) or not v.strip():
        raise InputError(file, "image", f"expected the image's file name, got {v!r}")
    image = Path(v)
    image = image if image.is_absolute() else file.parent / image
    if image.is_dir():
        raise InputError(file, "image", f"the image {image} is a folder, expected an image file")
    if not image.is_file():
        raise InputError(file, "image", f"the image {image} does not exist")
    return image


@dataclass(frozen=True)
class _Pixels:
    """An image as map_io averages it: each pixel's sum of ``channels`` channels (0 black ..
    ``channels * maxval`` white), and where it is opaque (None: no alpha channel)."""

    total: np.ndarray  # int32 [row, col], row 0 the image's top
    channels: int
    maxval: int
    opaque: np.ndarray | None


def _read_image(path: Path, yaml_path: Path, mode: str) -> _Pixels:
    """The image's pixels as map_io averages them for ``mode`` (alpha counted in trinary mode).
    An image that cannot be used is an InputError on the YAML's ``image``."""
    try:
        with open(path, "rb") as f:
            magic = f.read(2)
        if magic == b"P5":
            img, maxval = read_pgm(path)
        else:
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise ValueError("not an image OpenCV can read (expected a PGM, or a PNG as map_server reads)")
            if img.dtype not in (np.uint8, np.uint16):
                raise ValueError(f"expected 8- or 16-bit pixels, got {img.dtype}")
            maxval = 255 if img.dtype == np.uint8 else 65535
    except (OSError, ValueError) as e:
        raise InputError(yaml_path, "image", f"{path}: {getattr(e, 'strerror', None) or e}") from None
    if img.ndim == 2:
        return _Pixels(img.astype(np.int32), 1, maxval, None)
    if not (img.ndim == 3 and img.shape[2] in (3, 4)):
        raise InputError(yaml_path, "image", f"{path}: expected a grey or colour image, got pixels of shape {img.shape[2:]}")
    alpha = img.shape[2] == 4
    # map_io averages alpha in with the colours in trinary mode (opaque counting as white).
    n = 4 if alpha and mode == "trinary" else 3
    total = img[:, :, :n].sum(axis=2, dtype=np.int32)
    return _Pixels(total, n, maxval, img[:, :, 3] == maxval if alpha else None)


def _occupancy(mode: str, px: _Pixels, negate: bool, occupied: float, free: float) -> np.ndarray:
    """The OccupancyGrid value of each pixel, as map_io works it out: from a table of every sum of
    channels a pixel can have (exact, as map_io's doubles are, and in int8 not float64 per pixel)."""
    shade = np.arange(px.channels * px.maxval + 1) / (px.channels * px.maxval)
    if mode == "raw":
        value = np.round(shade * 255)
        table = np.where(value <= 100, value, UNKNOWN).astype(np.int8)
    else:
        occ = shade if negate else 1.0 - shade
        table = np.full(occ.shape, UNKNOWN, np.int8)
        if mode == "scale":
            table[:] = np.clip(np.rint((occ - free) / (occupied - free) * 100.0), 0, 100)
        table[occ < free] = FREE
        table[occ > occupied] = OCCUPIED
    cells = table[px.total]
    if mode == "scale" and px.opaque is not None:
        cells[~px.opaque] = UNKNOWN
    return cells


def read_pgm(path: str | Path) -> tuple[np.ndarray, int]:
    """A binary PGM (P5): its pixels (uint8, or big-endian uint16 for maxval above 255) and its
    maxval. A header that does not parse, or pixel data shorter or longer than the header's size,
    is a ValueError saying which."""
    data = Path(path).read_bytes()
    if data[:2] != b"P5":
        raise ValueError("not a binary PGM: expected it to start with P5")
    fields: list[bytes] = []
    i = 2
    while len(fields) < 3:
        while i < len(data) and data[i:i + 1].isspace():
            i += 1
        if data[i:i + 1] == b"#":  # a comment, to the end of its line
            while i < len(data) and data[i:i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        start = i
        while i < len(data) and not data[i:i + 1].isspace() and data[i:i + 1] != b"#":
            i += 1
        if start == i:
            raise ValueError("truncated PGM header: expected width, height and maxval after P5")
        fields.append(data[start:i])
    if not all(f.isdigit() for f in fields):
        raise ValueError(f"expected the PGM header's width, height and maxval as numbers, got "
                         f"{b' '.join(fields).decode(errors='replace')!r}")
    cols, rows, maxval = (int(f) for f in fields)
    if cols == 0 or rows == 0:
        raise ValueError(f"the image has no pixels ({cols} x {rows})")
    if not 0 < maxval < 65536:
        raise ValueError(f"expected a PGM maxval 1..65535, got {maxval}")
    i += 1  # the one whitespace byte after maxval
    width = 1 if maxval < 256 else 2
    expected, got = rows * cols * width, len(data) - i
    if got != expected:
        what = "truncated" if got < expected else "wrong size"
        raise ValueError(f"{what}: the header's {cols} x {rows} pixels (maxval {maxval}) need {expected} bytes "
                         f"after it, the file has {max(got, 0)}")
    img = np.frombuffer(data, np.uint8 if width == 1 else ">u2", rows * cols, i).reshape(rows, cols)
    if int(img.max()) > maxval:
        raise ValueError(f"a pixel of {int(img.max())} is above the header's maxval {maxval}")
    return img, maxval
