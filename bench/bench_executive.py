"""Benchmarks of the executive: one tick of the AROA tree, the simulator's speed, the reaction time.

    .venv/bin/python bench/bench_executive.py [--quick] [--only tick|sim|reaction] [--repeat N]

1. One full tick of the AROA tree with the obstacle scan already computed (mock drivers), while
   driving and while confirming an obstacle; baseline: py_trees ticking a flat Sequence of as many
   trivial leaves as the AROA tick visits (the library's own floor), measured in the same run.
2. The simulator on the box-avoidance mission with the full 512 x 424 camera at 30 fps and the
   real detection, no view: simulated seconds per wall second (and per CPU second of this
   process: the machine may be shared) with rendering on; baseline: the same mission and seed
   with rendering off (its frames replayed from a recording of the run), measured in the same run.
   ``--repeat N`` runs each seed's pair N times, on and off in turn, and takes the fastest of each:
   on a shared machine the others' load only ever slows a run down.
   Then where one tick's wall time goes, in one more run with rendering on (ms per tick: the
   render, the detection and its wide scan, the map update, the rest of the tree, the simulator's
   stepping, the runner), and the same mission ticked by py_trees' own generators instead of
   ``behaviours/ticking.py`` (the same ticks), measured in the same run.
3. Reaction time on the obstacle-appears mission: from the first frame that shows the obstacle in
   the envelope to STOP sent, in simulated time, over several seeds, with the wall time the
   detection and the tick take for that frame.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import py_trees

ROOT = Path(__file__).resolve().parents[1]


def median_us(fn, repeat: int) -> float:
    samples = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return statistics.median(samples) * 1e6


def bench_tick(repeat: int) -> None:
    from aroa_bt.drivers.rover import Command
    from aroa_bt.testing import ManualClock, MockRover, ScriptedObstacles, make_context, seed_route
    from aroa_bt.app.tree import load_tree

    print("1. one tick of the AROA tree, scan precomputed")
    for state in ("driving", "confirming"):
        clock = ManualClock()
        rover, obstacles = MockRover(clock), ScriptedObstacles(clock)
        ctx = make_context(clock, rover, obstacles)
        root = load_tree("aroa", ctx)
        seed_route([(0.0, 3.0)])
        rover.report()
        obstacles.clear()
        root.tick_once()
        if state == "confirming":
            for _ in range(2):  # the map takes an obstacle on the evidence of two frames
                clock.advance(1 / 30)
                rover.report()
                obstacles.box(0.0, 0.3, 1.0)
                root.tick_once()
            assert rover.last[0] == Command.STOP
        visited = []

        def step():
            clock.advance(1e-6)  # stays within the confirm wait and the resend period
            rover.report()
            root.tick_once()

        ours = median_us(step, repeat)
        visited = sum(1 for n in root.iterate() if n.status != py_trees.common.Status.INVALID)
        flat = py_trees.composites.Sequence("flat", memory=False,
                                            children=[py_trees.behaviours.Success(f"s{i}") for i in range(visited - 1)])
        base = median_us(flat.tick_once, repeat)
        print(f"   {state:<11} AROA tick {ours:7.1f} us median   py_trees floor ({visited} nodes) {base:7.1f} us"
              f"   ratio {ours / base:4.2f}   goal <= 500 us")


class _Patches:
    """The frames of one run as the bank frame each started from plus the rectangle that differs
    from it: recorded from a run rendering as usual, handed out again in the same order by a run
    that does not render (the same frames, so the same mission, tick for tick)."""

    def __init__(self, renderer) -> None:
        self.renderer, self.frames, self._i = renderer, [], 0

    def record(self, render):
        bank = self.renderer.noisy_floor

        def recording(pose, obstacles, noise_index=0, speckle=None, noisy=True):
            out = render(pose, obstacles, noise_index, speckle, noisy)
            k = noise_index % len(bank)
            differ = ~((out == bank[k]) | (np.isnan(out) & np.isnan(bank[k])))
            rows, cols = np.flatnonzero(differ.any(axis=1)), np.flatnonzero(differ.any(axis=0))
            patch = None
            if rows.size:
                v0, v1, u0, u1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
                patch = (v0, v1, u0, u1, out[v0:v1, u0:u1].copy())
            self.frames.append((k, patch))
            return out
        return recording

    def replay(self, renderer):
        bank = renderer.noisy_floor
        self._i = 0  # each replay from the first frame

        def replaying(pose, obstacles, noise_index=0, speckle=None, noisy=True):
            k, patch = self.frames[self._i]
            self._i += 1
            if patch is None:
                return bank[k]
            out = bank[k].copy()
            v0, v1, u0, u1, data = patch
            out[v0:v1, u0:u1] = data
            out.flags.writeable = False
            return out
        return replaying


def bench_sim(seeds: list[int], repeat: int = 1) -> None:
    from aroa_bt.app.mission import load_mission
    from aroa_bt.app.rig import build_rig
    from aroa_bt.app.runner import Run

    print("2. simulator speed, box avoidance, full camera at 30 fps with detection, no view")
    print("   rendering off: the same run with every frame replayed from a recording of it (the bank frame, or")
    print("   a copy of it with one patch; the same frames, so the same mission) instead of rendered"
          + (f"; each the fastest of {repeat} runs, on and off in turn" if repeat > 1 else ""))
    mission = load_mission(ROOT / "missions/box_avoidance.yaml")

    def run(seed: int, patches: _Patches, how: str):
        rig = build_rig(mission, fast=True, seed=seed)
        cam = rig.sim.camera
        if how == "record":
            patches.renderer = cam.renderer
            cam.renderer.render = patches.record(cam.renderer.render)
        elif how == "off":
            cam.renderer.render = patches.replay(cam.renderer)
        cpu = time.process_time()
        r = Run(mission, rig).execute()
        return r, time.process_time() - cpu

    rates: dict[str, list[float]] = {"on": [], "off": [], "on cpu": [], "off cpu": []}
    for seed in seeds:
        patches = _Patches(None)
        ref, _ = run(seed, patches, "record")  # untimed: the diffs cost more than the frames
        ons, offs = [], []
        for _ in range(repeat):
            ons.append(run(seed, patches, "on"))
            offs.append(run(seed, patches, "off"))
        same = all((r.ticks, r.path_length_m, r.commands, r.reason) == (ref.ticks, ref.path_length_m, ref.commands,
                                                                          ref.reason) for r, _ in ons + offs)
        on, on_cpu = min(ons, key=lambda rc: rc[0].wall_time_s)
        off, off_cpu = min(offs, key=lambda rc: rc[0].wall_time_s)
        rates["on"].append(on.sim_time_s / on.wall_time_s)
        rates["off"].append(off.sim_time_s / off.wall_time_s)
        rates["on cpu"].append(on.sim_time_s / on_cpu)
        rates["off cpu"].append(off.sim_time_s / off_cpu)
        print(f"   seed {seed}: {on.sim_time_s:5.1f} s simulated ({'arrived' if on.arrived else on.reason}); rendering on "
              f"{rates['on'][-1]:5.1f}x real time ({rates['on cpu'][-1]:5.1f}x per CPU second), off "
              f"{rates['off'][-1]:5.1f}x ({rates['off cpu'][-1]:5.1f}x); ratio on/off {rates['on'][-1] / rates['off'][-1]:4.2f}"
              + ("" if same else "   THE RUNS DIFFER"))
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"   median: rendering on {med['on']:.1f}x real time, off {med['off']:.1f}x, ratio on/off "
          f"{med['on'] / med['off']:.2f} (per CPU second: on {med['on cpu']:.1f}x, off {med['off cpu']:.1f}x)   "
          f"goal: on >= 30x")
    _sim_parts(mission, seeds[0])


def _sim_parts(mission, seed: int) -> None:
    """Where a tick's wall time goes (rendering on), and the tree ticked by py_trees' generators."""
    from aroa_bt.app.rig import build_rig
    from aroa_bt.app.runner import Run

    def run(generators: bool):
        rig = build_rig(mission, fast=True, seed=seed)
        r = Run(mission, rig)
        if generators:  # py_trees' own tick and stop again, as before ticking.install
            for node in r.root.iterate():
                node.__dict__.pop("tick", None)
                node.__dict__.pop("stop", None)
        return rig, r

    def timed(obj, name: str, part: str, acc: dict) -> None:
        inner = getattr(obj, name)

        def wrapper(*args, **kwargs):
            t = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                acc[part] += time.perf_counter() - t
        setattr(obj, name, wrapper)

    acc = dict.fromkeys(("render", "detection", "wide scan", "map update", "tree", "simulator"), 0.0)
    rig, r = run(False)
    timed(rig.sim.camera.renderer, "render", "render", acc)
    timed(rig.obstacles.detector, "scan", "detection", acc)
    if rig.obstacles.detector.wide is not None:
        timed(rig.obstacles.detector.wide, "scan", "wide scan", acc)
    for node in r.root.iterate():
        if type(node).__name__ == "UpdateMap":
            timed(node.map, "update", "map update", acc)
    timed(r.root, "tick_once", "tree", acc)
    listeners = rig.clock._listeners
    for i, listener in enumerate(listeners):  # the simulation's stepping on every advance
        if getattr(listener, "__self__", None) is rig.sim:
            def stepping(t0, t1, inner=listener):
                t = time.perf_counter()
                inner(t0, t1)
                acc["simulator"] += time.perf_counter() - t
            listeners[i] = stepping
    t = time.perf_counter()
    res = r.execute()
    wall = time.perf_counter() - t
    ms = {k: v / res.ticks * 1e3 for k, v in acc.items()}
    total = wall / res.ticks * 1e3
    own = ms["tree"] - ms["render"] - ms["detection"] - ms["map update"]
    print(f"   seed {seed}, ms per tick ({res.ticks} ticks, {total:.2f} ms each, {res.sim_time_s / wall:.1f}x real time "
          f"with the timers): render {ms['render']:.2f}, detection {ms['detection']:.2f} (wide scan "
          f"{ms['wide scan']:.2f}), map update {ms['map update']:.2f}, the rest of the tree {own:.2f}, simulator "
          f"stepping {ms['simulator']:.2f}, runner {total - ms['tree'] - ms['simulator']:.2f}")
    cpu = {False: [], True: []}  # CPU time: on a shared machine the wall time is mostly the others
    for _ in range(2):
        for generators in (True, False):
            _, r = run(generators)
            t = time.process_time()
            res = r.execute()
            cpu[generators].append((time.process_time() - t) / res.ticks * 1e3)
    gen, ours = statistics.median(cpu[True]), statistics.median(cpu[False])
    print(f"   the same mission ticked by py_trees' generators: {gen:.2f} CPU ms per tick, by ticking.install "
          f"{ours:.2f} ms (ratio {ours / gen:.2f})")


def bench_reaction(seeds: list[int]) -> None:
    import math

    from aroa_bt.drivers.rover import Command
    from aroa_bt.app.mission import load_mission
    from aroa_bt.app.rig import build_rig
    from aroa_bt.app.runner import Run

    print("3. reaction time, a box slides in front of the driving rover (obstacle_appears)")
    mission = load_mission(ROOT / "missions/obstacle_appears.yaml")
    half = mission.params.envelope_half_width
    from_entry, from_frame, compute = [], [], []
    for seed in seeds:
        rig = build_rig(mission, fast=True, seed=seed)
        run = Run(mission, rig)
        sim, sensor = rig.sim, rig.obstacles
        entered: list[float] = []
        driving: list[bool] = []
        shown: list[float] = []

        def watch(t0: float, t1: float) -> None:
            # Truth: the first instant a corner of the box is inside the envelope's width ahead.
            if entered:
                return
            ob = sim.world.obstacles[0]
            pose = sim.true_pose  # the rover barely moves within one tick
            h = math.radians(pose.heading)
            for k in range(1, 34):  # 1 ms steps within the tick
                t = t0 + (t1 - t0) * k / 33
                cx, cy = ob.position(t)
                for dx in (-ob.size[0] / 2, ob.size[0] / 2):
                    for dy in (-ob.size[1] / 2, ob.size[1] / 2):
                        ex, ey = cx + dx - pose.x, cy + dy - pose.y
                        if abs(ex * math.cos(h) - ey * math.sin(h)) <= half and t > 5.0:
                            entered.append(t)
                            driving.append(run.link.last_command == Command.FORWARD)
                            return

        rig.clock.on_advance(watch)
        inner = sensor.detector.scan

        def timed_scan(depth, stamp=0.0, seq=0):
            t = time.perf_counter()
            scan = inner(depth, stamp=stamp, seq=seq)
            dt = time.perf_counter() - t
            if entered and not shown and scan.assess(mission.params.max_range).obstacle:
                shown.append(stamp)
                compute.append(dt)
            return scan

        sensor.detector.scan = timed_scan
        run.execute()
        stops = [t for t, c, _ in sim.rover.commands if c == Command.STOP and entered and t >= entered[0]]
        if not entered or not shown or not stops:
            print(f"   seed {seed}: the box never showed while driving")
            continue
        if not driving[0]:
            # Stopped already (confirming a false-positive speckle): nothing to react to.
            print(f"   seed {seed}: the rover was not driving when the box came ({entered[0]:.3f} s); not counted")
            continue
        from_entry.append(stops[0] - entered[0])
        from_frame.append(stops[0] - shown[0])
        print(f"   seed {seed}: enters the envelope {entered[0]:.3f} s, first frame showing it {shown[0]:.3f} s, "
              f"STOP sent {stops[0]:.3f} s: {from_frame[-1] * 1000:4.1f} ms after the frame, "
              f"{from_entry[-1] * 1000:4.1f} ms after entry; detection of that frame {compute[-1] * 1000:.2f} ms wall")
    if from_frame:
        period = 1000 / mission.params.tick_rate
        worst = max(from_entry) * 1000
        print(f"   frame -> STOP median {statistics.median(from_frame) * 1000:.1f} ms, entry -> STOP median "
              f"{statistics.median(from_entry) * 1000:.1f} ms (worst {worst:.1f} ms); goal <= one frame 33.3 ms + one "
              f"tick {period:.1f} ms = {33.3 + period:.1f} ms; thesis 3430 ms ({3430 / max(worst, 1e-3):.0f}x the worst)")
        print(f"   simulated time advances in ticks: on the rover add the wall time of detection + tick (above) and "
              f"the serial link")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and seeds")
    ap.add_argument("--only", choices=("tick", "sim", "reaction"), help="only this benchmark")
    ap.add_argument("--repeat", type=int, default=1, metavar="N",
                    help="the simulator's runs: each seed's, on and off, N times in turn, the fastest taken (default 1)")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error(f"--repeat: expected 1 or more, got {args.repeat}")
    seeds = [1, 2] if args.quick else [1, 2, 3, 4, 5]
    if args.only in (None, "tick"):
        bench_tick(300 if args.quick else 3000)
    if args.only in (None, "sim"):
        bench_sim(seeds, args.repeat)
    if args.only in (None, "reaction"):
        bench_reaction(seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
