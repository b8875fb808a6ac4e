"""Blackboard values as JSON-able data, for Groot2's BLACKBOARD answer.

The values are dataclasses, enums, numbers and numpy arrays. Dataclasses carry ``__type`` as
BehaviorTree.CPP's JSON exporter writes it; arrays bigger than a few numbers are summarised
(shape, dtype, finite min/max) since Groot2 shows one line per key.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any

import numpy as np

SMALL_ARRAY = 16
MAX_ITEMS = 64
MAX_DEPTH = 5


def jsonable(value: Any, depth: int = 0) -> Any:
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if isinstance(value, enum.Enum):
        return value.name
    if isinstance(value, np.generic):
        return jsonable(value.item(), depth)
    if isinstance(value, np.ndarray):
        return _array(value)
    if depth >= MAX_DEPTH:
        return repr(value)[:200]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Any] = {"__type": type(value).__name__}
        for f in dataclasses.fields(value):
            out[f.name] = jsonable(getattr(value, f.name, None), depth + 1)
        return out
    if isinstance(value, dict):
        return {str(k): jsonable(v, depth + 1) for k, v in list(value.items())[:MAX_ITEMS]}
    if isinstance(value, (list, tuple, set, frozenset)) or _is_sequence(value):
        return [jsonable(v, depth + 1) for v in list(value)[:MAX_ITEMS]]
    if hasattr(value, "__dict__"):
        out = {"__type": type(value).__name__}
        out.update({k: jsonable(v, depth + 1) for k, v in vars(value).items() if not k.startswith("_")})
        return out
    return repr(value)[:200]


def _is_sequence(value: Any) -> bool:
    return hasattr(value, "__iter__") and hasattr(value, "__len__") and not isinstance(value, (bytes, bytearray))


def _array(a: np.ndarray) -> Any:
    if a.size <= SMALL_ARRAY and a.dtype.kind in "biuf":
        return jsonable(a.tolist())
    summary: dict[str, Any] = {"__type": "ndarray", "shape": list(a.shape), "dtype": str(a.dtype)}
    if a.dtype.kind in "biuf" and a.size:
        finite = a[np.isfinite(a)] if a.dtype.kind == "f" else a
        if finite.size:
            summary["min"], summary["max"] = float(finite.min()), float(finite.max())
    return summary


def dump(storage: dict[str, Any], namespace: str) -> dict[str, Any] | None:
    """The keys directly under ``namespace`` ("/" for the main tree), without it; None when there are none.

    Like BehaviorTree.CPP, a subtree shows its own entries: those a port remaps to the parent's key
    are shown under the parent.
    """
    prefix = namespace.rstrip("/") + "/"
    out = {}
    for key, value in sorted(storage.items()):
        if key.startswith(prefix) and "/" not in key[len(prefix):]:
            try:
                out[key[len(prefix):]] = jsonable(value)
            except Exception as e:  # a value changing under us or refusing to be read: say so, go on
                out[key[len(prefix):]] = f"<unreadable: {type(e).__name__}>"
    return out or None
