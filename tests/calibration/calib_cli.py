"""Run ``aroa`` in-process as the user would, for end-to-end tests of ``aroa calibrate``."""

from __future__ import annotations

import argparse

from aroa_bt import cli


def run(argv: list[str]) -> int:
    """``aroa_bt.cli.main(argv)``. Should another team's command module fail to import (the CLI
    imports every one at start), the calibrate command runs through its own parser instead, with
    the CLI's handling of bad input (exit 2)."""
    try:
        cli.build_parser()
    except ImportError as e:
        if "calibrate" in str(e):
            raise
        from aroa_bt.app.commands import calibrate
        from aroa_bt.core.errors import InputError

        parser = argparse.ArgumentParser(prog="aroa")
        calibrate.register(parser.add_subparsers(dest="command", required=True))
        args = parser.parse_args(argv)
        try:
            return int(args.func(args) or 0)
        except InputError:
            return cli.EXIT_BAD_INPUT
    return cli.main(argv)
