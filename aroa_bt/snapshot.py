"""What one tick saw and decided, as one immutable value for the views.

The runner builds a ``TickSnapshot`` from the blackboard after every tick. Views (the terminal
view, the browser console, recorders, the Groot2 publisher) read it, from any thread: it never
changes once made, and it holds only values the tree's sense nodes and actions wrote, so no view
asks a driver anything.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import py_trees

from aroa_bt.drivers.rover import LinkHealth, Pose, Telemetry
from aroa_bt.link import CommandRequest, SentCommand
from aroa_bt.perception.depth_camera import CameraHealth, DepthFrame
from aroa_bt.perception.scan import ObstacleScan
from aroa_bt.route import Route
from aroa_bt.waypoints import Waypoint

Status = py_trees.common.Status


@dataclass(frozen=True)
class NodeState:
    """One node of the tree as this tick left it. ``uid`` numbers the py_trees nodes depth first
    from 1 (``aroa_bt.groot.model`` has BehaviorTree.CPP's numbering, which counts each SubTree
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


def take(t: float, tick: int, root: py_trees.behaviour.Behaviour) -> TickSnapshot:
    """The snapshot of the blackboard (root namespace) and the tree after a tick."""
    bb = py_trees.blackboard.Blackboard.storage
    local_map = bb.get("/local_map")
    return TickSnapshot(
        t=t, tick=tick, pose=bb.get("/pose"), telemetry=bb.get("/telemetry"), link=bb.get("/link"),
        camera=bb.get("/camera"), scan=bb.get("/scan"), sent=bb.get("/sent"),
        request=getattr(_actuate(root), "requested", None), route=bb.get("/route") or Route(),
        goal=bb.get("/goal"), unsafe_reason=bb.get("/unsafe_reason") or "",
        abort_reason=bb.get("/abort_reason") or "", paused=bool(bb.get("/paused")),
        local_map=local_map.snapshot() if local_map is not None else None,
        nodes=node_states(root), depth=bb.get("/depth"))


def _actuate(root: py_trees.behaviour.Behaviour):
    from aroa_bt.behaviours.acting import Actuate

    for node in root.iterate():
        if isinstance(node, Actuate):
            return node
    return None
