"""The map that lasts the whole mission: what the local map knew of each patch of floor, kept as
the rover's window moves on.

The local map (``local_map.py``) is a window onto this map: the cells round the rover, where
evidence is folded in every frame. When the window moves, the cells it leaves are stored here
and the cells it comes to are read back from here, so a room the rover drove through is still
known when it comes back. The localisation matches scans against the same cells
(``LocalMap.lasting``). A map loaded from a file is the *prior*: evidence fades towards it, not
towards unknown, so a loaded wall stays a wall when it is out of view.

The cells are kept in square tiles of ``TILE`` cells on the mission frame's grid (cell
``(ix, iy)`` has its corner at ``(ix * res, iy * res)``), made when first written. A 50 x 50 m
mission at 0.04 m takes 1250^2 cells of the local map's 18 bytes: 28 MB.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

#: Side of one tile, cells.
TILE = 64


@dataclass(frozen=True)
class Layer:
    """One per-cell value the map keeps: its dtype and its value where nothing is known."""

    dtype: type
    unknown: float | bool


class MissionMap:
    """Tiles of per-cell layers over the mission frame's integer cell grid."""

    def __init__(self, resolution: float, layers: dict[str, Layer]) -> None:
        self.resolution = float(resolution)
        self.layers = dict(layers)
        self._tiles: dict[tuple[int, int], dict[str, np.ndarray]] = {}

    # ------------------------------------------------------------------ extent
    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for t in self._tiles.values() for a in t.values())

    def extent(self) -> tuple[tuple[int, int], tuple[int, int]] | None:
        """``((ix0, iy0), (rows, cols))`` of the smallest block of cells holding every tile
        written, None before any."""
        if not self._tiles:
            return None
        tx = [k[0] for k in self._tiles]
        ty = [k[1] for k in self._tiles]
        ix0, iy0 = min(tx) * TILE, min(ty) * TILE
        return (ix0, iy0), ((max(ty) + 1) * TILE - iy0, (max(tx) + 1) * TILE - ix0)

    # ------------------------------------------------------------------ reading and writing
    def read(self, name: str, cell0: tuple[int, int], shape: tuple[int, int],
             out: np.ndarray | None = None) -> np.ndarray:
        """The block of layer ``name`` with its corner at cell ``cell0 = (ix, iy)`` and
        ``shape = (rows, cols)``; unknown where nothing was written."""
        layer = self.layers[name]
        if out is None:
            out = np.empty(shape, layer.dtype)
        out.fill(layer.unknown)
        for (tx, ty), sl_block, sl_tile in self._overlaps(cell0, shape):
            tile = self._tiles.get((tx, ty))
            if tile is not None:
                out[sl_block] = tile[name][sl_tile]
        return out

    def write(self, name: str, cell0: tuple[int, int], block: np.ndarray) -> None:
        """Stores ``block`` (rows, cols) with its corner at cell ``cell0 = (ix, iy)``."""
        for key, sl_block, sl_tile in self._overlaps(cell0, block.shape):
            tile = self._tiles.get(key)
            if tile is None:
                part = block[sl_block]
                if not np.any(part != self.layers[name].unknown):
                    continue  # nothing known: no tile for it
                tile = self._new_tile(key)
            tile[name][sl_tile] = block[sl_block]

    def update_cells(self, ix: np.ndarray, iy: np.ndarray,
                     fn: Callable[[dict[str, np.ndarray], np.ndarray], dict[str, np.ndarray]]) -> None:
        """Updates the cells ``(ix[k], iy[k])`` (each once): ``fn`` gets their values, layer by
        layer, and their ``k`` (one tile's cells at a time), and returns the layers' new values;
        tiles are made as needed. For evidence beyond the rover's window (far hits)."""
        ix, iy = np.asarray(ix, np.int64), np.asarray(iy, np.int64)
        if ix.size == 0:
            return
        tx, ty = ix // TILE, iy // TILE
        for ktx, kty in np.unique(np.stack([tx, ty], axis=1), axis=0).tolist():
            sel = (tx == ktx) & (ty == kty)
            tile = self._tiles.get((ktx, kty)) or self._new_tile((ktx, kty))
            ly, lx = iy[sel] - kty * TILE, ix[sel] - ktx * TILE
            for name, values in fn({n: a[ly, lx] for n, a in tile.items()}, np.flatnonzero(sel)).items():
                tile[name][ly, lx] = values

    def _new_tile(self, key: tuple[int, int]) -> dict[str, np.ndarray]:
        tile = {n: np.full((TILE, TILE), l.unknown, l.dtype) for n, l in self.layers.items()}
        self._tiles[key] = tile
        return tile

    @staticmethod
    def _overlaps(cell0: tuple[int, int], shape: tuple[int, int]):
        ix0, iy0 = cell0
        rows, cols = shape
        for ty in range(iy0 // TILE, (iy0 + rows - 1) // TILE + 1):
            y0, y1 = max(iy0, ty * TILE), min(iy0 + rows, (ty + 1) * TILE)
            for tx in range(ix0 // TILE, (ix0 + cols - 1) // TILE + 1):
                x0, x1 = max(ix0, tx * TILE), min(ix0 + cols, (tx + 1) * TILE)
                yield ((tx, ty), (slice(y0 - iy0, y1 - iy0), slice(x0 - ix0, x1 - ix0)),
                       (slice(y0 - ty * TILE, y1 - ty * TILE), slice(x0 - tx * TILE, x1 - tx * TILE)))
