"""What ``--ros2`` costs the tick: a simulated box avoidance with the ROS 2 bridge on (every topic,
the depth image at its rate) and off, in turn, in the same run.

  .venv/bin/python bench/bench_ros2.py [--runs N] [--fast] [--depth-rate HZ]

A Zenoh router runs in this process (its threads are Rust's: no share of this interpreter) with a
subscriber to every topic of the domain, so every sample goes over the network to someone; the
subscriber keeps only the last sample in a ring of Zenoh's own, taking no Python callback. A
tick's time is from the tree's tick to the end of the last view's update (the tree, the
simulator's share, every view: what the loop does before it waits for the next period), in wall
time and in the tick thread's CPU time; per run their medians (and the wall times' mean: the ticks that
hand a snapshot over, a third of them, cost more than the median shows), then the medians over
runs of on / off, and the bridge's update() alone (its own cost on the tick thread; the rest of the
difference is the bridge's process and the router sharing the machine's cores). Goal: on / off <= 1.1. By default the mission runs at the rover's pace (real time, 30
ticks a second: what the rover does); ``--fast`` runs it as fast as the machine allows, which
makes the bridge publish as many times more per second and fight the tick for the cores. The
samples the bridge published and the snapshots it dropped (its queue full: counted, never waited
for) are printed for each run with it on.
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import time
from pathlib import Path

import zenoh

from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.ros2.config import Ros2Config
from aroa_bt.app.ros2.view import Ros2View
from aroa_bt.app.runner import QuietView, Run

MISSION = Path(__file__).resolve().parents[1] / "missions" / "box_avoidance.yaml"


class TickEnd(QuietView):
    """Last of the views: each tick's time from the tree's tick to here, wall and thread CPU."""

    def __init__(self) -> None:
        self.wall: list[float] = []
        self.cpu: list[float] = []
        self._start: tuple[float, float] | None = None

    def watch(self, run: Run) -> None:
        tick = run.tick

        def timed(*args, **kwargs):
            self._start = (time.perf_counter(), time.thread_time())
            return tick(*args, **kwargs)

        run.tick = timed

    def update(self, run: Run) -> None:
        if self._start is not None:
            self.wall.append(time.perf_counter() - self._start[0])
            self.cpu.append(time.thread_time() - self._start[1])


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def router_and_subscriber() -> tuple[str, zenoh.Session, zenoh.Session, zenoh.Subscriber]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sessions = []
    for mode, where in (("router", "listen"), ("client", "connect")):
        c = zenoh.Config()
        c.insert_json5("mode", json.dumps(mode))
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5(f"{where}/endpoints", json.dumps([endpoint]))
        sessions.append(zenoh.open(c))
    sub = sessions[1].declare_subscriber("0/**", zenoh.handlers.RingChannel(1))
    return endpoint, sessions[0], sessions[1], sub


def timed_update(view: Ros2View, times: list[float]) -> None:
    """The view's own update() timed, each call into ``times``."""
    update = view.update

    def timed(run: Run) -> None:
        t = time.perf_counter()
        update(run)
        times.append(time.perf_counter() - t)

    view.update = timed


def one_run(mission, endpoint: str | None, depth_rate: float, fast: bool) -> tuple[float, float, float, int, Ros2View | None]:
    """(median wall, median CPU, mean wall time of a tick, ticks, the bridge)."""
    end = TickEnd()
    views = [end]
    bridge = None
    if endpoint is not None:
        bridge = Ros2View(Ros2Config(endpoint=endpoint, depth_rate=depth_rate), mission.params, "not run: simulator")
        bridge.connect()
        bridge.update_times = []
        timed_update(bridge, bridge.update_times)
        views.insert(0, bridge)
    run = Run(mission, build_rig(mission, fast=fast, seed=0))
    end.watch(run)
    result = run.execute(views)
    if not result.arrived:
        raise SystemExit(f"the mission did not arrive: {result.reason}")
    wall = end.wall[10:]  # from the first frames on
    return statistics.median(wall), statistics.median(end.cpu[10:]), statistics.fmean(wall), len(end.wall), bridge


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs with the bridge on, and as many off")
    ap.add_argument("--depth-rate", type=float, default=Ros2Config.depth_rate,
                    help="depth images a second on the bridge (the default's, or the camera's 30)")
    ap.add_argument("--fast", action="store_true", help="simulated time as fast as the machine allows")
    args = ap.parse_args()
    mission = load_mission(MISSION)
    endpoint, router, client, sub = router_and_subscriber()
    wall, cpu, mean = [], [], []
    try:
        one_run(mission, None, args.depth_rate, True)  # untimed: imports, caches, the noise bank
        for i in range(args.runs):
            off_wall, off_cpu, off_mean, ticks, _ = one_run(mission, None, args.depth_rate, args.fast)
            on_wall, on_cpu, on_mean, _, bridge = one_run(mission, endpoint, args.depth_rate, args.fast)
            wall.append(on_wall / off_wall)
            cpu.append(on_cpu / off_cpu)
            mean.append(on_mean / off_mean)
            print(f"run {i + 1}: {ticks} ticks; tick median off {off_wall * 1e3:.2f} ms ({off_cpu * 1e3:.2f} ms CPU), "
                  f"on {on_wall * 1e3:.2f} ms ({on_cpu * 1e3:.2f} ms CPU): on / off {wall[-1]:.3f} ({cpu[-1]:.3f} CPU, "
                  f"{mean[-1]:.3f} of the means); the bridge's update() {statistics.median(bridge.update_times) * 1e6:.0f} us "
                  f"median, {statistics.fmean(bridge.update_times) * 1e6:.0f} us mean "
                  f"({statistics.fmean(bridge.update_times) / on_mean:.1%} of the mean tick); "
                  f"published {sum(bridge.published.values())} samples "
                  f"({', '.join(f'{k} {v}' for k, v in bridge.published.items())}), {bridge.dropped} snapshots dropped",
                  flush=True)
    finally:
        sub.undeclare()
        client.close()
        router.close()
    w, c, m = statistics.median(wall), statistics.median(cpu), statistics.median(mean)
    print(f"median over {args.runs} runs ({'fast' if args.fast else 'real time'}): on / off {w:.3f} wall, {c:.3f} CPU, "
          f"{m:.3f} of the mean tick times "
          f"(goal <= 1.1: {'met' if w <= 1.1 else 'NOT met'})")


if __name__ == "__main__":
    main()
