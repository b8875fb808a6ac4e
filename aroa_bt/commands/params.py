"""aroa params: every parameter with its default, unit and meaning."""

from __future__ import annotations

import argparse

from aroa_bt.params import describe


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("params", help="print every parameter with its default and unit")
    p.add_argument("--yaml", action="store_true", help="print as a YAML params: block for a mission")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    rows = describe()
    if args.yaml:
        print("params:")
        for name, default, unit, doc in rows:
            print(f"  {name}: {default}  # {unit}: {doc}")
        return 0
    from rich.console import Console  # not for `aroa --help`
    from rich.table import Table

    table = Table(title="AROA-BT parameters (override under `params:` in a mission)")
    for col in ("name", "default", "unit", "meaning"):
        table.add_column(col)
    for row in rows:
        table.add_row(*row)
    Console().print(table)
    return 0
