"""The generator-free tick (behaviours/ticking.py) against py_trees' own, call for call.

Two copies of the same random tree of Sequences and Selectors (with and without memory),
py_trees decorators, a decorator with a tick of its own and scripted leaves: one ticked by
py_trees, one after ``ticking.install``. Tick by tick, every node's status and current child and
every initialise / update / terminate call, in order, must be the same.
"""

from __future__ import annotations

import py_trees
from hypothesis import given, settings
from hypothesis import strategies as st

from aroa_bt.behaviours import ticking

S = py_trees.common.Status
STATUSES = (S.SUCCESS, S.FAILURE, S.RUNNING)


class Scripted(py_trees.behaviour.Behaviour):
    """Returns the statuses of its script in turn (round and round) and logs its calls."""

    def __init__(self, name: str, script: list[S], log: list) -> None:
        super().__init__(name)
        self.script, self.log, self.k = script, log, 0

    def initialise(self) -> None:
        self.log.append((self.name, "initialise"))

    def update(self) -> S:
        status = self.script[self.k % len(self.script)]
        self.k += 1
        self.log.append((self.name, "update", status))
        return status

    def terminate(self, new_status: S) -> None:
        self.log.append((self.name, "terminate", new_status))


class OwnTick(py_trees.decorators.Decorator):
    """A decorator with a tick of its own (as ``Actuate``): ticked by its own code."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, log: list) -> None:
        super().__init__(name=name, child=child)
        self.log = log

    def tick(self):
        self.log.append((self.name, "own tick"))
        yield from super().tick()

    def update(self) -> S:
        return self.decorated.status


# A tree as data: ("leaf", script) | (kind, memory, [children]) | (decorator, child)
leaf = st.tuples(st.just("leaf"), st.lists(st.sampled_from(STATUSES), min_size=1, max_size=6))
tree_spec = st.recursive(
    leaf,
    lambda inner: st.one_of(
        st.tuples(st.sampled_from(("sequence", "selector")), st.booleans(), st.lists(inner, min_size=1, max_size=4)),
        st.tuples(st.sampled_from(("inverter", "success_is_running", "running_is_failure", "own")), inner)),
    max_leaves=12)

DECORATORS = {"inverter": py_trees.decorators.Inverter, "success_is_running": py_trees.decorators.SuccessIsRunning,
              "running_is_failure": py_trees.decorators.RunningIsFailure}


def build(spec, log: list, names=None) -> py_trees.behaviour.Behaviour:
    names = names if names is not None else iter(range(10_000))
    name = f"n{next(names)}"
    kind = spec[0]
    if kind == "leaf":
        return Scripted(name, spec[1], log)
    if kind in ("sequence", "selector"):
        cls = py_trees.composites.Sequence if kind == "sequence" else py_trees.composites.Selector
        return cls(name, memory=spec[1], children=[build(c, log, names) for c in spec[2]])
    child = build(spec[1], log, names)
    if kind == "own":
        return OwnTick(name, child, log)
    return DECORATORS[kind](name, child)


def state(root: py_trees.behaviour.Behaviour) -> list:
    return [(n.name, n.status, getattr(getattr(n, "current_child", None), "name", None)) for n in root.iterate()]


@settings(max_examples=300, deadline=None)
@given(spec=tree_spec, ticks=st.integers(1, 25), stop_at=st.integers(0, 30))
def test_same_calls_and_statuses_tick_by_tick(spec, ticks: int, stop_at: int) -> None:
    plain_log: list = []
    fast_log: list = []
    plain, fast = build(spec, plain_log), build(spec, fast_log)
    ticking.install(fast)
    for k in range(ticks):
        if k == stop_at:  # an interruption from outside, as the runner's stop at the end
            plain.stop(S.INVALID)
            fast.stop(S.INVALID)
        plain.tick_once()
        fast.tick_once()
        assert fast_log == plain_log
        assert state(fast) == state(plain)
        assert fast.tip() is None and plain.tip() is None or fast.tip().name == plain.tip().name


def test_the_aroa_tree_ticks_without_generators() -> None:
    """Every node of the packaged tree but the one with a tick of its own (Actuate) is installed."""
    from aroa_bt.app.tree import load_tree
    from aroa_bt.testing import ManualClock, MockRover, ScriptedObstacles, make_context

    clock = ManualClock()
    root = load_tree("aroa", make_context(clock, MockRover(clock), ScriptedObstacles(clock)))
    plain = [type(n).__name__ for n in root.iterate() if "tick" not in vars(n)]
    assert plain == ["Actuate"]
