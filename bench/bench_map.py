"""Cost per frame of the local map and the detection on the simulator's frames, in this one run.

    .venv/bin/python bench/bench_map.py [--frames N] [--reps R]

The rover drives at 0.1 m/s through a room with boxes, a cylinder and a person crossing, turning
now and then; the simulator's camera renders its Kinect v2 frames (noise, dropouts, false
positives) once, up front. Then, frame after frame, in turn on the same frame: a plain copy of the
frame (the floor of any work on it), the envelope detection alone, the detection with the wide
scan, and the map update (wide scan, IR rangers, decay, recentring). Prints
medians and ratios to the copy and to the envelope detection alone.

Goals: map update <= 1 ms a frame; map update + detection <= 1.5 ms.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

import cv2
import numpy as np

from aroa_bt.drivers.rover import Pose
from aroa_bt.drivers.sim.render import DepthRenderer, Speckle
from aroa_bt.drivers.sim.world import Box, Cylinder
from aroa_bt.core.frames import advance
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR
from aroa_bt.perception.detector import Detector
from aroa_bt.perception.geometry import Envelope, Mount
from aroa_bt.perception.local_map import LocalMap

FRAME = 1.0 / 30.0


def drive(n: int, rng: np.random.Generator):
    """(pose, obstacles at the frame's time, speckle, IR ranges) of n frames."""
    boxes = [Box(center=(0.3, 1.6), height=0.4, size=(0.4, 0.3)),
             Box(center=(-0.9, 2.4), height=0.6, size=(0.6, 0.3), yaw=30.0),
             Box(center=(1.2, 3.0), height=0.3, size=(0.3, 0.3)),
             Box(center=(0.0, 4.2), height=1.0, size=(3.0, 0.2))]  # a wall
    person = Cylinder(center=(-1.5, 1.2), height=1.7, radius=0.2)
    x, y, h = 0.0, 0.0, 0.0
    out = []
    for i in range(n):
        t = i * FRAME
        if i % 90 == 60:
            h += 15.0 if (i // 90) % 2 else -15.0
        x, y = advance(x, y, h, 0.1 * FRAME)
        px = -1.5 + 0.5 * t  # the person crosses at 0.5 m/s
        obstacles = [(b, b.center) for b in boxes] + [(person, (px, 1.2))]
        speckle = None
        if rng.random() < 0.012:
            speckle = Speckle(float(rng.uniform(-0.12, 0.12)), float(rng.uniform(0.8, 2.0)),
                              float(rng.uniform(0.1, 0.25)))
        ir = (0.5, math.nan) if i % 7 == 0 else (math.nan, math.nan)
        out.append((Pose(x, y, h), obstacles, speckle, ir))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=120, help="simulated frames (4 s at 30 fps)")
    ap.add_argument("--reps", type=int, default=10, help="passes over all the frames")
    args = ap.parse_args()
    cv2.setNumThreads(1)

    params = Params()
    mount = Mount.from_params(params)
    rng = np.random.default_rng(0)
    renderer = DepthRenderer(mount, rng)
    plan = drive(args.frames, rng)
    frames = [renderer.render(pose, obs, noise_index=i, speckle=sp) for i, (pose, obs, sp, _) in enumerate(plan)]

    det = Detector.from_params(KINECT2_IR, params)
    det_env = Detector(KINECT2_IR, mount, Envelope.from_params(params), params.min_valid_fraction, wide_bin=None)
    scans = [det.scan(d, i * FRAME, i) for i, d in enumerate(frames)]
    print(f"{len(frames)} simulated frames {KINECT2_IR.width}x{KINECT2_IR.height}, {args.reps} passes; "
          f"wide scan: {det.wide.bearings.size} bins over {det.wide.n_pixels} pixels; "
          f"map {LocalMap(params).shape[0]}^2 cells of {params.map_resolution:g} m")

    times: dict[str, list[float]] = {k: [] for k in ("copy", "envelope", "detect", "map")}
    seq = 0
    for _ in range(args.reps):
        local_map = LocalMap(params)
        for i, (d, (pose, _, _, ir)) in enumerate(zip(frames, plan)):
            seq += 1
            stamp = seq * FRAME
            t0 = time.perf_counter()
            d.copy()
            t1 = time.perf_counter()
            det_env.scan(d, stamp, seq)
            t2 = time.perf_counter()
            scan = det.scan(d, stamp, seq)
            t3 = time.perf_counter()
            local_map.update(pose, scan, ir, stamp)
            t4 = time.perf_counter()
            for k, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
                times[k].append(dt)
    med = {k: 1e3 * statistics.median(v) for k, v in times.items()}
    together = [a + b for a, b in zip(times["detect"], times["map"])]
    med["detect+map"] = 1e3 * statistics.median(together)
    names = {"copy": "baseline: np.copy(frame)",
             "envelope": "baseline: Detector.scan, envelope only",
             "detect": "Detector.scan with the wide scan",
             "map": "LocalMap.update",
             "detect+map": "detection + map update"}
    width = max(map(len, names.values()))
    print(f"{'':{width}}  median ms   x copy   x envelope-only")
    for k, name in names.items():
        print(f"{name:{width}}  {med[k]:9.3f}  {med[k] / med['copy']:7.1f}  {med[k] / med['envelope']:8.2f}")
    print(f"\nmap update {med['map']:.3f} ms (goal <= 1 ms); detection + map {med['detect+map']:.3f} ms "
          f"(goal <= 1.5 ms); the wide scan adds {med['detect'] - med['envelope']:+.3f} ms to the detection")
    occupied = int(local_map.occupied().sum())
    print(f"last map: {occupied} occupied cells, {int(local_map.free().sum())} free; "
          f"hits seen in {sum(np.isfinite(s.wide.hit_range).any() for s in scans)} of {len(scans)} frames")
    return 0


if __name__ == "__main__":
    sys.exit(main())
