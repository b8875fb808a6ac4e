"""``aroa run MISSION.yaml``: drive a mission (on the simulator unless the mission names hardware)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from aroa_bt.mission import load_mission
from aroa_bt.rig import build_rig
from aroa_bt.runner import Run


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a mission from a YAML file")
    p.add_argument("mission", type=Path, help="the mission YAML")
    p.add_argument("--view", choices=("live", "log", "quiet"), default=None,
                   help="live tree view (default on a terminal), event log (default otherwise) or nothing")
    p.add_argument("--fast", action="store_true", help="simulated time as fast as the machine allows")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulator (repeatable runs)")
    p.add_argument("--result", type=Path, help="write the result as JSON here")
    p.add_argument("--plot", type=Path, help="draw the run from above into this PNG")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from aroa_bt.view import make_view

    mission = load_mission(args.mission)  # every input checked before any driver opens
    # SIGTERM and a lost terminal (SIGHUP) end a mission like Ctrl-C: the runner sends STOP on the way out.
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.default_int_handler)
    rig = build_rig(mission, fast=args.fast, seed=args.seed)
    try:
        run = Run(mission, rig)
    except BaseException:
        rig.close()  # the devices are open: release them (nothing has been sent yet)
        raise
    result = run.execute(make_view(args.view))
    if args.result:
        args.result.write_text(json.dumps(result.to_json(), indent=2) + "\n")
    if args.plot:
        from aroa_bt.plot import plot_run

        plot_run(run, result, args.plot)
    if result.error:
        print(f"aroa: {result.reason}", file=sys.stderr)
    return result.exit_code
