"""aroa mission schema: the mission file's schema (JSON Schema), every key and what it means."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("mission", help="the mission file's schema")
    msub = p.add_subparsers(dest="mission_command", required=True, metavar="ACTION")
    s = msub.add_parser("schema", help="print the mission schema (JSON Schema; editors check missions with it)")
    s.add_argument("--out", type=Path, metavar="FILE", help="write it to FILE instead")
    s.set_defaults(func=schema_main)


def schema_main(args: argparse.Namespace) -> int:
    from aroa_bt.app.mission_schema import schema, write

    if args.out:
        write(args.out)
    else:
        print(json.dumps(schema(), indent=2))
    return 0
