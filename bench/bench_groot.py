"""What a Groot2 BLACKBOARD answer costs the interpreter, on the blackboards of a simulated box
avoidance (the main tree and its two subtrees, as Groot2 asks for them).

  .venv/bin/python bench/bench_groot.py [--seconds S] [--every N]

Each tick's blackboard is kept (a copy, as the publisher keeps it); the answers are then timed on
them in turn, every N ticks (Groot2 polls slower than the tree ticks): ``cold`` converts every
value (a new Dumper each answer: the cost with nothing carried over), ``warm`` carries the frozen
values over from the answer before (the publisher's way). Medians in ms, and warm / cold.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

import msgpack
import py_trees

from aroa_bt.app.groot.blackboard import Dumper
from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.runner import QuietView, Run

MISSION = Path(__file__).resolve().parents[1] / "missions" / "box_avoidance.yaml"
SPACES = ("/", "/Avoid", "/Follow")


class Keep(QuietView):
    def __init__(self) -> None:
        self.boards: list[dict] = []

    def update(self, run: Run) -> None:
        self.boards.append(py_trees.blackboard.Blackboard.storage.copy())


def answer(dumper: Dumper, storage: dict) -> bytes:
    return msgpack.packb(dumper.dump(storage, SPACES))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds of the mission")
    ap.add_argument("--every", type=int, default=3, help="an answer every N ticks (30 Hz ticks, 10 Hz polls)")
    args = ap.parse_args()
    mission = load_mission(MISSION)
    mission = dataclasses.replace(mission, params=mission.params.with_overrides(time_limit=args.seconds))
    keep = Keep()
    Run(mission, build_rig(mission, fast=True, seed=1)).execute([keep])
    boards = keep.boards[30::args.every]  # from 1 s in: the map and the camera are up
    cold, warm = [], []
    dumper = Dumper()
    for storage in boards:
        t = time.perf_counter()
        answer(Dumper(), storage)
        cold.append(time.perf_counter() - t)
        t = time.perf_counter()
        answer(dumper, storage)
        warm.append(time.perf_counter() - t)
    c, w = statistics.median(cold) * 1e3, statistics.median(warm) * 1e3
    print(f"{len(boards)} answers, every {args.every} ticks: cold {c:.3f} ms, warm {w:.3f} ms "
          f"(max {max(cold) * 1e3:.3f} / {max(warm) * 1e3:.3f}); warm / cold {w / c:.2f}")


if __name__ == "__main__":
    main()
