"""Localisation in furnished rooms: how far from each waypoint the rover truly is when it says it arrived.

Worlds come from ``aroa_bt.testing.rooms`` (every kind, each drawn from a seed): laps round a
living-room table, two rooms through a door, a corridor out and back, an office serpentine, 30-60
m routes that end at the start, and an open hall with nothing in the camera's range. Each run is
a simulated mission (``--fast``, headless) with the default simulator flaws, for each tree, with
the localisation on (the default) and off (``params: {localisation: "off"}``; where the
parameter does not exist yet, off only, and the bench says so).

Printed per kind x tree x localisation: runs that arrive, runs with a collision, waypoints
skipped as unreachable, the median and worst true distance from the waypoints where the rover
said it arrived (every run's waypoints together; the rover says so within ``waypoint_radius`` of
its estimate, so the radius is in it), the median and worst distance of the estimate from the
truth there (the localisation's own error), the median and worst final heading error
(estimated less true), the median and worst match time and the median time of a build of the
field the matches are scored on (timed apart), the share of ticks tracking / degraded
/ lost, and whether the issue's goals hold (walls in view: median error <= 0.05 m, worst <= 0.10
m, heading within 1 deg, every run arrives, no collision, no waypoint skipped). Each run is
printed as it ends; ``--out`` writes every run's row as JSON.

    .venv/bin/python bench/bench_localisation.py [--seeds 1-5] [--kinds corridor,two_rooms]
        [--trees thesis,aroa] [--localisation on,off] [--jobs 2] [--out rows.json] [--failures]
        [--param waypoint_radius=0.04 ...]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from aroa_bt.core.params import Params  # noqa: E402
from aroa_bt.testing import rooms  # noqa: E402

SPEED = 0.1  # m/s: the rover's cruise, for the runs' time limits
#: The issue's goals where walls are in view: median and worst true error at waypoints (m),
#: the final heading error (deg).
GOAL_MEDIAN, GOAL_WORST, GOAL_HEADING = 0.05, 0.10, 1.0
HAS_LOCALISATION = "localisation" in {f.name for f in Params.schema()}


class LocalisationTally:
    """A view that counts the ticks in each localisation state and keeps each new match's time."""

    needs_snapshot = False

    def __init__(self) -> None:
        self.states: Counter[str] = Counter()
        self.match_ms: list[float] = []
        self.field_ms: list[float] = []
        #: At each waypoint reached: the estimate's distance from the truth (m), the
        #: localisation's own error (the true distance from the waypoint adds the radius to it).
        self.loc_errors: list[float] = []
        self._reached = 0
        self._matches = -1
        try:
            from aroa_bt.core.keys import LOCALISATION
        except ImportError:  # no localisation in this tree of the code
            LOCALISATION = None
        self._key = LOCALISATION

    def start(self, run) -> None:
        pass

    def update(self, run) -> None:
        import py_trees

        storage = py_trees.blackboard.Blackboard.storage
        route, pose = storage.get("/route"), storage.get("/pose")
        if route is not None and len(route.reached) < self._reached:
            self._reached = len(route.reached)  # a patrol's new lap
        if route is not None and pose is not None and len(route.reached) > self._reached:
            self._reached = len(route.reached)
            if not route.reached[-1].inserted and run.sim is not None:
                t = run.sim.true_pose
                self.loc_errors.append(math.hypot(pose.x - t.x, pose.y - t.y))
        loc = storage.get(self._key) if self._key else None
        if loc is None:
            return
        self.states[loc.state] += 1
        n = loc.accepted + loc.rejected
        if loc.match_ms is not None and n != self._matches:
            self.match_ms.append(float(loc.match_ms))
            self._matches = n

    def stop(self, run, result) -> None:
        # The field builds, timed apart from the matches (once per loc_field_refresh moved).
        self.field_ms = [t for n in getattr(run, "_localise", ()) for t in getattr(n, "field_times", ())]


def run_one(job: tuple[str, int, str, str, str, dict]) -> dict:
    try:
        return _run_one(*job)
    except Exception as e:  # one broken run is reported, not the end of the bench
        kind, seed, tree, loc, _, _ = job
        return {"kind": kind, "seed": seed, "tree": tree, "localisation": loc, "arrived": False, "collisions": 0,
                "skipped": 0, "errors_true": [], "final_error_true": None, "final_heading": None,
                "heading_errors": [], "match_ms": [], "field_ms": [], "states": {}, "reason": f"bench error: {e!r}",
                "sim_time": 0.0, "wall": 0.0, "route_m": 0.0, "waypoints": 0}


