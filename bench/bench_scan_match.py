"""Cost of one scan-to-map match on the simulator's Kinect frames, in this one run.

    .venv/bin/python bench/bench_scan_match.py [--frames N] [--reps R]

A furnished 6 x 5 m room (walls, a sofa, a table, a cupboard, chairs). The rover first drives
round it and builds its map as it does on a mission (``LocalMap``, 10 m, 0.04 m cells, from
the simulator's noisy depth frames at the true poses, one lap at 5 Hz); that map becomes the likelihood field
(``MatchField.from_map``: a view plane per sector and the cells' hit points, as on a mission). Then, at N other poses, one frame each is rendered, its wide scan's hits are
matched round a predicted pose off the truth by a random offset inside the window, for three
windows: the filter's smallest (tracking), its largest (tracking, after a while without fixes)
and the relocalisation window (uncertain start, lost). Each is timed with the multi-resolution
search and, as the baseline of the same run, with the exhaustive full-resolution search of the
same window. Also timed: building the field of the 10 m map and of a 50 x 50 m occupancy grid
(one plane: no sides, no hit points).

Times are the process's CPU time (``time.process_time``), not the wall clock: on a machine
shared with others the wall clock mostly measures the others.

Goal: at most 2 ms per match (the tracking windows).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from types import SimpleNamespace

import cv2
import numpy as np
from aroa_bt.drivers.rover import Pose
from aroa_bt.drivers.sim.render import DepthRenderer
from aroa_bt.drivers.sim.world import Box

from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR
from aroa_bt.perception.detector import Detector
from aroa_bt.perception.geometry import Mount
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.scan_match import (
    EXHAUSTIVE_BELOW,
    MatchField,
    MatchWindow,
    ScanMatcher,
    scan_points,
)

FRAME = 1.0 / 30.0


def room() -> list[Box]:
    walls = [Box(center=(0.0, -2.05), height=1.0, size=(6.2, 0.1)), Box(center=(0.0, 3.05), height=1.0, size=(6.2, 0.1)),
             Box(center=(-3.05, 0.5), height=1.0, size=(0.1, 5.0)), Box(center=(3.05, 0.5), height=1.0, size=(0.1, 5.0))]
    furniture = [Box(center=(-1.7, 2.3), height=0.8, size=(1.8, 0.8)),            # sofa
                 Box(center=(1.0, 0.7), height=0.75, size=(1.2, 0.8), yaw=10.0),   # table
                 Box(center=(2.75, -0.9), height=1.8, size=(0.5, 1.2)),           # cupboard
                 Box(center=(-1.5, -0.9), height=0.9, size=(0.45, 0.45), yaw=25.0),  # chairs
                 Box(center=(0.2, 2.6), height=0.9, size=(0.45, 0.45))]
    return walls + furniture


def mapping_drive(n: int) -> list[Pose]:
    """Round the room, turning in place at the corners so every wall is seen."""
    out = []
    x, y, h = -0.5, -0.8, 90.0
    legs = [(2.8, 0.0), (0.0, -90.0), (2.6, 0.0), (0.0, -90.0), (2.8, 0.0), (0.0, -90.0), (2.6, 0.0), (0.0, -90.0)]
    for dist, turn in legs:
            steps = max(1, int(abs(dist) / (0.15 * FRAME)) + int(abs(turn) / (45.0 * FRAME)))
            for _ in range(steps):
                x += dist / steps * math.sin(math.radians(h))
                y += dist / steps * math.cos(math.radians(h))
                h += turn / steps
                out.append(Pose(x, y, h))
    return out[:n]  # one lap: about 2400 frames


def drive_filter(params: Params, field: MatchField, renderer, det, obstacles, drive: list[Pose]) -> None:
    """The lap again with flawed odometry (2 % short, the gyro 1 % strong), the filter fed every
    pose and every sixth frame's match: how far its pose is from the truth."""
    from aroa_bt.core.frames import rover_to_mission, wrap_deg
    from aroa_bt.perception.pose_filter import PoseFilter

    matcher = ScanMatcher(params)
    filt = PoseFilter(drive[0], params)
    ox, oy, oh = drive[0].x, drive[0].y, drive[0].heading
    errs, odo_errs, kinds, states, times = [], [], {}, {}, []
    for i in range(1, len(drive)):
        a, b = drive[i - 1], drive[i]
        step = math.hypot(b.x - a.x, b.y - a.y) * 0.98
        ox, oy = rover_to_mission(ox, oy, oh, 0.0, step)
        oh += wrap_deg(b.heading - a.heading) * 1.01
        filt.predict(Pose(ox, oy, oh))
        if i % 6:
            continue
        wide = det.scan(renderer.render(b, obstacles, noise_index=2000 + i), 0.0, i).wide
        off, fwd = scan_points(wide, params.max_range)
        t0 = time.process_time()
        m = matcher.match(field, off, fwd, filt.pose, filt.search_window(), eye=wide.origin) if off.size else None
        out = filt.update(m)
        times.append(time.process_time() - t0)
        kinds[out.kind] = kinds.get(out.kind, 0) + 1
        states[filt.state] = states.get(filt.state, 0) + 1
        errs.append(math.hypot(filt.pose.x - b.x, filt.pose.y - b.y))
        odo_errs.append(math.hypot(ox - b.x, oy - b.y))
    herr = abs(wrap_deg(filt.pose.heading - drive[-1].heading))
    print(f"\nfilter on the lap ({len(errs)} scans, odometry 2 % short and the gyro 1 % strong): error median "
          f"{100 * statistics.median(errs):.1f} cm, worst {100 * max(errs):.1f} cm, at the end {100 * errs[-1]:.1f} cm "
          f"and {herr:.2f} deg (odometry alone: worst {100 * max(odo_errs):.1f} cm); match + update median "
          f"{1e3 * statistics.median(times):.2f} ms; outcomes {kinds}; states {states}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40, help="match frames (poses) per window")
    ap.add_argument("--reps", type=int, default=5, help="timed matches per frame and search")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    # A map that keeps what it saw, as the mission's lasting map does.
    params = Params(map_size=10.0, map_decay=0.0)
    rng = np.random.default_rng(0)
    renderer = DepthRenderer(Mount.from_params(params), rng)
    det = Detector.from_params(KINECT2_IR, params)
    obstacles = [(b, b.center) for b in room()]

    # The map, built from the frames of a drive round the room.
    local_map = LocalMap(params)
    drive = mapping_drive(2500)
    for i, pose in enumerate(drive):
        if i % 6:
            continue  # 5 Hz is plenty for the map
        frame = renderer.render(pose, obstacles, noise_index=i)
        local_map.update(pose, det.scan(frame, i * FRAME, i + 1), (), i * FRAME)
    t0 = time.perf_counter()
    corner = tuple(int(round(c / local_map.resolution)) for c in local_map.origin)
    field = MatchField.from_map(local_map, corner, local_map.shape, params)
    build_10 = time.perf_counter() - t0
    big = np.zeros((1250, 1250), bool)
    big[::50, :] = True
    big[:, ::50] = True
    t0 = time.perf_counter()
    big_field = MatchField(big, (-25.0, -25.0), 0.04, params.loc_match_sigma, int(params.loc_match_levels),
                           max(params.loc_reloc_window, params.loc_window_max))
    build_50 = time.perf_counter() - t0
    big_mb = sum(a.nbytes for a in big_field.pooled.values()) / 1e6

    # The frames to match: poses inside the room, away from the furniture.
    poses = []
    while len(poses) < args.frames:
        p = Pose(float(rng.uniform(-2.3, 2.3)), float(rng.uniform(-1.5, 1.6)), float(rng.uniform(-180, 180)))
        if any(abs(p.x - b.center[0]) < b.size[0] / 2 + 0.35 and abs(p.y - b.center[1]) < b.size[1] / 2 + 0.35
               for b in room()):
            continue
        poses.append(p)
    scans = []
    for i, p in enumerate(poses):
        wide = det.scan(renderer.render(p, obstacles, noise_index=1000 + i), 0.0, 1).wide
        scans.append((p, scan_points(wide, params.max_range), wide.origin))
    n_points = [pts[0].size for _, pts, _ in scans]
    print(f"map {local_map.shape[0]}^2 cells of {local_map.resolution:g} m, {int(local_map.occupied().sum())} occupied; "
          f"{len(scans)} frames, scan points per frame: median {statistics.median(n_points):.0f} "
          f"(min {min(n_points)}, max {max(n_points)}) of {det.wide.bearings.size} bins")
    print(f"field build: 10 x 10 m {1e3 * build_10:.1f} ms; 50 x 50 m {1e3 * build_50:.0f} ms, {big_mb:.0f} MB "
          f"({len(big_field.blocks)} levels)")

    matcher = ScanMatcher(params)
    windows = {"tracking, smallest": MatchWindow(params.loc_window_min, params.loc_window_min, params.loc_window_heading_min),
               "tracking, largest": MatchWindow(params.loc_window_max, params.loc_window_max, params.loc_window_heading_max),
               "relocalisation": MatchWindow(params.loc_reloc_window, params.loc_reloc_window, params.loc_reloc_heading)}
    print(f"\n{'window':34} {'poses':>7} {'scored':>7} {'median ms':>10} {'brute ms':>9} {'x faster':>9} "
          f"{'err cm':>7} {'err deg':>8} {'full views':>10} {'err cm':>7}")
    for name, w in windows.items():
        fast_t, full_t, scored, errs, herrs, good = [], [], [], [], [], []
        reps = args.reps if name != "relocalisation" else max(1, args.reps // 3)
        for p, (off, fwd), eye in scans:
            if off.size == 0:
                continue
            pred = SimpleNamespace(x=p.x + rng.uniform(-0.8, 0.8) * w.x, y=p.y + rng.uniform(-0.8, 0.8) * w.y,
                                   heading=p.heading + rng.uniform(-0.8, 0.8) * w.heading)
            for exhaustive, times in ((False, fast_t), (True, full_t)):
                ts = []
                for _ in range(reps):
                    t0 = time.process_time()
                    m = matcher.match(field, off, fwd, pred, w, exhaustive=exhaustive, eye=eye)
                    ts.append(time.process_time() - t0)
                times.append(statistics.median(ts))
                if not exhaustive:
                    scored.append(m.evaluated / m.candidates)
                    errs.append(100 * math.hypot(m.x - p.x, m.y - p.y))
                    herrs.append(abs((m.heading - p.heading + 180) % 360 - 180))
                    # The views the filter would use in full: every direction constrained.
                    if np.linalg.eigvalsh(m.covariance[:2, :2])[-1] <= params.loc_constrained_sigma ** 2:
                        good.append(errs[-1])
        cand = (2 * math.ceil(w.x / field.resolution - 1e-9) + 1) * (2 * math.ceil(w.y / field.resolution - 1e-9) + 1) \
            * (2 * math.ceil(w.heading / matcher.angle_step - 1e-9) + 1)
        fast, full = 1e3 * statistics.median(fast_t), 1e3 * statistics.median(full_t)
        label = f"{name} (+-{w.x:g} m, +-{w.heading:g} deg)"
        print(f"{label:34} {cand:7d} {100 * statistics.median(scored):6.0f}% {fast:10.3f} {full:9.3f} {full / fast:9.2f} "
              f"{statistics.median(errs):7.1f} {statistics.median(herrs):8.2f} {len(good):4d} of {len(errs):3d} "
              f"{statistics.median(good) if good else math.nan:7.1f}")
    drive_filter(params, field, renderer, det, obstacles, drive)
    print(f"\n(scored: full-resolution poses scored by the multi-resolution search (windows of fewer than "
          f"{EXHAUSTIVE_BELOW} poses are scored exhaustively: there the bounds cost more than they save); err: median "
          f"distance and heading error of the match from the true pose over all views, then over the views whose "
          f"x, y are both constrained (sigma <= loc_constrained_sigma), which the filter applies in full)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
