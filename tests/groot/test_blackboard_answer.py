"""The BLACKBOARD answer is cheap: a frozen value (the sense nodes write a new one when anything
changes) is converted once while the blackboard holds it; what can change in place is converted
every time, so the answer never shows a stale value."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aroa_bt.app.groot import blackboard
from aroa_bt.app.groot.blackboard import Dumper, dump


@dataclass(frozen=True)
class Frame:
    depth: np.ndarray
    seq: int


@dataclass
class Counter:
    n: int


def _counting_arrays(monkeypatch) -> list[int]:
    calls = []
    real = blackboard._array

    def counting(a):
        calls.append(a.size)
        return real(a)

    monkeypatch.setattr(blackboard, "_array", counting)
    blackboard._CONVERTERS.pop(np.ndarray, None)  # the converter is made anew around the counter
    return calls


def test_a_frozen_value_is_converted_once_while_it_stays(monkeypatch):
    calls = _counting_arrays(monkeypatch)
    try:
        frame = Frame(np.arange(100_000, dtype=np.float32), 1)
        storage = {"/depth": frame, "/pose": 1.5, "/Avoid/turn_side": "LEFT"}
        d = Dumper()
        first = d.dump(storage, ["/", "/Avoid"])
        again = d.dump(dict(storage), ["/", "/Avoid"])  # the next tick's copy: the same frame
        assert first == again == {"/": {"depth": {"__type": "Frame", "depth": {"__type": "ndarray", "shape": [100000],
                                                                                "dtype": "float32", "min": 0.0,
                                                                                "max": 99999.0}, "seq": 1},
                                        "pose": 1.5},
                                  "/Avoid": {"turn_side": "LEFT"}}
        assert calls == [100_000]
        d.dump({**storage, "/depth": Frame(np.zeros(100_000, dtype=np.float32), 2)}, ["/"])  # a new frame
        assert calls == [100_000, 100_000]
    finally:
        blackboard._CONVERTERS.pop(np.ndarray, None)


def test_what_changes_in_place_is_converted_every_time():
    c = Counter(1)
    d = Dumper()
    assert d.dump({"/c": c}, ["/"])["/"]["c"] == {"__type": "Counter", "n": 1}
    c.n = 2
    assert d.dump({"/c": c}, ["/"])["/"]["c"] == {"__type": "Counter", "n": 2}


def test_the_answer_is_dumps_for_each_namespace():
    storage = {"/pose": 1, "/route": 2, "/Avoid/turn_side": "LEFT", "/Avoid/Inner/x": 3}
    out = Dumper().dump(storage, ["/", "/Avoid", "/Follow"])
    assert out == {ns: dump(storage, ns) for ns in ("/", "/Avoid", "/Follow")}


def test_array_summaries_keep_to_the_finite_values():
    a = np.full(1000, np.nan, dtype=np.float32)
    a[10], a[20] = 0.5, 4.0
    assert blackboard.jsonable(a) == {"__type": "ndarray", "shape": [1000], "dtype": "float32", "min": 0.5, "max": 4.0}
    a[30] = np.inf
    assert blackboard.jsonable(a)["max"] == 4.0
    assert "min" not in blackboard.jsonable(np.full(100, math.inf))