def _run_one(kind: str, seed: int, tree: str, loc: str, folder: str, extra: dict) -> dict:
    from aroa_bt.testing.missions import run_case

    case = rooms.make(kind, seed)
    length = rooms.route_length(case)
    params: dict = {"time_limit": round(2.5 * length / SPEED + 120.0), **extra}
    if loc == "off" and HAS_LOCALISATION:
        params["localisation"] = "off"
    tally = LocalisationTally()
    r, wall = run_case(case, tree, seed, Path(folder) / f"{tree}_{loc}", params, [tally])
    errors = [e for e in r.waypoint_errors if e.get("error_true_m") is not None]
    return {"kind": kind, "seed": seed, "tree": tree, "localisation": loc, "arrived": r.arrived,
            "collisions": int(r.collisions or 0), "skipped": len(r.skipped_waypoints),
            "errors_true": [e["error_true_m"] for e in errors],
            "heading_errors": [e["heading_error_deg"] for e in errors if e.get("heading_error_deg") is not None],
            "final_error_true": r.final_error_true_m, "final_heading": r.final_heading_error_deg,
            "match_ms": tally.match_ms, "field_ms": tally.field_ms, "loc_errors": tally.loc_errors, "states": dict(tally.states), "reason": r.reason,
            "sim_time": r.sim_time_s, "wall": wall, "route_m": length, "waypoints": len(case.route)}


def _median(xs: list[float]) -> float | None:
    return statistics.median(xs) if xs else None


def _f(v: float | None, spec: str, width: int) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return f"{'-':>{width}}"
    sign = spec[0] if spec[0] in "+- " else ""  # the sign goes before the width: "+6.2f"
    return f"{v:{sign}{width}{spec[len(sign):]}}"


def _line(row: dict) -> str:
    errs = row["errors_true"]
    return (f"{row['kind']:11} seed {row['seed']:2d} {row['tree']:6} loc {row['localisation']:3}: "
            f"{'arrived' if row['arrived'] else 'NOT arrived'}, {row['collisions']} coll, {row['skipped']} skipped, "
            f"{len(errs)}/{row['waypoints']} waypoints, true error median {_f(_median(errs), '.3f', 5)} "
            f"worst {_f(max(errs) if errs else None, '.3f', 5)} m, final heading {_f(row['final_heading'], '+.2f', 6)} deg, "
            f"sim {row['sim_time']:.0f} s, wall {row['wall']:.0f} s; {row['reason']}")


def _table(rows: list[dict], kinds: list[str], trees: list[str], locs: list[str]) -> None:
    print(f"\n{'kind':11} {'tree':6} {'loc':3} {'arrived':>7} {'coll':>5} {'skip':>4} {'err med':>7} {'err max':>7} "
          f"{'loc med':>7} {'loc max':>7} "
          f"{'hdg med':>7} {'hdg max':>7} {'match ms':>8} {'max ms':>7} {'field ms':>8} {'track/degr/lost %':>18} {'goals':>5}")
    for k in kinds:
        for t in trees:
            for lo in locs:
                rs = [r for r in rows if (r["kind"], r["tree"], r["localisation"]) == (k, t, lo)]
                if not rs:
                    continue
                errs = [e for r in rs for e in r["errors_true"]]
                locs_err = [e for r in rs for e in r.get("loc_errors", [])]
                heads = [abs(r["final_heading"]) for r in rs if r["final_heading"] is not None]
                match = [m for r in rs for m in r["match_ms"]]
                field = [m for r in rs for m in r.get("field_ms", [])]
                states = Counter()
                for r in rs:
                    states.update(r["states"])
                ticks = sum(states.values())
                share = ("/".join(f"{100 * states[s] / ticks:.0f}" for s in ("tracking", "degraded", "lost"))
                         if ticks and lo == "on" else "-")
                arrived, coll = sum(r["arrived"] for r in rs), sum(r["collisions"] > 0 for r in rs)
                skipped = sum(r["skipped"] for r in rs)
                med, worst = _median(errs), (max(errs) if errs else None)
                if k == "featureless":
                    goals = "n/a"
                else:
                    ok = (arrived == len(rs) and not coll and not skipped and med is not None and med <= GOAL_MEDIAN
                          and worst <= GOAL_WORST and heads and max(heads) <= GOAL_HEADING)
                    goals = "yes" if ok else "no"
                print(f"{k:11} {t:6} {lo:3} {arrived:3d}/{len(rs):<3d} {coll:5d} {skipped:4d} {_f(med, '.3f', 7)} "
                      f"{_f(worst, '.3f', 7)} {_f(_median(locs_err), '.3f', 7)} {_f(max(locs_err) if locs_err else None, '.3f', 7)} {_f(_median(heads), '.2f', 7)} {_f(max(heads) if heads else None, '.2f', 7)} "
                      f"{_f(_median(match), '.2f', 8)} {_f(max(match) if match else None, '.2f', 7)} {_f(_median(field), '.2f', 8)} "
                      f"{share:>18} {goals:>5}")


