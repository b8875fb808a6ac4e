"""aroa params: every parameter with its default, unit and meaning (and, for a tree, which it pins)."""

from __future__ import annotations

import argparse

from aroa_bt.core.params import describe


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("params", help="print every parameter with its default and unit")
    p.add_argument("--yaml", action="store_true", help="print as a YAML params: block for a mission")
    p.add_argument("--tree", metavar="TREE", help="mark the parameters this tree (a packaged tree's name or an XML "
                   "file) pins with a value of its own: a mission on it cannot set them")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    rows = describe()
    pinned: dict[str, str] = {}
    if args.tree:
        from aroa_bt.app.tree import pinned_parameters, resolve_tree

        for pin in pinned_parameters(resolve_tree(args.tree)):
            pinned[pin.param] = "; ".join(filter(None, (pinned.get(pin.param), str(pin))))
    if args.yaml:
        print("params:")
        for name, default, unit, doc in rows:
            if name in pinned:  # commented out: setting it would be an error
                print(f"  # {name}: pinned by the tree ({pinned[name]})")
            else:
                print(f"  {name}: {default}  # {unit}: {doc}")
        return 0
    from rich.console import Console  # not for `aroa --help`
    from rich.table import Table

    title = "AROA-BT parameters (override under `params:` in a mission)"
    table = Table(title=title + (f"; {args.tree} pins those marked" if args.tree else ""))
    for col in ("name", "default", "unit", "meaning"):
        table.add_column(col)
    for name, default, unit, doc in rows:
        if name in pinned:
            default, doc = f"pinned (default {default})", f"{doc}; the tree pins it: {pinned[name]}"
        table.add_row(name, default, unit, doc)
    Console(width=200).print(table) if args.tree else Console().print(table)
    return 0
