"""Load time of a mission with many inline waypoints, measured in this run.

    .venv/bin/python bench/bench_inputs.py [--waypoints N] [--reps R]

Prints the median wall time of reading a mission of N inline waypoints (default 100,000) with:
  * ``safe_load``: PyYAML's pure-Python ``yaml.safe_load``, the baseline (what missions were read
    with before);
  * ``pure-Python loader``: the project's loader (duplicate keys refused, YAML 1.2 floats) on the
    pure-Python parser, the fallback where PyYAML has no libyaml;
  * ``C loader``: the same on libyaml's parser (``CSafeLoader``), what ``parse_yaml`` uses;
  * ``load_mission``: the whole check of the mission with the C loader (every waypoint checked);
and the ratios against the baseline.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import yaml

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import Loader, PurePythonLoader, parse_yaml
from aroa_bt.app.mission import load_mission


def mission_text(n: int) -> str:
    points = ", ".join(f"[{(i % 7) * 0.25:g}, {i * 0.01:.2f}]" for i in range(n))
    return f"tree: aroa\nwaypoints: [{points}]\n"


def median_time(fn, reps: int) -> tuple[float, float]:
    """Median wall and CPU seconds (CPU time is steadier on a shared machine)."""
    wall, cpu = [], []
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--waypoints", type=int, default=100_000)
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    text = mission_text(args.waypoints)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "many.yaml"
        path.write_text(text)
        cases = [
            ("safe_load", lambda: yaml.safe_load(text)),
            ("pure-Python loader", lambda: parse_yaml(text, path, PurePythonLoader)),
            ("C loader", lambda: parse_yaml(text, path, Loader)),
            ("load_mission", lambda: load_mission(path)),
        ]
        print(f"{args.waypoints} inline waypoints ({len(text) / 1e6:.1f} MB), median of {args.reps}; "
              f"C loader: {Loader.__mro__[1].__name__}")
        base = None
        for name, fn in cases:
            try:
                wall, cpu = median_time(fn, args.reps)
            except InputError as e:  # e.g. a packaged tree being edited: the loaders are still measured
                print(f"  {name:20s} not measured: {e}")
                continue
            base = base or (wall, cpu)
            print(f"  {name:20s} wall {wall:6.2f} s (x{base[0] / wall:4.1f})   CPU {cpu:6.2f} s "
                  f"(x{base[1] / cpu:4.1f} faster than safe_load)")


if __name__ == "__main__":
    main()
