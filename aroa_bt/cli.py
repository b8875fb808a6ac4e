"""aroa: the AROA rover's mission executive: run missions, show trees, detect obstacles, calibrate the camera."""

from __future__ import annotations

import argparse
import importlib
import sys

from aroa_bt.errors import InputError

#: Subcommands, each a module of ``aroa_bt.commands`` with ``register(subparsers)``.
COMMANDS = ("run", "params", "tree", "detect", "calibrate")

EXIT_ARRIVED, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aroa", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"aroa_bt.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as e:
        print(f"aroa: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("aroa: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
