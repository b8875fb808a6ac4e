"""The tick with ``--record`` on against off, in this one run.

    .venv/bin/python bench/bench_formats.py [--seconds S] [--reps R] [--pace P]

Runs the box-avoidance mission in the simulator ``2 R`` times, alternating a plain run and a run
recording into an MCAP file (every depth frame, as ``aroa run --record``). Each iteration of the
runner's loop is timed from the start of the tick to the end of the views' updates: what
recording adds to the tick thread (the queue, and the writer thread's share of the interpreter).
``--pace 1`` runs in real time as on the rover (the writer keeps up); the default ``0`` runs as
fast as the machine allows, the writer's worst case (it falls behind and drops, counted).

Prints the median tick of each and the ratio. Goal: ratio <= 1.2.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path

from aroa_bt.mission import load_mission
from aroa_bt.recording.mcap_writer import McapRecorder
from aroa_bt.rig import build_rig
from aroa_bt.runner import Run

MISSION = Path(__file__).resolve().parents[1] / "missions" / "box_avoidance.yaml"


class TickTimer:
    """The last view: the time from the start of the tick to the end of every view's update."""

    def __init__(self, run: Run) -> None:
        self.times: list[float] = []
        self._t0 = 0.0
        tick = run.tick

        def timed_tick():
            self._t0 = time.perf_counter()
            return tick()

        run.tick = timed_tick

    def start(self, run) -> None:
        pass

    def update(self, run) -> None:
        self.times.append(time.perf_counter() - self._t0)

    def stop(self, run, result) -> None:
        pass


def one(seconds: float, pace: float, record: Path | None) -> tuple[list[float], int, int]:
    mission = load_mission(MISSION)
    mission = dataclasses.replace(mission, params=mission.params.with_overrides(time_limit=seconds))
    rig = build_rig(mission, fast=True)
    rig.clock.pace = pace
    run = Run(mission, rig)
    timer = TickTimer(run)
    recorder = McapRecorder(record) if record is not None else None
    run.execute([*([recorder] if recorder else []), timer])
    frames = recorder.written["/camera/depth"] if recorder else 0
    return timer.times, (recorder.dropped if recorder else 0), frames


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0, help="simulated seconds of each run")
    ap.add_argument("--reps", type=int, default=2, help="runs of each kind, alternating")
    ap.add_argument("--pace", type=float, default=0.0, help="wall seconds per simulated second (0: as fast as possible)")
    args = ap.parse_args(argv)
    off: list[float] = []
    on: list[float] = []
    dropped = frames = 0
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.reps):
            off += one(args.seconds, args.pace, None)[0]
            times, d, n = one(args.seconds, args.pace, Path(tmp) / f"run{rep}.mcap")
            on += times
            dropped, frames = dropped + d, frames + n
            size = (Path(tmp) / f"run{rep}.mcap").stat().st_size
    m_off, m_on = statistics.median(off), statistics.median(on)
    print(f"tick, record off: median {1e3 * m_off:.3f} ms over {len(off)} ticks")
    print(f"tick, record on : median {1e3 * m_on:.3f} ms over {len(on)} ticks "
          f"({frames} depth frames written, {dropped} snapshots dropped; last file {size / 1e6:.0f} MB)")
    ratio = m_on / m_off
    print(f"ratio on/off: {ratio:.3f} (goal <= 1.2)")
    return 0 if ratio <= 1.2 else 1


if __name__ == "__main__":
    sys.exit(main())
