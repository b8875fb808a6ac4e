"""``aroa tree show NAME`` / ``aroa tree models``: the trees as py_trees shows them, Graphviz, Groot2."""

from __future__ import annotations

import argparse
from pathlib import Path

import py_trees

from aroa_bt.clock import ManualClock
from aroa_bt.tree import groot_models, load_tree


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tree", help="show a tree, or write the Groot2 node models")
    tsub = p.add_subparsers(dest="tree_command", required=True, metavar="ACTION")
    show = tsub.add_parser("show", help="print a tree (packaged name or XML path)")
    show.add_argument("name", help="e.g. aroa, gauss, or path/to/tree.xml")
    show.add_argument("--dot", type=Path, help="also write the tree as Graphviz dot here")
    show.set_defaults(func=show_main)
    models = tsub.add_parser("models", help="write the Groot2 TreeNodesModel of the AROA nodes")
    models.add_argument("--out", type=Path, help="file to write (default: print)")
    models.set_defaults(func=models_main)


def _offline_context():
    """A context for building a tree to look at: no rover, nothing is ticked."""
    from aroa_bt.testing import MockRover, ScriptedObstacles, make_context

    clock = ManualClock()
    return make_context(clock, MockRover(clock), ScriptedObstacles(clock))


def show_main(args: argparse.Namespace) -> int:
    root = load_tree(args.name, _offline_context(), relative_to=Path.cwd())
    print(py_trees.display.unicode_tree(root))
    if args.dot:
        args.dot.write_text(py_trees.display.dot_tree(root).to_string())
        print(f"wrote {args.dot}")
    return 0


def models_main(args: argparse.Namespace) -> int:
    text = groot_models()
    if args.out:
        args.out.write_text(text)
    else:
        print(text, end="")
    return 0
