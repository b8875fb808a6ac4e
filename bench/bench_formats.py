"""The tick with ``--record``, with Groot2's tools, and with both, against none of them, in this one run.

    .venv/bin/python bench/bench_formats.py [--seconds S] [--reps R] [--pace P] [--poll-hz HZ]

Runs the box-avoidance mission in the simulator ``4 R`` times, in turns: plain; ``--record`` (an
MCAP file, as ``aroa run --record`` writes it: depth frames at the ``record_depth_rate``
parameter); ``--groot2 0 --btlog`` (the Groot2 publisher, with a Groot2-like client in another
process asking STATUS and BLACKBOARD at HZ, as Groot2 polls, and the .btlog); and all of them.
Each iteration of the runner's loop is timed from the start of the tick to the end of the views'
updates: what the views add to the tick (their ``update()``, and their threads' and processes'
share of the interpreter and the cores). ``--pace 1`` runs in real time as on the rover; the
default ``0`` runs as fast as the machine allows, the recorder's worst case (its writer may fall
behind; what its queue cannot hold is dropped, and counted).

Prints the median tick of each and its ratio to the plain runs'. Goal: every ratio <= 1.2 (the
exit status is 1 when one is not).
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import statistics
import sys
import tempfile
import time
from pathlib import Path

from aroa_bt.app.groot.btlog import BtlogView
from aroa_bt.app.groot.publisher import Groot2View
from aroa_bt.app.mission import load_mission
from aroa_bt.app.recording.options import recorder_views
from aroa_bt.app.rig import build_rig
from aroa_bt.app.ros2.names import qualified
from aroa_bt.app.ros2.stream import DEPTH_IMAGE
from aroa_bt.app.runner import Run

MISSION = Path(__file__).resolve().parents[1] / "missions" / "box_avoidance.yaml"
KINDS = {"plain": (), "--record": ("record",), "--groot2 0 --btlog": ("groot2",),
         "--record --groot2 0 --btlog": ("record", "groot2")}
GOAL = 1.2


class TickTimer:
    """The last view: the time from the start of the tick to the end of every view's update."""

    def __init__(self, run: Run) -> None:
        self.times: list[float] = []
        self._t0 = 0.0
        tick = run.tick

        def timed_tick(*args, **kwargs):
            self._t0 = time.perf_counter()
            return tick(*args, **kwargs)

        run.tick = timed_tick

    def start(self, run) -> None:
        pass

    def update(self, run) -> None:
        self.times.append(time.perf_counter() - self._t0)

    def stop(self, run, result) -> None:
        pass


def poll(port: int, hz: float, stop, answered) -> None:
    """Groot2's part, in a process of its own as Groot2 is."""
    import zmq

    from aroa_bt.app.groot import protocol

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
            answered.value += 1
        n += 1
        stop.wait(1.0 / hz)
    ctx.destroy(linger=0)


class Groot2Watched:
    """``--groot2 0`` with Groot2 watching: the publisher's view, and a client in another process
    that has had its first answers before the first tick and stops before the publisher does."""

    def __init__(self, hz: float) -> None:
        self.groot2 = Groot2View(0)
        mp = multiprocessing.get_context("spawn")  # no fork of a process with ZeroMQ's threads
        self._stop, self.answered = mp.Event(), mp.Value("i", 0)
        self._client = mp.Process(target=poll, args=(self.groot2.port, hz, self._stop, self.answered), daemon=True)

    def start(self, run) -> None:
        self.groot2.start(run)
        self._client.start()
        deadline = time.monotonic() + 30
        while self.answered.value < 2 and time.monotonic() < deadline:
            time.sleep(0.01)

    def update(self, run) -> None:
        self.groot2.update(run)

    def stop(self, run, result) -> None:
        self._stop.set()
        self._client.join()
        self.groot2.stop(run, result)


@dataclasses.dataclass
class Measured:
    times: list[float]
    frames: int = 0
    dropped: int = 0
    answered: int = 0
    size: int = 0


def one(kind: tuple[str, ...], seconds: float, pace: float, poll_hz: float, tmp: Path) -> Measured:
    mission = load_mission(MISSION)
    mission = dataclasses.replace(mission, params=mission.params.with_overrides(time_limit=seconds))
    rig = build_rig(mission, fast=True, seed=1)
    rig.clock.pace = pace
    run = Run(mission, rig)
    views: list = []
    recorder = watched = None
    if "groot2" in kind:
        watched = Groot2Watched(poll_hz)
        views += [BtlogView(tmp / "run.btlog"), watched]
    if "record" in kind:
        (recorder,) = recorder_views(argparse.Namespace(record=tmp / "run.mcap", record_depth_rate=None),
                                     mission)
        views.append(recorder)
    timer = TickTimer(run)
    run.execute([*views, timer])
    out = Measured(timer.times)
    if recorder is not None:
        out.frames, out.dropped, out.size = recorder.written[qualified(recorder.ros2.namespace, DEPTH_IMAGE)], recorder.dropped, (tmp / "run.mcap").stat().st_size
    if watched is not None:
        out.answered = watched.answered.value
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0, help="simulated seconds of each run")
    ap.add_argument("--reps", type=int, default=2, help="runs of each kind, in turns")
    ap.add_argument("--pace", type=float, default=0.0, help="wall seconds per simulated second (0: as fast as possible)")
    ap.add_argument("--poll-hz", type=float, default=20.0, help="the Groot2 client's STATUS and BLACKBOARD requests per second")
    args = ap.parse_args(argv)
    measured: dict[str, list[Measured]] = {name: [] for name in KINDS}
    with tempfile.TemporaryDirectory() as tmp:
        for _rep in range(args.reps):
            for name, kind in KINDS.items():
                measured[name].append(one(kind, args.seconds, args.pace, args.poll_hz, Path(tmp)))
    rate = load_mission(MISSION).params.record_depth_rate
    print(f"tick + views, box avoidance, pace {args.pace:g}, {args.reps} x {args.seconds:g} s of each, in turns (median):")
    base = statistics.median(t for m in measured["plain"] for t in m.times)
    worst = 0.0
    for name, runs in measured.items():
        times = [t for m in runs for t in m.times]
        median = statistics.median(times)
        line = f"   {name:28s} {1e3 * median:7.3f} ms over {len(times)} ticks"
        if name != "plain":
            ratio = median / base
            worst = max(worst, ratio)
            line += f"   ratio {ratio:.3f}"
        if "record" in KINDS[name]:
            line += (f"   ({sum(m.frames for m in runs)} depth frames at {rate:g} Hz, "
                     f"{sum(m.dropped for m in runs)} dropped; file {runs[-1].size / 1e6:.0f} MB)")
        if "groot2" in KINDS[name]:
            line += f"   ({sum(m.answered for m in runs)} Groot2 requests answered)"
        print(line)
    print(f"   worst ratio {worst:.3f}   goal <= {GOAL}")
    return 0 if worst <= GOAL else 1


if __name__ == "__main__":
    sys.exit(main())
