"""Benchmark of the browser console: the tick time with three browsers attached against none, in
one run, and what each browser receives.

    .venv/bin/python bench/bench_console.py [--mission missions/box_avoidance.yaml] [--window 2] [--chromium]

The mission runs on the simulator in real time with the console on a free port. Browsers attach
and leave in alternating windows (three at a time, then none), so both sides of the ratio see the
same mix of driving, stopping and avoiding. Each tick's wall time (``Run.tick``: the tree with its
sensing and detection) is labelled by how many browsers were attached. The browsers are, by
default, WebSocket clients in another process that read and parse every message as the page does,
at the lowest CPU priority: a browser runs on the operator's laptop or phone, not on the rover's
board, so its own work must not be charged to the tick. ``--chromium`` uses three real pages in
Debian's chromium instead: Playwright's driver and chromium run in another process at the lowest
priority on the last core, and the mission on the others (on a small machine, chromium's drawing
next to the tick would measure chromium, not the console).
Prints the medians, their ratio (the console asks <= 1.1) and each browser's rates.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BROWSERS = 3

CLIENTS = r"""
import asyncio, json, os, sys, time
os.nice(19)
from urllib.parse import urlsplit
from websockets.asyncio.client import connect
url, window, n = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
u = urlsplit(url)
async def browser(stop_at):
    async with connect(f"ws://{u.netloc}/ws?{u.query}", origin=f"http://{u.netloc}", max_size=2**22) as ws:
        while time.monotonic() < stop_at:
            try:
                json.loads(await asyncio.wait_for(ws.recv(), max(0.01, stop_at - time.monotonic())))
            except asyncio.TimeoutError:
                break
async def main():
    while True:
        try:
            await asyncio.gather(*(browser(time.monotonic() + window) for _ in range(n)))
        except Exception:
            return  # the mission is over
        await asyncio.sleep(window)
asyncio.run(main())
"""


CHROMIUM_CLIENTS = r"""
import os, sys, time
os.nice(19)  # Playwright's driver and chromium inherit it, and the core below
os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
from playwright.sync_api import sync_playwright
url, window, n = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
args = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
with sync_playwright() as pw:
    b = pw.chromium.launch(executable_path="/usr/bin/chromium", args=args)
    try:
        while True:
            ctx = b.new_context(viewport={"width": 1280, "height": 900})
            for _ in range(n):
                ctx.new_page().goto(url)
            time.sleep(window)
            ctx.close()
            time.sleep(window)
    except Exception:
        pass  # the mission is over
    b.close()
"""


def one_run(mission_path: Path, window: float, chromium: bool) -> dict:
    """One mission with browsers coming and going: tick times by window, the browsers' stats."""
    import io

    from aroa_bt.app.console.auth import new_token
    from aroa_bt.app.console.view import ConsoleView
    from aroa_bt.app.mission import load_mission
    from aroa_bt.app.rig import build_rig
    from aroa_bt.app.runner import Run

    mission = load_mission(mission_path)
    run = Run(mission, build_rig(mission, fast=False))
    view = ConsoleView("127.0.0.1", 0, new_token(), params=mission.params, stream=io.StringIO())
    server = view.server
    windows: list[tuple[int, list[float]]] = []  # (browsers attached, tick times s), in order
    tick = run.tick

    def timed_tick():
        attached = server.browsers
        t = time.perf_counter()
        status = tick()
        dt = time.perf_counter() - t
        if attached == server.browsers and attached in (0, BROWSERS):  # not while browsers come or go
            if not windows or windows[-1][0] != attached:
                windows.append((attached, []))
            windows[-1][1].append(dt)
        return status

    run.tick = timed_tick
    clients = subprocess.Popen([sys.executable, "-c", CHROMIUM_CLIENTS if chromium else CLIENTS, view.url,
                                str(window), str(BROWSERS)])
    if chromium and len(os.sched_getaffinity(0)) > 1:  # the rover's side keeps the other cores
        os.sched_setaffinity(0, os.sched_getaffinity(0) - {max(os.sched_getaffinity(0))})
    try:
        result = run.execute([view])
    finally:
        clients.terminate()
        clients.wait(10)
    print(f"  {mission.name}: {result.reason}; {result.ticks} ticks in {result.wall_time_s:.1f} s wall; "
          f"console thread CPU {server.cpu_s / result.wall_time_s * 100:.1f} % of a core"
          + (f"; console errors {list(server.errors)}" if server.errors else ""))
    full = [s for s in server.stats if s.until is not None and s.until - s.since >= 0.8 * window]
    return {"windows": windows, "stats": full, "limit": mission.params.console_max_rate}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", type=Path, default=ROOT / "missions" / "box_avoidance.yaml")
    ap.add_argument("--window", type=float, default=1.0, help="seconds with browsers, then without")
    ap.add_argument("--runs", type=int, default=3, help="missions, pooled")
    ap.add_argument("--chromium", action="store_true", help="three pages in Debian's chromium")
    args = ap.parse_args()
    kind = "chromium pages" if args.chromium else "WebSocket clients in another process, nice 19"
    print(f"console bench: {args.runs} runs of {args.mission.name} in real time, {BROWSERS} browsers ({kind}) "
          f"attached in alternate {args.window:g} s windows")
    windows, stats, limit = [], [], 200.0
    for _ in range(args.runs):
        r = one_run(args.mission, args.window, args.chromium)
        windows.append(r["windows"])
        stats += r["stats"]
        limit = r["limit"]
    by = {k: [dt for ws in windows for n, w in ws if n == k for dt in w] for k in (0, BROWSERS)}
    if not by[0] or not by[BROWSERS]:
        print(f"no ticks with {'no browser' if not by[0] else f'{BROWSERS} browsers'} attached: the browsers "
              "did not come in time (a longer --window or mission)")
        return 1
    none, three = (statistics.median(by[k]) * 1e3 for k in (0, BROWSERS))
    print(f"tick time, median: no browser {none:.3f} ms ({len(by[0])} ticks), "
          f"{BROWSERS} browsers {three:.3f} ms ({len(by[BROWSERS])} ticks): ratio {three / none:.3f} (<= 1.1)")
    # The machine's other load drifts slowly: each window against the one before it cancels that.
    pairs = [statistics.median(b[1]) / statistics.median(a[1]) for ws in windows for a, b in zip(ws, ws[1:])
             if a[0] == 0 and b[0] == BROWSERS and len(a[1]) >= 5 and len(b[1]) >= 5]
    if pairs:
        print(f"median ratio of adjacent windows ({len(pairs)} pairs): {statistics.median(pairs):.3f}")
    if stats:
        med = {k: statistics.median(s.rates()[k] for s in stats) for k in ("states", "depths", "maps", "bytes")}
        print(f"per browser, median over {len(stats)} connections: state {med['states']:.1f} Hz, depth image "
              f"{med['depths']:.1f} Hz, map {med['maps']:.1f} Hz, {med['bytes'] / 1000:.1f} kB/s "
              f"(max {max(s.rates()['bytes'] for s in stats) / 1000:.1f} kB/s; limit {limit:g} kB/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
