"""What Groot2 monitoring and the .btlog cost the tick, against the same tick without them, in one run.

    .venv/bin/python bench/bench_groot2.py [--ticks N] [--reps R] [--poll-hz HZ]

The box-avoidance mission on the simulator (fast clock), the same seed in turns without views and
with ``Groot2View`` + ``BtlogView``, while a Groot2-like client in another process asks STATUS and
BLACKBOARD at HZ (Groot2 itself polls a few times a second). Measured: the wall time of one tick plus
its views' updates (the simulator's step excluded), median over all ticks; the ratio is the cost.
Goal: <= 1.2x.
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def client(port: int, hz: float, stop, counts) -> None:
    """Groot2's part, in a process of its own as Groot2 is."""
    import zmq

    from aroa_bt.groot import protocol

    ctx = zmq.Context()
    sock = ctx.socket(zmq.REQ)
    sock.setsockopt(zmq.RCVTIMEO, 2000)
    sock.connect(f"tcp://127.0.0.1:{port}")
    n = 0
    while not stop.is_set():
        for frames in ([protocol.request_header(protocol.STATUS, n)],
                       [protocol.request_header(protocol.BLACKBOARD, n), b"AROA;Avoid;Follow"]):
            sock.send_multipart(frames)
            sock.recv_multipart()
            counts.value += 1
        n += 1
        stop.wait(1.0 / hz)
    ctx.destroy(linger=0)


def one_run(ticks: int, monitored: bool, poll_hz: float, tmp: Path) -> tuple[list[float], list[float], int]:
    from aroa_bt.groot.btlog import BtlogView
    from aroa_bt.groot.publisher import Groot2View
    from aroa_bt.mission import load_mission
    from aroa_bt.rig import build_rig
    from aroa_bt.runner import Run

    mission = load_mission(ROOT / "missions/box_avoidance.yaml")
    run = Run(mission, build_rig(mission, fast=True, seed=1))
    views = [Groot2View(0), BtlogView(tmp / "bench.btlog")] if monitored else []
    stop, counts, proc = multiprocessing.Event(), multiprocessing.Value("i", 0), None
    for v in views:
        v.start(run)
    if monitored:
        proc = multiprocessing.Process(target=client, args=(views[0].port, poll_hz, stop, counts), daemon=True)
        proc.start()
        time.sleep(0.5)  # connected and polling before the measure
    samples, updates = [], []
    try:
        for _ in range(ticks):
            t = time.perf_counter()
            run.tick()
            u = time.perf_counter()
            for v in views:
                v.update(run)
            end = time.perf_counter()
            samples.append(end - t)
            updates.append(end - u)
            run.clock.sleep(run.params.tick_period)  # the simulator steps here, outside the measure
    finally:
        stop.set()
        if proc is not None:
            proc.join()
        for v in views:
            v.stop(run, None)
        run.rig.close()
    return samples, updates, counts.value


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=100)
    ap.add_argument("--reps", type=int, default=6)
    ap.add_argument("--poll-hz", type=float, default=20.0)
    args = ap.parse_args()
    off, on, updates, requests = [], [], [], 0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.reps):
            off += one_run(args.ticks, False, args.poll_hz, Path(tmp))[0]
            samples, upd, n = one_run(args.ticks, True, args.poll_hz, Path(tmp))
            on += samples
            updates += upd
            requests += n
    base, mon = statistics.median(off) * 1e6, statistics.median(on) * 1e6
    print(f"tick + views, box avoidance, {len(off)} ticks each (median):")
    print(f"   without monitoring         {base:8.1f} us")
    print(f"   --groot2 0 --btlog FILE    {mon:8.1f} us   ({requests} Groot2 requests answered meanwhile)")
    print(f"   of which the two views' update()  {statistics.median(updates) * 1e6:6.1f} us")
    print(f"   ratio {mon / base:4.2f}   goal <= 1.2")


if __name__ == "__main__":
    sys.exit(main())
