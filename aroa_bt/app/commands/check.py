"""aroa check MISSION: the pre-mission checks on the mission's own drivers, as a table of what
passed and what failed with the fix for each. Nothing moves."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_CODES = """exit codes:
  0    every check passed (warnings allowed)
  1    a check failed, or a device could not be opened; nothing moved
  2    bad input: the mission or an argument cannot be used"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check", help="check the rover, its sensors and the disk before a mission (nothing moves)",
                       epilog=EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mission", type=Path, metavar="MISSION", help="the mission YAML file")
    p.add_argument("--record", type=Path, metavar="FILE", help="check the free space for recording here")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from rich.console import Console

    from aroa_bt.app.mission import load_mission
    from aroa_bt.app.preflight import failures, run_checks, table
    from aroa_bt.app.rig import build_rig
    from aroa_bt.core.outputs import check_output_path

    mission = load_mission(args.mission)
    record = check_output_path(args.record, "recording (--record)")
    rig = build_rig(mission, fast=True)
    try:
        checks = run_checks(mission, rig, record)
    finally:
        rig.close()
    Console().print(table(checks))
    failed = failures(checks)
    if failed:
        print(f"aroa: {len(failed)} check(s) failed: {', '.join(c.name for c in failed)}", file=sys.stderr)
        return 1
    return 0
