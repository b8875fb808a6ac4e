"""The tree as BehaviorTree.CPP numbers and writes it, mapped onto the running py_trees nodes.

BehaviorTree.CPP creates nodes depth first and numbers them from 1 in that order; a ``<SubTree>``
is a node of its own (uid before the nodes of its subtree), and each subtree instance is written as
its own ``<BehaviorTree ID=... _fullpath=...>``: the instance name, or ``ID::uid`` when unnamed,
under the path of the subtree that holds it. py_trees has no node for ``<SubTree>``: its status is
that of the subtree's root, as BehaviorTree.CPP's SubTreeNode returns its child's.
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import py_trees

from aroa_bt.app.tree import aroa_nodes, groot_models

_SUBTREE_TAGS = ("subtree", "subtreeplus")

# BehaviorTree.CPP 4's own node models: Groot2 knows these, the others go in TreeNodesModel.
BTCPP_BUILTINS = frozenset({
    "AlwaysFailure", "AlwaysSuccess", "AsyncFallback", "AsyncSequence", "Delay", "Fallback", "ForceFailure",
    "ForceSuccess", "IfThenElse", "Inverter", "KeepRunningUntilFailure", "LoopBool", "LoopDouble", "LoopInt",
    "LoopString", "Parallel", "ParallelAll", "Precondition", "ReactiveFallback", "ReactiveSequence", "Repeat",
    "RetryUntilSuccessful", "RunOnce", "Script", "ScriptCondition", "Sequence", "SequenceWithMemory",
    "SetBlackboard", "Sleep", "SubTree", "Switch2", "Switch3", "Switch4", "Switch5", "Switch6", "Timeout",
    "UnsetBlackboard", "WasEntryUpdated", "WhileDoElse", "SkipUnlessUpdated", "WaitValueUpdate",
    "EntryUpdatedAction", "EntryUpdatedDecorator",
})


@dataclass
class Subtree:
    """One subtree instance: BehaviorTree.CPP's ``Tree::Subtree``."""

    tree_id: str
    fullpath: str  # "" for the main tree
    #: Where py_trees keeps this instance's own blackboard keys.
    namespace: str
    #: (uid, the py_trees node whose status it shows), in creation order.
    nodes: list[tuple[int, py_trees.behaviour.Behaviour]] = field(default_factory=list)

    @property
    def name(self) -> str:
        """The name Groot2 asks blackboards by: the instance path, or the tree ID for the main tree."""
        return self.fullpath or self.tree_id


@dataclass
class GrootTree:
    xml: str
    subtrees: list[Subtree]
    #: Groot2's tree id: the same for the same tree, another when the tree changes.
    uuid: bytes

    def nodes(self) -> list[tuple[int, py_trees.behaviour.Behaviour]]:
        """Every node in BehaviorTree.CPP's status order: subtree by subtree, each in creation order."""
        return [n for s in self.subtrees for n in s.nodes]


