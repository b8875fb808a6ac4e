"""Cost of the route over the whole map (``aroa_bt.perception.map_route``) on a large loaded map.

    .venv/bin/python bench/bench_map_route.py [--size 50] [--reps 7]

The map: a ``size`` x ``size`` m office loaded as a prior, rooms of 5 x 5 m in a grid, each wall
with a 0.9 m door at a place drawn from a seed; the rover in the corner room, the goal in the
opposite one (a way through a dozen doors). Printed, medians of ``reps``:

* on the tick's thread: a strip of the whole map's coarse grid (read a strip a tick when a plan
  is needed: the median and the slowest strip, and the whole grid at once for comparison), and
  the check of a route ahead (the straight leg from corner to corner, 2 m at a time, every
  ``map_route_period``);
* on the worker: the plan;
* what the worker's plan costs the tick: the local map's update of a frame, and some Python work
  (the tree's leaves are Python: the worker's Python holds the interpreter's lock), each timed
  alone and while plans run beside it.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from aroa_bt.core.clock import ManualClock  # noqa: E402
from aroa_bt.core.params import Params  # noqa: E402
from aroa_bt.drivers.mock import ScriptedObstacles  # noqa: E402
from aroa_bt.drivers.rover import Pose  # noqa: E402
from aroa_bt.perception.local_map import LocalMap  # noqa: E402
from aroa_bt.perception.map_route import GridBuilder, coarse_map, plan_route, route_blocked  # noqa: E402
from aroa_bt.testing.maps import wide_face, with_wide  # noqa: E402


def office(p: Params, size: float, seed: int = 1) -> tuple[np.ndarray, tuple[int, int]]:
    """Log-odds of the office (free floor, occupied walls 0.1 m thick), corner at cell (0, 0)."""
    rng = np.random.default_rng(seed)
    res = p.map_resolution
    n = int(round(size / res))
    l = np.full((n, n), p.map_logodds_min, np.float32)
    room, t, door = int(round(5.0 / res)), int(round(0.1 / res)), int(round(0.9 / res))
    for k in range(0, n, room):
        l[k:k + t, :] = p.map_logodds_max  # walls along x
        l[:, k:k + t] = p.map_logodds_max  # walls along y
    l[-t:, :] = l[:, -t:] = p.map_logodds_max
    for a in range(room, n - 1, room):  # a door in each wall between two rooms
        for b in range(0, n - room + 1, room):
            d = b + t + int(rng.integers(0, room - t - door))
            l[a:a + t, d:d + door] = p.map_logodds_min
            d = b + t + int(rng.integers(0, room - t - door))
            l[d:d + door, a:a + t] = p.map_logodds_min
    return l, (0, 0)


def median_ms(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=float, default=50.0, help="side of the office, m")
    ap.add_argument("--reps", type=int, default=7)
    args = ap.parse_args()
    p = Params()
    m = LocalMap(p)
    m.load_prior(*office(p, args.size))
    rover, goal = (2.5, 2.5), (args.size - 2.5, args.size - 2.5)
    pose = Pose(*rover, 45.0)
    scan = with_wide(ScriptedObstacles(ManualClock(), p).clear(), wide_face(p, 0.0, 1, 1.5, -0.5, 0.5))
    m.update(pose, scan, (), 0.0)

    grid = coarse_map(m, p, rover, goal)
    build = median_ms(lambda: coarse_map(m, p, rover, goal), args.reps)
    strips = []
    for _ in range(args.reps):
        builder, done = GridBuilder(m, p, rover, goal), None
        while done is None:
            t = time.perf_counter()
            done = builder.step(m)
            strips.append(time.perf_counter() - t)
    n_strips = len(strips) // args.reps
    check = median_ms(lambda: route_blocked(m, p, [rover, goal]), args.reps)
    way = plan_route(grid, p, rover, goal)
    plan = median_ms(lambda: plan_route(grid, p, rover, goal), args.reps)

    seq = [1]

    def frame() -> None:
        seq[0] += 1
        m.update(pose, with_wide(scan, wide_face(p, float(seq[0]), seq[0], 1.5, -0.5, 0.5)), (0.5, math.nan),
                 seq[0] * 0.033)

    def python() -> None:  # the tree's leaves are Python: the worker's Python holds the GIL
        sum(i * i for i in range(20000))

    alone = median_ms(frame, 60)
    py_alone = median_ms(python, 60)
    busy = threading.Event()

    def worker() -> None:
        while not busy.is_set():
            plan_route(grid, p, rover, goal)

    th = threading.Thread(target=worker)
    th.start()
    try:
        beside = median_ms(frame, 60)
        py_beside = median_ms(python, 60)
    finally:
        busy.set()
        th.join()

    print(f"office {args.size:g} x {args.size:g} m, rooms of 5 m: fine map {m.lasting_extent()[1]} cells of "
          f"{p.map_resolution:g} m, coarse grid {grid.shape} of {grid.resolution:g} m")
    print(f"way: {'none' if way is None else f'{way.length:.1f} m, {len(way.points)} points ({way.counts})'}")
    print(f"{'':40s} {'median ms':>10s}")
    print(f"{'tick: a strip of the grid (' + str(n_strips) + ' strips)':40s} {statistics.median(strips) * 1e3:10.1f}")
    print(f"{'tick: the slowest strip':40s} {max(strips) * 1e3:10.1f}")
    print(f"{'(the whole grid at once)':40s} {build:10.1f}")
    print(f"{'tick: the corner-to-corner leg checked':40s} {check:10.2f}")
    print(f"{'worker: the plan':40s} {plan:10.1f}")
    print(f"{'tick: a map update alone':40s} {alone:10.2f}")
    print(f"{'tick: a map update beside a plan':40s} {beside:10.2f}")
    print(f"{'tick: Python work alone':40s} {py_alone:10.2f}")
    print(f"{'tick: Python work beside a plan':40s} {py_beside:10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
