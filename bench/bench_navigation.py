"""Navigation in rooms harder than the thesis's box: both trees side by side on the same worlds.

Worlds come from ``aroa_bt.testing.worlds`` (every kind, each drawn from a seed). Each run is a
simulated mission (``--fast``) with the default simulator flaws. Printed per tree: runs that
arrive, runs with a collision, the mean BARN-style score (arrived x t_opt / clip(t, 2 t_opt,
8 t_opt), t_opt = shortest free path / 0.1 m/s; best 0.5), the median time over t_opt, and the
phantom stops on the empty floor per 3 m. A table per kind follows.

    .venv/bin/python bench/bench_navigation.py [--seeds 10] [--kinds gap,u_trap] [--trees thesis,aroa] [--jobs 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from aroa_bt.testing import worlds  # noqa: E402

SPEED = 0.1  # m/s: t_opt's speed


def run_one(args: tuple[str, int, str, str]) -> dict:
    try:
        return _run_one(*args)
    except Exception as e:  # one broken run is reported, not the end of the bench
        kind, seed, tree, _ = args
        return {"kind": kind, "seed": seed, "tree": tree, "arrived": False, "collided": False, "t": 0.0,
                "t_opt": 1.0, "score": 0.0, "stops": 0, "path": 0.0, "reason": f"bench error: {e!r}", "wall": 0.0}


def _run_one(kind: str, seed: int, tree: str, folder: str) -> dict:
    from aroa_bt.testing.missions import run_case

    case = worlds.make(kind, seed)
    length = worlds.shortest_path(case)
    t_opt = (length or 0.0) / SPEED
    limit = max(60.0, 10 * t_opt + 30)
    r, wall = run_case(case, tree, seed, folder, {"time_limit": limit})
    expected_skips = [list(map(lambda v: round(v, 3), case.route[i])) for i in case.unreachable]
    if case.unreachable:
        ok = not r.error and r.reason.startswith("failed safely: the route is done") and len(r.skipped_waypoints) == len(expected_skips)
    else:
        ok = r.arrived
    return {"kind": kind, "seed": seed, "tree": tree, "arrived": ok, "collided": bool(r.collisions),
            "t": r.sim_time_s, "t_opt": t_opt, "score": worlds.barn_score(ok and not r.collisions, r.sim_time_s, t_opt),
            "stops": r.stops, "path": r.path_length_m, "reason": r.reason, "wall": wall}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--kinds", default=",".join(worlds.KINDS))
    ap.add_argument("--trees", default="thesis,aroa")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--failures", action="store_true", help="list every run that did not arrive or collided")
    a = ap.parse_args()
    kinds, trees = a.kinds.split(","), a.trees.split(",")
    with tempfile.TemporaryDirectory() as folder:
        jobs = [(k, s, t, folder) for t in trees for k in kinds for s in range(a.first_seed, a.first_seed + a.seeds)]
        t0 = time.perf_counter()
        with ProcessPoolExecutor(a.jobs) as pool:
            rows = list(pool.map(run_one, jobs))
        took = time.perf_counter() - t0
    print(f"{len(rows)} runs, {len(kinds)} kinds x {a.seeds} seeds x {len(trees)} trees, {took:.0f} s wall\n")
    print(f"{'tree':8} {'arrived':>9} {'collided':>9} {'score':>6} {'t/t_opt':>8} {'phantom/3m':>11} {'wall s/run':>10}")
    for t in trees:
        rs = [r for r in rows if r["tree"] == t]
        arr = sum(r["arrived"] for r in rs)
        col = sum(r["collided"] for r in rs)
        ratio = statistics.median(r["t"] / r["t_opt"] for r in rs if r["arrived"] and r["t_opt"] > 0) if arr else float("nan")
        empty = [r for r in rs if r["kind"] == "empty_floor"]
        phantom = (sum(r["stops"] for r in empty) / max(sum(r["path"] for r in empty), 1e-9) * 3.0) if empty else float("nan")
        print(f"{t:8} {arr:4d}/{len(rs):<4d} {col:9d} {statistics.mean(r['score'] for r in rs):6.3f} {ratio:8.2f} "
              f"{phantom:11.2f} {statistics.median(r['wall'] for r in rs):10.2f}")
    print(f"\n{'kind':18}" + "".join(f" {t + ' arr':>11} {'coll':>4} {'score':>6}" for t in trees))
    for k in kinds:
        line = f"{k:18}"
        for t in trees:
            rs = [r for r in rows if r["tree"] == t and r["kind"] == k]
            line += (f" {sum(r['arrived'] for r in rs):5d}/{len(rs):<5d} {sum(r['collided'] for r in rs):4d}"
                     f" {statistics.mean(r['score'] for r in rs):6.3f}")
        print(line)
    if a.failures:
        print()
        for r in rows:
            if not r["arrived"] or r["collided"]:
                print(f"{r['tree']:7} {r['kind']:16} seed {r['seed']:3d}: {'COLLIDED ' if r['collided'] else ''}{r['reason']} (t {r['t']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
