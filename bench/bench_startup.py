"""Start-up time of ``aroa``, measured in this run: each case a fresh process, as on the rover.

    .venv/bin/python bench/bench_startup.py [--reps N]

Prints the median wall time of:
  * ``python -c pass``: the interpreter alone, the baseline;
  * ``import cv2`` and ``import numpy``: what the heavy libraries cost by themselves;
  * ``aroa --help`` and ``aroa service --print``: commands that need neither OpenCV nor the simulator;
  * the modules ``aroa run`` imports for a simulated mission, alone;
  * ``aroa run ... to the first tick``: from the process's start to the event log's first line,
    which the runner prints as the mission's loop starts (imports, the mission checked, the
    simulated rover and camera built, the tree loaded);
each with its ratio to the baseline, and which of cv2, numpy and the simulator each command
imports (``-X importtime``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
AROA = [PY, "-m", "aroa_bt.cli"]
MISSION = str(REPO / "missions" / "box_avoidance.yaml")
HEAVY = ("cv2", "numpy", "aroa_bt.drivers.sim")

CASES = {
    "python -c pass": [PY, "-c", "pass"],
    "import numpy": [PY, "-c", "import numpy"],
    "import cv2": [PY, "-c", "import cv2"],
    "aroa --help": AROA + ["--help"],
    "aroa service --print": AROA + ["service", "--print", "--mission", "/nonexistent/mission.yaml", "--user", "x"],
    # What `aroa run` imports for a simulated mission; the rest of its time to the first tick is building.
    "imports of aroa run (simulated)": [PY, "-c", "import aroa_bt.app.commands.run, aroa_bt.app.mission, aroa_bt.app.rig, "
                                        "aroa_bt.app.runner, aroa_bt.app.view, aroa_bt.drivers.sim"],
}
RUN = AROA + ["run", MISSION, "--fast", "--view", "log"]


def wall(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True, cwd=REPO)
    return time.perf_counter() - t0


def to_first_tick(argv: list[str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, cwd=REPO)
    line = proc.stdout.readline()
    t = time.perf_counter() - t0
    proc.terminate()  # SIGTERM: the run stops the simulated rover and ends
    proc.communicate()
    assert line.startswith(b"mission "), line
    return t


def imported(argv: list[str]) -> list[str]:
    env = {**os.environ, "PYTHONPROFILEIMPORTTIME": "1"}
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO, env=env)
    if argv is RUN:
        proc.stdout.readline()
        proc.terminate()
    _, err = proc.communicate()
    names = {line.rsplit("|", 1)[-1].strip() for line in err.decode().splitlines() if line.startswith("import time:")}
    return [m for m in HEAVY if m in names]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=7)
    args = ap.parse_args()
    times: dict[str, list[float]] = {name: [] for name in [*CASES, "aroa run ... to the first tick"]}
    for _ in range(args.reps):  # interleaved, so a busy moment affects every case alike
        for name, argv in CASES.items():
            times[name].append(wall(argv))
        times["aroa run ... to the first tick"].append(to_first_tick(RUN))
    base = statistics.median(times["python -c pass"])
    print(f"{'case':34s} {'median':>9s} {'x pass':>7s}  imports")
    for name, ts in times.items():
        med = statistics.median(ts)
        argv = CASES.get(name, RUN)
        heavy = "-" if argv[1] == "-c" else ", ".join(imported(argv)) or "none of " + ", ".join(HEAVY)
        print(f"{name:34s} {med * 1000:7.0f} ms {med / base:7.1f}  {heavy}")
    print(f"({args.reps} runs each, {PY})")


if __name__ == "__main__":
    main()
