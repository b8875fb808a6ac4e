"""py_trees' tick without its generators: the same statuses, calls and order, a third of the cost.

py_trees ticks a tree through nested generators: every node yields itself and every parent
passes on each yield of each descendant, so a tick of the AROA tree resumes some hundreds of
generator frames; each tick and stop also formats a debug message (two enum formats) whether
logging is on or not and checks the status against a fresh ``list(Status)``. That was most of the
tree's own time per tick.

``install(root)`` gives every node whose class ticks (or stops) as py_trees' ``Behaviour``,
``Decorator``, ``Sequence`` or ``Selector`` does a ``tick`` (and ``stop``) of its own that runs the
same steps as those classes' code, in the same order, with plain calls: ``initialise``,
``update``, ``terminate``, the status checks and the children's statuses and ``current_child``
exactly as py_trees sets them. Nodes of any other class (a ``Parallel``, a node with a ``tick``
of its own such as ``Actuate``) keep their own code and tick their children through the
children's ``tick``, which is the fast one. ``tick()`` stays a generator, but it yields only the
node itself, not each descendant (nothing here visits the tree through the tick; the views read
the snapshot).

Not installed while py_trees logs at DEBUG: that trace is py_trees' own.
"""

from __future__ import annotations

import itertools
import types
from typing import Callable, Iterator

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status
from py_trees.composites import Composite, Selector, Sequence
from py_trees.decorators import Decorator

RUNNING, SUCCESS, FAILURE, INVALID = Status.RUNNING, Status.SUCCESS, Status.FAILURE, Status.INVALID


def install(root: Behaviour) -> None:
    """Make every node of ``root``'s tree tick and stop without generators (where its class is
    one of py_trees' own; see the module's docstring)."""
    if py_trees.logging.level <= py_trees.logging.Level.DEBUG:
        return
    for node in root.iterate():
        cls = type(node)
        if _now(cls) is not None:
            node.tick = types.MethodType(_tick_generator, node)
        if _stopper(cls) is not None:
            node.stop = types.MethodType(_stop_method, node)


def _tick_generator(node: Behaviour) -> Iterator[Behaviour]:
    tick_now(node)
    yield node


def _stop_method(node: Behaviour, new_status: Status = INVALID) -> None:
    stop(node, new_status)


def tick_now(node: Behaviour) -> None:
    """Tick ``node`` once, as ``node.tick_once()`` does."""
    fn = _now(type(node))
    if fn is None:
        for _ in node.tick():
            pass
    else:
        fn(node)


def stop(node: Behaviour, new_status: Status) -> None:
    """``node.stop(new_status)``, as py_trees does it."""
    fn = _stopper(type(node))
    if fn is None:
        node.stop(new_status)
    else:
        fn(node, new_status)


# ---------------------------------------------------------------- the steps of py_trees' classes
# Each below is the py_trees 2.6 method of the same class with the logging taken out.

def _checked(node: Behaviour, new_status: Status) -> Status:
    if type(new_status) is not Status:  # py_trees: ``new_status not in list(common.Status)``
        node.logger.error(f"A behaviour returned an invalid status, setting to INVALID [{new_status}][{node.name}]")
        return INVALID
    return new_status


def _tick_leaf(node: Behaviour) -> None:
    if node.status != RUNNING:
        node.initialise()
    new_status = _checked(node, node.update())
    if new_status != RUNNING:
        stop(node, new_status)
    node.status = new_status


def _tick_decorator(node: Decorator) -> None:
    if node.status != RUNNING:
        node.initialise()
    tick_now(node.decorated)
    new_status = _checked(node, node.update())
    if new_status != RUNNING:
        stop(node, new_status)
    node.status = new_status


def _tick_sequence(node: Sequence) -> None:
    children = node.children
    index = 0
    if node.status != RUNNING:
        node.current_child = children[0] if children else None
        for child in children:
            if child.status != INVALID:
                stop(child, INVALID)
        node.initialise()
    elif node.memory and node.current_child is not None:
        index = children.index(node.current_child)
    else:
        node.current_child = children[0] if children else None
    if not children:
        node.current_child = None
        stop(node, SUCCESS)
        return
    for child in itertools.islice(children, index, None):
        tick_now(child)
        status = child.status
        if status != SUCCESS:
            if not node.memory:
                for later in itertools.islice(children, index + 1, None):
                    if later.status != INVALID:
                        stop(later, INVALID)
            if status != RUNNING:
                stop(node, status)
            else:
                node.status = status
            return
        if index + 1 < len(children):
            node.current_child = children[index + 1]
            index += 1
    stop(node, SUCCESS)


def _tick_selector(node: Selector) -> None:
    children = node.children
    if node.status != RUNNING:
        node.current_child = children[0] if children else None
        node.initialise()
    if not children:
        node.current_child = None
        stop(node, FAILURE)
        return
    if node.memory:
        index = children.index(node.current_child)
        for child in itertools.islice(children, None, index):
            if child.status != INVALID:
                stop(child, INVALID)
    else:
        index = 0
    previous = node.current_child
    for child in itertools.islice(children, index, None):
        tick_now(child)
        status = child.status
        if status == RUNNING or status == SUCCESS:
            node.current_child = child
            if previous is None or previous != child:
                # a higher priority took over: everything after it is stopped
                passed = False
                for other in children:
                    if passed and other.status != INVALID:
                        stop(other, INVALID)
                    passed = True if other == child else passed
            if status == SUCCESS:
                stop(node, status)
            else:
                node.status = status
            return
    stop(node, FAILURE)
    node.current_child = children[-1]


def _stop_leaf(node: Behaviour, new_status: Status) -> None:
    node.terminate(new_status)
    node.status = new_status
    node.iterator = node.tick()


def _stop_composite(node: Composite, new_status: Status) -> None:
    if new_status == INVALID:
        node.current_child = None
        for child in node.children:
            if child.status != INVALID:
                stop(child, new_status)
    node.terminate(new_status)
    node.status = new_status
    node.iterator = node.tick()


def _stop_decorator(node: Decorator, new_status: Status) -> None:
    node.terminate(new_status)
    if new_status == INVALID:
        stop(node.decorated, new_status)
    if node.decorated.status == RUNNING:
        stop(node.decorated, INVALID)
    node.status = new_status


_TICKS: dict[Callable, Callable] = {Behaviour.tick: _tick_leaf, Decorator.tick: _tick_decorator,
                                    Sequence.tick: _tick_sequence, Selector.tick: _tick_selector}
_STOPS: dict[Callable, Callable] = {Behaviour.stop: _stop_leaf, Decorator.stop: _stop_decorator,
                                    Sequence.stop: _stop_composite, Selector.stop: _stop_composite,
                                    Composite.stop: _stop_composite}
_now_of: dict[type, Callable | None] = {}
_stop_of: dict[type, Callable | None] = {}


def _now(cls: type) -> Callable | None:
    """The generator-free tick of ``cls``, or None when its tick is not one of py_trees' own."""
    try:
        return _now_of[cls]
    except KeyError:
        _now_of[cls] = fn = _TICKS.get(cls.tick)
        return fn


def _stopper(cls: type) -> Callable | None:
    try:
        return _stop_of[cls]
    except KeyError:
        _stop_of[cls] = fn = _STOPS.get(cls.stop)
        return fn
