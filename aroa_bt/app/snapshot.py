"""What one tick saw and decided, as one immutable value for the views.

The runner builds a ``TickSnapshot`` from the blackboard after every tick that a view needs one
(``Snapshots.take``). Views (the terminal view, the browser console, recorders) read it, from any
thread: it never changes once made, and it holds only values the tree's sense nodes and actions
wrote, the mission's events and, in the simulator, the true pose, so no view asks a driver or the
run anything.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import py_trees

from aroa_bt.core import keys
from aroa_bt.core.localisation import Localisation
from aroa_bt.core.record import Event
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.drivers.link import CommandRequest, SentCommand
from aroa_bt.drivers.rover import LinkHealth, Pose, Telemetry
from aroa_bt.perception.depth_camera import CameraHealth, DepthFrame
from aroa_bt.perception.scan import ObstacleScan

#: The map that lasts is copied into the snapshot at most this often, s of mission time (it
#: changes slowly and is larger than the window).
LASTING_PERIOD = 1.0

Status = py_trees.common.Status


@dataclass(frozen=True)
class NodeState:
    """One node of the tree as this tick left it. ``uid`` numbers the py_trees nodes depth first
    from 1 (``aroa_bt.app.groot.model`` has BehaviorTree.CPP's numbering, which counts each SubTree
    element too); ``depth`` is 0 for the root."""

    uid: int
    name: str
    kind: str
    status: Status
    feedback: str
    depth: int


@dataclass(frozen=True)
class TickSnapshot:
    t: float
    tick: int
    pose: Pose | None
    telemetry: Telemetry | None
    link: LinkHealth | None
    camera: CameraHealth | None
    scan: ObstacleScan | None
    sent: SentCommand | None
    request: CommandRequest | None
    route: Route
    goal: Waypoint | None
    unsafe_reason: str
    abort_reason: str
    paused: bool
    #: ``aroa_bt.perception.local_map.MapSnapshot`` when the tree keeps a map.
    local_map: Any
    nodes: tuple[NodeState, ...]
    #: The depth frame the scan came from (``depth`` is read-only float32 metres).
    depth: DepthFrame | None = None
    #: The mission's events so far, oldest first: a view that skips snapshots misses none.
    events: tuple[Event, ...] = ()
    #: How many of ``events`` (the last ones) came during this tick.
    new_events: int = 0
    #: The simulator's true pose of the rover (None on the rover itself).
    true_pose: Pose | None = None
    #: How well the rover knows where it is (None: the tree has no localisation).
    localisation: Localisation | None = None
    #: The map that lasts the mission as far as it has seen (a ``MapSnapshot``, coarser when
    #: large), made again at most every ``LASTING_PERIOD``; None when the tree keeps no map.
    lasting_map: Any = None

    @property
    def tick_events(self) -> tuple[Event, ...]:
        """The events of this tick."""
        return self.events[len(self.events) - self.new_events:]


@dataclass(frozen=True)
class Setup:
    """What the views may know of the rig, fixed before the first tick: the depth correction the
    detection applies (None: none) and its envelope test of a depth image (None: no detector),
    a pure function of the image."""

    depth_correction: Any = None
    hit_mask: Callable[[Any], Any] | None = None

    @classmethod
    def of(cls, rig: Any) -> "Setup":
        detector = getattr(getattr(rig, "obstacles", None), "detector", None)
        return cls(depth_correction=getattr(detector, "correction", None),
                   hit_mask=getattr(detector, "hit_mask", None))


def _kind(node: py_trees.behaviour.Behaviour) -> str:
    if isinstance(node, py_trees.composites.Composite):
        return type(node).__name__
    if isinstance(node, py_trees.decorators.Decorator):
        return "Decorator"
    return getattr(node, "KIND", "Action")


def node_states(root: py_trees.behaviour.Behaviour) -> tuple[NodeState, ...]:
    out: list[NodeState] = []

    def visit(node: py_trees.behaviour.Behaviour, depth: int) -> None:
        out.append(NodeState(len(out) + 1, node.name.rsplit(".", 1)[-1], _kind(node), node.status,
                             node.feedback_message or "", depth))
        for child in node.children:
            visit(child, depth + 1)

    visit(root, 0)
    return tuple(out)


class Snapshots:
    """Takes the snapshots of one tree: its shape (names, kinds, depths) is read once, and a
    node whose status and feedback did not change keeps its ``NodeState`` of the tick before."""

    def __init__(self, root: py_trees.behaviour.Behaviour) -> None:
        from aroa_bt.behaviours.acting import Actuate

        shape = node_states(root)
        self._nodes = _pair(root, shape)
        self._states = shape
        self._actuate = next((n for n in root.iterate() if isinstance(n, Actuate)), None)
        self._lasting: tuple[float, Any] = (-math.inf, None)

    def nodes(self) -> tuple[NodeState, ...]:
        prev = self._states
        changed = None
        for i, (node, was) in enumerate(self._nodes):
            status, feedback = node.status, node.feedback_message or ""
            if status is not was.status or feedback != was.feedback:
                if changed is None:
                    changed = list(prev)
                changed[i] = NodeState(was.uid, was.name, was.kind, status, feedback, was.depth)
                self._nodes[i] = (node, changed[i])
        if changed is not None:
            self._states = tuple(changed)
        return self._states

    def take(self, t: float, tick: int, events: tuple[Event, ...] = (), new_events: int = 0,
             true_pose: Pose | None = None) -> TickSnapshot:
        """The snapshot of the blackboard (root namespace) and the tree after a tick."""
        bb = py_trees.blackboard.Blackboard.storage.get
        local_map = bb(keys.LOCAL_MAP)
        if local_map is not None and t - self._lasting[0] >= LASTING_PERIOD:
            self._lasting = (t, local_map.lasting_snapshot())
        return TickSnapshot(
            t=t, tick=tick, pose=bb(keys.POSE), telemetry=bb(keys.TELEMETRY), link=bb(keys.LINK),
            camera=bb(keys.CAMERA), scan=bb(keys.SCAN), sent=bb(keys.SENT),
            request=getattr(self._actuate, "requested", None), route=bb(keys.ROUTE) or Route(),
            goal=bb(keys.GOAL), unsafe_reason=bb(keys.UNSAFE_REASON) or "",
            abort_reason=bb(keys.ABORT_REASON) or "", paused=bool(bb(keys.PAUSED)),
            local_map=local_map.snapshot() if local_map is not None else None,
            nodes=self.nodes(), depth=bb(keys.DEPTH), events=events, new_events=new_events,
            localisation=bb(keys.LOCALISATION), lasting_map=self._lasting[1] if local_map is not None else None,
            true_pose=true_pose)


def _pair(root: py_trees.behaviour.Behaviour, shape: tuple[NodeState, ...]) -> list:
    """Each node with its state, in the depth-first order of ``node_states``."""
    out: list = []

    def visit(node: py_trees.behaviour.Behaviour) -> None:
        out.append(node)
        for child in node.children:
            visit(child)

    visit(root)
    return list(zip(out, shape))
