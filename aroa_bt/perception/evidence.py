"""Detection on evidence: an envelope column is an obstacle only when k of the last n frames saw it.

A depth camera's false positives (speckles, flying pixels) last one frame; a real obstacle stays
where it is. Each new scan is compared with the previous ones after taking out the rover's own
forward motion between them (from the poses): a distance d seen in an older frame is
``d - advance`` now. A column is confirmed when at least ``k`` of the last ``n`` frames (the
newest included) agree on it: within ``tolerance`` m, within ``columns`` columns of each other
(an edge wanders by a column or two). Its distance is the nearest agreed one, as predicted for
now. Frames taken at another heading (more than ``heading_tolerance`` away) are not compared:
the columns no longer look at the same place.

At 30 fps, with k = 2 a real obstacle is confirmed one frame (33 ms) after it is first seen.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from aroa_bt.frames import wrap_deg
from aroa_bt.params import Params
from aroa_bt.perception.local_map import PoseLike
from aroa_bt.perception.scan import ObstacleScan


class EvidenceFilter:
    """Feed each new :class:`ObstacleScan` with the rover's pose; get the confirmed scan."""

    def __init__(self, k: int = 2, n: int = 3, tolerance: float = 0.10, columns: int = 2,
                 heading_tolerance: float = 3.0) -> None:
        if not 1 <= k <= n:
            raise ValueError(f"expected 1 <= k <= n, got k={k}, n={n}")
        self.k, self.n = int(k), int(n)
        self.tolerance = float(tolerance)
        self.columns = int(columns)
        self.heading_tolerance = float(heading_tolerance)
        self._history: deque[tuple[np.ndarray, float, float, float]] = deque(maxlen=self.n)
        self._offsets: np.ndarray | None = None
        self._seq: int | None = None
        self.confirmed: ObstacleScan | None = None

    @classmethod
    def from_params(cls, p: Params) -> "EvidenceFilter":
        return cls(int(p.evidence_k), int(p.evidence_n), p.evidence_tolerance, int(p.evidence_columns),
                   p.evidence_heading_tolerance)

    def reset(self) -> None:
        self._history.clear()
        self._seq = None
        self.confirmed = None

    def update(self, scan: ObstacleScan, pose: PoseLike) -> ObstacleScan:
        """The scan with ``column_nearest`` holding only confirmed columns (inf elsewhere); the
        same scan object again for a scan already seen."""
        if self._seq is not None and scan.seq == self._seq and self.confirmed is not None:
            return self.confirmed
        offsets = scan.column_offsets
        if self._offsets is None or self._offsets.shape != offsets.shape or not np.array_equal(self._offsets, offsets):
            self._history.clear()
            self._offsets = np.array(offsets)
        self._history.append((np.asarray(scan.column_nearest, dtype=np.float64).copy(),
                              float(pose.x), float(pose.y), float(pose.heading)))
        self._seq = scan.seq
        h = math.radians(pose.heading)
        s, c = math.sin(h), math.cos(h)
        values = []
        for nearest, x, y, heading in self._history:
            if abs(wrap_deg(heading - pose.heading)) > self.heading_tolerance:
                continue
            advance = (pose.x - x) * s + (pose.y - y) * c
            values.append(nearest - advance)
        v = np.stack(values)  # (frames, columns), the newest last; inf: nothing seen
        if self.k <= 1:
            out = v[-1].copy()
        else:
            out = self._agreed(v)
        self.confirmed = dataclasses.replace(scan, column_nearest=out)
        return self.confirmed

    def _agreed(self, v: np.ndarray) -> np.ndarray:
        m, cols = v.shape
        out = np.full(cols, np.inf)
        if m < self.k:
            return out
        w = self.columns
        padded = np.pad(v, ((0, 0), (w, w)), constant_values=np.inf)
        # shifted[i, s, col] = frame i's value at column col + s - w
        shifted = np.stack([padded[:, s:s + cols] for s in range(2 * w + 1)], axis=1)
        with np.errstate(invalid="ignore"):
            near = np.abs(shifted[None, :, :, :] - v[:, None, None, :]) <= self.tolerance
        # agree[j, i, col]: frame i saw something where anchor frame j saw v[j, col].
        count = near.any(axis=2).sum(axis=1)  # (anchors, columns), the anchor itself included
        ok = count >= self.k
        if ok.any():
            out = np.where(ok, v, np.inf).min(axis=0)
        return out