def short(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def from_file(root: py_trees.behaviour.Behaviour, file: Path) -> GrootTree:
    """Number the tree built from ``file`` (its includes and subtrees expanded) as BehaviorTree.CPP does."""
    sources = behaviour_trees(file)
    main = ET.parse(file).getroot().attrib["main_tree_to_execute"]
    out = ET.Element("root", BTCPP_format="4")
    subtrees: list[Subtree] = []
    uid = 0
    tags: dict[str, str] = {}

    def instantiate(tree_id: str, fullpath: str, namespace: str, node: py_trees.behaviour.Behaviour) -> None:
        sub = Subtree(tree_id, fullpath, namespace)
        subtrees.append(sub)
        elem = ET.SubElement(out, "BehaviorTree", ID=tree_id, _fullpath=fullpath)
        step(list(sources[tree_id])[0], node, elem, sub)

    def step(src: ET.Element, node: py_trees.behaviour.Behaviour, parent: ET.Element, sub: Subtree) -> None:
        nonlocal uid
        uid += 1
        me = uid
        others = {k: v for k, v in src.attrib.items() if k not in ("name", "ID")}
        if src.tag.lower() in _SUBTREE_TAGS:
            tree_id, name = src.attrib["ID"], src.attrib.get("name")
            prefix = sub.fullpath + "/" if sub.fullpath else ""
            # As BehaviorTree.CPP 4.8 writes them: an instance named as its tree is ID::uid on its
            # SubTree node but keeps the name as its own path.
            node_path = prefix + (name if name and name != tree_id else f"{tree_id}::{me}")
            ET.SubElement(parent, src.tag, ID=tree_id, _fullpath=node_path, _uid=str(me), **others)
            sub.nodes.append((me, node))
            # py_trees names an unnamed instance itself: it is in the dotted name of the subtree's root.
            segment = name or node.name.split(".")[-2]
            instantiate(tree_id, prefix + (name or f"{tree_id}::{me}"), sub.namespace.rstrip("/") + "/" + segment, node)
            return
        name = src.attrib.get("name", src.tag)  # BehaviorTree.CPP's default; py_trees makes up another
        if "name" in src.attrib and short(node.name) != name:
            raise ValueError(f"the running tree does not match {file}: node {node.name!r} where <{src.tag} "
                             f"name=\"{name}\"> is")
        elem = ET.SubElement(parent, src.tag, name=name, _uid=str(me), **others)
        tags[src.tag] = kind(node)
        sub.nodes.append((me, node))
        kids = list(src)
        if len(kids) != len(node.children):
            raise ValueError(f"the running tree does not match {file}: {node.name!r} has {len(node.children)} "
                             f"children, <{src.tag} name=\"{name}\"> {len(kids)}")
        for k, c in zip(kids, node.children):
            step(k, c, elem, sub)

    instantiate(main, "", "/", root)
    out.append(_models(tags))
    return _finish(out, subtrees)


def behaviour_trees(file: Path, seen: set[Path] | None = None) -> dict[str, ET.Element]:
    """Every ``<BehaviorTree>`` by ID in ``file`` and the files it includes (already validated)."""
    seen = seen if seen is not None else {file.resolve()}
    root = ET.parse(file).getroot()
    trees = {bt.attrib.get("ID", ""): bt for bt in root.findall("BehaviorTree")}
    for inc in root:
        if inc.tag.lower() in ("include", "import"):
            src = inc.attrib.get("file") or inc.attrib.get("src") or inc.attrib.get("path")
            target = (file.parent / src).resolve()
            if target not in seen:
                seen.add(target)
                for tree_id, bt in behaviour_trees(target, seen).items():
                    trees.setdefault(tree_id, bt)
    return trees


def from_behaviours(root: py_trees.behaviour.Behaviour) -> GrootTree:
    """A tree built in code (no file): one BehaviorTree, each node tagged by its class."""
    out = ET.Element("root", BTCPP_format="4")
    sub = Subtree("Main", "", "/")
    uid = 0
    tags: dict[str, str] = {}

    def step(node: py_trees.behaviour.Behaviour, parent: ET.Element) -> None:
        nonlocal uid
        uid += 1
        tag = type(node).__name__
        tags[tag] = kind(node)
        elem = ET.SubElement(parent, tag, name=short(node.name), _uid=str(uid))
        sub.nodes.append((uid, node))
        for c in node.children:
            step(c, elem)

    step(root, ET.SubElement(out, "BehaviorTree", ID="Main", _fullpath=""))
    out.append(_models(tags))
    return _finish(out, [sub])


def kind(node: py_trees.behaviour.Behaviour) -> str:
    """The node's kind in Groot2's terms."""
    if isinstance(node, py_trees.composites.Composite):
        return "Control"
    if isinstance(node, py_trees.decorators.Decorator):
        return "Decorator"
    return getattr(node, "KIND", "Action")


def _models(tags: dict[str, str]) -> ET.Element:
    """TreeNodesModel of the nodes Groot2 cannot know: the AROA nodes (with their ports) and the others."""
    aroa = aroa_nodes()
    used = [(t, aroa[t]) for t in sorted(tags) if t in aroa]
    model = ET.fromstring(groot_models(used)).find("TreeNodesModel") if used else ET.Element("TreeNodesModel")
    for tag in sorted(set(tags) - set(aroa) - BTCPP_BUILTINS):
        ET.SubElement(model, tags[tag], ID=tag)
    return model


def _finish(out: ET.Element, subtrees: list[Subtree]) -> GrootTree:
    ET.indent(out, space="    ")
    # Empty elements as BehaviorTree.CPP writes them (<X/>, not <X />).
    xml = ET.tostring(out, encoding="unicode").replace(" />", "/>") + "\n"
    return GrootTree(xml=xml, subtrees=subtrees, uuid=hashlib.md5(xml.encode()).digest())


def for_run(run) -> GrootTree:
    """The model of a run's tree: from its file when it was loaded from one."""
    from aroa_bt.app.tree import resolve_tree

    try:
        return from_file(run.root, resolve_tree(run.mission.tree))
    except (ValueError, KeyError, IndexError):
        return from_behaviours(run.root)
