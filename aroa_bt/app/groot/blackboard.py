"""Blackboard values as JSON-able data, for Groot2's BLACKBOARD answer.

The values are dataclasses, enums, numbers and numpy arrays. Dataclasses carry ``__type`` as
BehaviorTree.CPP's JSON exporter writes it; arrays bigger than a few numbers are summarised
(shape, dtype, finite min/max) since Groot2 shows one line per key.

The answer is built on the publisher's server thread, but it holds the interpreter the tick needs,
so it is kept cheap: each type's converter is found once, and ``Dumper`` converts a frozen value
(the sense nodes write a new one when anything changes: pose, telemetry, scan, depth frame, route)
only when the blackboard holds a new one.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, Callable, Iterable

import numpy as np

SMALL_ARRAY = 16
MAX_ITEMS = 64
MAX_DEPTH = 5

_SCALARS = (type(None), bool, int, str)
#: How to convert a value of each type met so far (``_converter``).
_CONVERTERS: dict[type, Callable[[Any, int, "_Memo | None"], Any]] = {}


def jsonable(value: Any, depth: int = 0, memo: "_Memo | None" = None) -> Any:
    cls = type(value)
    if cls in _SCALARS:
        return value
    convert = _CONVERTERS.get(cls)
    if convert is None:
        convert = _CONVERTERS[cls] = _converter(cls)
    return convert(value, depth, memo)


class _Memo:
    """Frozen dataclasses converted in the answer before, reused while they are the same objects
    (they are not changed in place: the sense nodes write a new one, and their arrays once)."""

    def __init__(self, before: dict[int, tuple[Any, Any]]) -> None:
        self.before, self.now = before, {}

    def get(self, value: Any) -> Any:
        hit = self.now.get(id(value)) or self.before.get(id(value))
        if hit is None or hit[0] is not value:
            return None
        self.now[id(value)] = hit
        return hit[1]

    def put(self, value: Any, converted: Any) -> None:
        self.now[id(value)] = (value, converted)  # holding the value keeps its id from being reused


def _converter(cls: type) -> Callable[[Any, int, _Memo | None], Any]:
    """The conversion of ``cls``'s values, chosen once per type."""
    if issubclass(cls, _SCALARS):
        return lambda v, d, m: v
    if issubclass(cls, enum.Enum):
        return lambda v, d, m: v.name
    if issubclass(cls, float):
        return lambda v, d, m: v if math.isfinite(v) else str(v)
    if issubclass(cls, np.generic):
        return lambda v, d, m: jsonable(v.item(), d)
    if issubclass(cls, np.ndarray):
        return lambda v, d, m: _array(v)
    if dataclasses.is_dataclass(cls):
        names = tuple(f.name for f in dataclasses.fields(cls))
        type_name = cls.__name__
        frozen = cls.__dataclass_params__.frozen  # type: ignore[attr-defined]

        def dataclass_(v: Any, d: int, m: _Memo | None) -> Any:
            if d >= MAX_DEPTH:
                return repr(v)[:200]
            if frozen and m is not None:
                done = m.get(v)
                if done is not None:
                    return done
            out: dict[str, Any] = {"__type": type_name}
            for name in names:
                out[name] = jsonable(getattr(v, name, None), d + 1, m)
            if frozen and m is not None:
                m.put(v, out)
            return out
        return dataclass_
    if issubclass(cls, dict):
        return lambda v, d, m: repr(v)[:200] if d >= MAX_DEPTH else \
            {str(k): jsonable(x, d + 1, m) for k, x in list(v.items())[:MAX_ITEMS]}
    if issubclass(cls, (list, tuple, set, frozenset)) or _is_sequence(cls):
        return lambda v, d, m: repr(v)[:200] if d >= MAX_DEPTH else \
            [jsonable(x, d + 1, m) for x in list(v)[:MAX_ITEMS]]
    type_name = cls.__name__

    def object_(v: Any, d: int, m: _Memo | None) -> Any:
        if d >= MAX_DEPTH or not hasattr(v, "__dict__"):
            return repr(v)[:200]
        out = {"__type": type_name}
        out.update({k: jsonable(x, d + 1, m) for k, x in vars(v).items() if not k.startswith("_")})
        return out
    return object_


def _is_sequence(cls: type) -> bool:
    return hasattr(cls, "__iter__") and hasattr(cls, "__len__") and not issubclass(cls, (bytes, bytearray))


def _array(a: np.ndarray) -> Any:
    if a.size <= SMALL_ARRAY and a.dtype.kind in "biuf":
        return jsonable(a.tolist())
    summary: dict[str, Any] = {"__type": "ndarray", "shape": list(a.shape), "dtype": str(a.dtype)}
    if a.dtype.kind in "biuf" and a.size:
        if a.dtype.kind == "f":
            # fmin/fmax skip NaN without a masked copy; only an infinity needs the mask.
            lo, hi = float(np.fmin.reduce(a, axis=None)), float(np.fmax.reduce(a, axis=None))
            if not (math.isfinite(lo) and math.isfinite(hi)):
                finite = np.isfinite(a)
                if not finite.any():
                    return summary
                lo = float(np.min(a, where=finite, initial=np.inf))
                hi = float(np.max(a, where=finite, initial=-np.inf))
        else:
            lo, hi = float(a.min()), float(a.max())
        summary["min"], summary["max"] = lo, hi
    return summary


def _convert(value: Any, memo: _Memo | None = None) -> Any:
    try:
        return jsonable(value, 0, memo)
    except Exception as e:  # a value changing under us or refusing to be read: say so, go on
        return f"<unreadable: {type(e).__name__}>"


def dump(storage: dict[str, Any], namespace: str) -> dict[str, Any] | None:
    """The keys directly under ``namespace`` ("/" for the main tree), without it; None when there are none.

    Like BehaviorTree.CPP, a subtree shows its own entries: those a port remaps to the parent's key
    are shown under the parent.
    """
    return Dumper().dump(storage, [namespace])[namespace]


class Dumper:
    """``dump`` for a series of blackboards, converting a frozen value once while it stays there."""

    def __init__(self) -> None:
        self._memo: dict[int, tuple[Any, Any]] = {}

    def dump(self, storage: dict[str, Any], namespaces: Iterable[str]) -> dict[str, dict[str, Any] | None]:
        """Each namespace's keys (as ``dump``), from one pass over ``storage``."""
        prefixes = {ns.rstrip("/") + "/": ns for ns in namespaces}
        out: dict[str, dict[str, Any]] = {ns: {} for ns in prefixes.values()}
        memo = _Memo(self._memo)
        for key in sorted(storage):
            prefix, _, name = key.rpartition("/")
            ns = prefixes.get(prefix + "/")
            if ns is not None:
                out[ns][name] = _convert(storage[key], memo)
        self._memo = memo.now  # what this answer met: the rest is gone from the blackboard
        return {ns: (entries or None) for ns, entries in out.items()}