def seeds(text: str) -> list[int]:
    """``1-5`` or ``1,3,7`` (or both, ``1-3,9``)."""
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=seeds, default=seeds("1-5"), help="e.g. 1-5 or 1,3,7 (default 1-5)")
    ap.add_argument("--kinds", default=",".join(rooms.KINDS))
    ap.add_argument("--trees", default="thesis,aroa")
    ap.add_argument("--localisation", default="on,off", help="on, off or both (on needs the parameter)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, help="write every run's row here as JSON (rewritten after each run)")
    ap.add_argument("--failures", action="store_true", help="list every run that did not arrive, collided or skipped")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="a mission parameter for every run (repeatable), e.g. waypoint_radius=0.04")
    a = ap.parse_args()
    extra: dict = {}
    for item in a.param:
        name, eq, value = item.partition("=")
        if not eq or name not in {f.name for f in Params.schema()}:
            ap.error(f"--param: expected NAME=VALUE with a parameter of aroa_bt/core/params.py, got {item!r}")
        extra[name] = yaml.safe_load(value)
    kinds, trees, locs = a.kinds.split(","), a.trees.split(","), a.localisation.split(",")
    for k in kinds:
        if k not in rooms.KINDS:
            ap.error(f"--kinds: unknown kind {k!r}; expected some of {', '.join(rooms.KINDS)}")
    if not HAS_LOCALISATION and "on" in locs:
        print("the parameter `localisation` does not exist in aroa_bt/core/params.py yet: "
              "odometry only, the runs with the localisation on are left out\n")
        locs = [lo for lo in locs if lo != "on"] or ["off"]
    # Seeds outermost: a bench stopped early has every kind, tree and localisation on its first seeds.
    jobs = [(k, s, t, lo) for s in a.seeds for k in kinds for t in trees for lo in locs]
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as folder:
        t0 = time.perf_counter()
        with ProcessPoolExecutor(a.jobs) as pool:
            futures = [pool.submit(run_one, (*j, folder, extra)) for j in jobs]
            for i, fut in enumerate(as_completed(futures), 1):
                row = fut.result()
                rows.append(row)
                print(f"[{i}/{len(jobs)} {time.perf_counter() - t0:5.0f} s] {_line(row)}", flush=True)
                if a.out:
                    a.out.write_text(json.dumps(rows, indent=1))
        took = time.perf_counter() - t0
    print(f"\n{len(rows)} runs: {len(kinds)} kinds x {len(a.seeds)} seeds x {len(trees)} trees x "
          f"{len(locs)} localisation, {took:.0f} s wall, jobs {a.jobs}" + (f", params {extra}" if extra else ""))
    if not any(r["errors_true"] for r in rows):
        print("no run's result has waypoint_errors with a true error: the error columns are empty "
              "(final_error_true_m of each run is in its line above)")
    _table(rows, kinds, trees, locs)
    print("\nerr: true distance from each waypoint reached (m), all runs' waypoints together (the rover says it "
          "arrived within waypoint_radius of its estimate: the radius is in it); loc: the estimate's distance from the "
          "truth there (m); hdg: |final heading error| "
          "(deg); match: each scan match's time (ms; median, max); field: each build of the likelihood field the matches "
          "are scored on (ms, median; made again once the rover has moved loc_field_refresh); goals (walls in view): every run arrives, none collides or skips, "
          f"err median <= {GOAL_MEDIAN} m and worst <= {GOAL_WORST} m, hdg <= {GOAL_HEADING} deg")
    if a.failures:
        print()
        for r in sorted(rows, key=lambda r: (r["kind"], r["tree"], r["localisation"], r["seed"])):
            if not r["arrived"] or r["collisions"] or r["skipped"]:
                print(_line(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
