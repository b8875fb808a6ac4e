"""aroa tree show NAME / aroa tree models: a tree as an outline or a Graphviz drawing, and the
Groot2 node models."""

from __future__ import annotations

import argparse
import shutil
import subprocess
from pathlib import Path

import py_trees
from py_trees.ports_utils import strip_trailing_uuid4

from aroa_bt.core.clock import ManualClock
from aroa_bt.core.errors import InputError
from aroa_bt.core.outputs import check_output_path

#: What each mark of the outline means (py_trees' own marks).
MARKS = {
    "sequence_without_memory": ("[-]", "sequence: children in order, from the first every tick"),
    "sequence_with_memory": ("{-}", "sequence with memory: resumes at the running child"),
    "selector_without_memory": ("[o]", "selector (fallback): the first child that does not fail"),
    "selector_with_memory": ("{o}", "selector with memory: resumes at the running child"),
    "parallel": ("/_/", "parallel: every child each tick"),
    "decorator": ("-^-", "decorator: changes its one child's result ([Type] as for leaves)"),
    "behaviour": ("-->", "action or condition; [Type] is the node type when the name differs"),
}

#: Drawings ``dot`` renders; any other name gets the DOT text itself.
RENDERED = (".svg", ".png", ".pdf")
GRAPHVIZ_HINT = "install Graphviz (Debian/Ubuntu: sudo apt install graphviz; macOS: brew install graphviz)"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tree", help="show a tree, or write the Groot2 node models")
    tsub = p.add_subparsers(dest="tree_command", required=True, metavar="ACTION")
    show = tsub.add_parser("show", help="print a tree (packaged name or XML path) with a legend of its marks")
    show.add_argument("name", metavar="TREE", help="e.g. aroa, gauss, or path/to/tree.xml")
    show.add_argument("--dot", type=Path, metavar="FILE",
                      help="also draw the tree with Graphviz: FILE.svg, .png or .pdf is rendered by Graphviz's "
                           "dot program, any other name (e.g. tree.dot) gets the DOT text")
    show.set_defaults(func=show_main)
    models = tsub.add_parser("models", help="write the Groot2 TreeNodesModel of the AROA nodes")
    models.add_argument("--out", type=Path, metavar="FILE", help="file to write (default: print)")
    models.set_defaults(func=models_main)


def _offline_context():
    """A context for building a tree to look at: no rover, nothing is ticked."""
    from aroa_bt.behaviours.context import make_context
    from aroa_bt.drivers.mock import MockRover, ScriptedObstacles

    clock = ManualClock()
    return make_context(clock, MockRover(clock), ScriptedObstacles(clock))


def short_name(node: py_trees.behaviour.Behaviour) -> str:
    """The node's own name, without the path of its parents the parser puts before it."""
    return strip_trailing_uuid4(node.name).rsplit(".", 1)[-1] or node.name


def _kind(node: py_trees.behaviour.Behaviour) -> str:
    if isinstance(node, py_trees.composites.Parallel):
        return "parallel"
    if isinstance(node, py_trees.decorators.Decorator):
        return "decorator"
    if isinstance(node, py_trees.composites.Sequence):
        return "sequence_with_memory" if node.memory else "sequence_without_memory"
    if isinstance(node, py_trees.composites.Selector):
        return "selector_with_memory" if node.memory else "selector_without_memory"
    return "behaviour"


def outline(root: py_trees.behaviour.Behaviour) -> list[str]:
    """The tree one node a line, indented by depth: mark, short name, and the node type of a leaf or
    a decorator where the name does not already say it."""
    lines: list[str] = []

    def add(node: py_trees.behaviour.Behaviour, depth: int) -> None:
        name = short_name(node)
        kind, mark = type(node).__name__, _kind(node)
        typed = mark in ("behaviour", "decorator") and kind != name
        label = f"{MARKS[mark][0]} {name}" + (f" [{kind}]" if typed else "")
        lines.append("    " * depth + label)
        for child in node.children:
            add(child, depth + 1)

    add(root, 0)
    return lines


def legend(root: py_trees.behaviour.Behaviour) -> list[str]:
    """What the marks used in this tree mean."""
    used = {_kind(n) for n in root.iterate()}
    return ["marks:"] + [f"  {mark}  {meaning}" for kind, (mark, meaning) in MARKS.items() if kind in used]


def dot_text(root: py_trees.behaviour.Behaviour) -> str:
    """The Graphviz DOT text of the tree, labelled with the short names."""
    graph = py_trees.display.dot_tree(root)
    names = {n.name: short_name(n) for n in root.iterate()}
    for node in graph.get_nodes():
        label = node.get("label")
        if label is None:
            continue
        text = label.strip('"')
        for full, short in sorted(names.items(), key=lambda kv: -len(kv[0])):
            if full in text:
                text = text.replace(full, short)
                break
        node.set("label", f'"{text}"')
    return graph.to_string()


def _dot_program(path: Path) -> str | None:
    """The ``dot`` program when ``path`` is a drawing to render; an InputError saying how to get
    Graphviz when it is missing."""
    if path.suffix.lower() not in RENDERED:
        return None
    program = shutil.which("dot")
    if program is None:
        raise InputError(path, "--dot", f"drawing a {path.suffix} needs Graphviz's dot program, which is not "
                         f"installed: {GRAPHVIZ_HINT}; or write the DOT text with --dot {path.with_suffix('.dot')}")
    return program


def write_dot(root: py_trees.behaviour.Behaviour, path: Path, program: str | None) -> None:
    text = dot_text(root)
    if program is None:
        path.write_text(text)
        return
    done = subprocess.run([program, f"-T{path.suffix.lower()[1:]}", "-o", str(path)], input=text.encode(),
                          capture_output=True, timeout=60)
    if done.returncode != 0:
        raise InputError(path, "--dot", f"Graphviz's dot could not draw the tree: "
                         f"{done.stderr.decode(errors='replace').strip()}")


def show_main(args: argparse.Namespace) -> int:
    from aroa_bt.app.tree import load_tree  # the behaviours, numpy, OpenCV: not for `aroa --help`

    dot_path = check_output_path(args.dot, "drawing (--dot)")
    program = _dot_program(dot_path) if dot_path else None
    root = load_tree(args.name, _offline_context(), relative_to=Path.cwd())
    print("\n".join(outline(root)))
    print()
    print("\n".join(legend(root)))
    if dot_path:
        write_dot(root, dot_path, program)
        print(f"wrote {dot_path}")
    return 0


def models_main(args: argparse.Namespace) -> int:
    from aroa_bt.app.tree import groot_models

    out = check_output_path(args.out, "node models (--out)")
    text = groot_models()
    if out:
        out.write_text(text)
        print(f"wrote {out}")
    else:
        print(text, end="")
    return 0
