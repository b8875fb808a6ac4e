"""What the AROA trees rely on in py_trees' experimental XML parser (the version pinned)."""

from __future__ import annotations

import py_trees

from aroa_bt.behaviours.base import AroaBehaviour
from aroa_bt.behaviours.path import NextWaypoint
from aroa_bt.app.tree import load_tree
from aroa_bt.testing.kit import make_kit


def nodes(root, cls):
    return [n for n in root.iterate() if isinstance(n, cls)]


def test_pinned_version():
    assert py_trees.version.__version__ == "2.6.0"


def test_subtree_ports_are_remapped_to_the_parents_keys():
    kit = make_kit()
    root = kit.load()
    nxt = nodes(root, NextWaypoint)[0]
    route_port = next(iter(NextWaypoint.input_ports()))
    # Remapped through <SubTree ID="FollowPath" name="Follow" route="{route}">: the root's key.
    assert nxt._get_blackboard_key(route_port) == f"/{route_port}"
    # Not remapped: the subtree's own namespace (the instance name "Follow").
    assert nxt._get_blackboard_key("goal") == "/Follow/goal"


def test_include_memory_and_decorators_are_honoured():
    kit = make_kit()
    root = kit.load()
    by_name = {n.name.rsplit(".", 1)[-1]: n for n in root.iterate()}
    # FollowPath comes from the included path_following.xml.
    assert "FollowPath" in by_name and "TurnToBearing" in by_name
    assert by_name["Avoidance"].memory is True and by_name["Mission"].memory is False
    assert by_name["Aligned"].memory is True and by_name["Steer"].memory is False
    assert isinstance(by_name["AvoidThenGoOn"], py_trees.decorators.SuccessIsRunning)
    assert isinstance(by_name["Unsafe"], py_trees.decorators.Inverter)


def test_every_leaf_gets_the_injected_context():
    kit = make_kit()
    for tree in ("aroa", "gauss"):
        root = load_tree(tree, kit.ctx)
        leaves = nodes(root, AroaBehaviour)
        assert leaves and all(leaf.ctx is kit.ctx for leaf in leaves)
        names = [n.name for n in root.iterate()]
        assert len(names) == len(set(names))
