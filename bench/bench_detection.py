"""Detection speed on full Kinect v2 frames (512 x 424), all measured in this one run.

    .venv/bin/python bench/bench_detection.py [--reps N] [--port-frames K]

Prints the median time per frame of: reading the frame's bytes once (the floor of any detection),
``Detector.scan`` with and without depth correction and without the wide scan (the envelope
alone), ``Detector.scan_points`` on the organized
cloud, PointCloud2 decoding, and a literal Python port of the thesis's per-point loop
(``bench/thesis_port.py``), with ratios. The frames are ray-cast box + floor scenes with noise
and dropouts, several different ones, cycled.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "perception"))
sys.path.insert(0, str(ROOT / "bench"))

from aroa_bt.core.params import Params  # noqa: E402
from aroa_bt.perception.camera_model import KINECT2_IR  # noqa: E402
from aroa_bt.perception.depth_correction import DepthCorrection  # noqa: E402
from aroa_bt.perception.detector import Detector, pixel_rays  # noqa: E402
from aroa_bt.perception.geometry import Envelope, Mount  # noqa: E402
from aroa_bt.perception.pointcloud import decode_pointcloud2, encode_pointcloud2  # noqa: E402
from perception_synth import Box, render  # noqa: E402
from thesis_port import ThesisLimits, point_cloud_callback  # noqa: E402

SCENES = [
    [Box(-0.10, 0.20, 1.5, 1.8, 0.30)],
    [Box(-0.40, -0.05, 0.9, 1.1, 0.25), Box(0.10, 0.50, 2.4, 2.6, 0.40)],
    [],                                                     # floor only
    [Box(-1.5, 1.5, 3.0, 3.2, 1.5)],                        # a wall ahead
    [Box(0.05, 0.15, 0.7, 0.8, 0.50), Box(-0.3, -0.2, 1.2, 1.3, 0.2)],
    [Box(-0.6, 0.6, 0.6, 0.9, 0.30)],                       # a large box close: many hits
    [Box(-3.0, 3.0, 0.55, 1.55, 2.0)],                      # a wall at arm's length: the most hits
]


def frames(mount: Mount) -> list[np.ndarray]:
    out = []
    rng = np.random.default_rng(0)
    for i, boxes in enumerate(SCENES):
        d = render(KINECT2_IR, mount, boxes, noise=0.008, seed=i)
        d[rng.random(d.shape) < 0.03] = np.nan             # ToF dropouts
        out.append(d)
    return out


def median_ms(fn, items, reps: int) -> float:
    return interleaved({"": fn}, items, reps)[""]


def interleaved(fns: dict, items, reps: int) -> dict[str, float]:
    """Median ms of each function, called in turn on the same frame, so that a busy machine
    slows them all alike and the ratios stay fair."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(reps):
        for it in items:
            for name, fn in fns.items():
                t0 = time.perf_counter()
                fn(it)
                times[name].append(time.perf_counter() - t0)
    return {k: 1e3 * statistics.median(v) for k, v in times.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=200, help="repetitions of every frame for the fast paths")
    ap.add_argument("--port-frames", type=int, default=6, help="frames the slow thesis port runs on (once each)")
    args = ap.parse_args()
    cv2.setNumThreads(1)

    params = Params()
    mount = Mount.from_params(params)
    depth = frames(mount)
    xn, yn = pixel_rays(KINECT2_IR)
    clouds = [np.stack([xn * d, yn * d, d], axis=-1).astype(np.float32) for d in depth]
    msgs = [encode_pointcloud2(c, point_step=16) for c in clouds]

    det = Detector.from_params(KINECT2_IR, params)
    det_corr = Detector.from_params(KINECT2_IR, params, DepthCorrection(-0.02375, 0.0, -0.024, 0.03))
    det_env = Detector(KINECT2_IR, mount, Envelope.from_params(params), params.min_valid_fraction,
                       wide_bin=None)
    hits = [int(det.hit_mask(d).sum()) for d in depth]
    print(f"frames: {len(depth)} x {KINECT2_IR.width}x{KINECT2_IR.height}, envelope pixels {det.n_envelope}, "
          f"hits per frame {min(hits)}..{max(hits)}; {args.reps} reps each")

    fast = interleaved({"floor: frame.tobytes()": lambda d: d.tobytes(),
                        "floor: np.copy(frame)": np.copy,
                        "Detector.scan": det.scan,
                        "Detector.scan + depth correction": det_corr.scan,
                        "Detector.scan, envelope only (no wide scan)": det_env.scan}, depth, args.reps)
    rows: list[tuple[str, float]] = list(fast.items())
    floor = min(fast["floor: frame.tobytes()"], fast["floor: np.copy(frame)"])
    scan = fast["Detector.scan"]
    scan_c = fast["Detector.scan + depth correction"]
    rows.append(("Detector.scan_points (organized cloud)", median_ms(det.scan_points, clouds, max(5, args.reps // 10))))
    rows.append(("decode PointCloud2 -> HxWx3", median_ms(lambda m: decode_pointcloud2(**m), msgs,
                                                          max(5, args.reps // 10))))

    # The thesis's loop, on the clouds it would have received.
    k = max(1, min(args.port_frames, len(msgs)))
    port = median_ms(lambda m: point_cloud_callback(m["fields"], m["point_step"], m["row_step"],
                                                    m["height"], m["width"], m["data"], 4.5),
                     msgs[:k], 1)
    rows.append((f"thesis port (Python, per point; {k} frames once)", port))

    width = max(len(r[0]) for r in rows)
    print(f"{'':{width}}  median ms   x floor (the faster of the two floors)")
    for name, ms in rows:
        print(f"{name:{width}}  {ms:9.3f}  {ms / floor:8.1f}")
    print(f"\nDetector.scan: {scan:.3f} ms (goal <= 1 ms), {port / scan:.0f}x faster than the thesis port "
          f"(goal >= 100x), {scan / floor:.1f}x the floor")
    print(f"depth correction costs {scan_c - scan:+.3f} ms ({100 * (scan_c / scan - 1):+.0f} %)")
    env_only = fast["Detector.scan, envelope only (no wide scan)"]
    print(f"the wide scan ({det.wide.bearings.size} bins, {det.wide.n_pixels} pixels) costs "
          f"{scan - env_only:+.3f} ms ({100 * (scan / env_only - 1):+.0f} %)")
    per = [median_ms(det.scan, [d], max(20, args.reps // 4)) for d in depth]
    print("Detector.scan per frame (ms): " + ", ".join(f"{ms:.3f} ({h} hits)" for ms, h in zip(per, hits)))

    # Same answer as the port on the thesis's own envelope (camera frame, level camera): the
    # port rounds to centimetres, so the nearest points agree to 5 mm plus float rounding.
    h = 0.25
    thesis_det = Detector(KINECT2_IR, Mount(offset_x=0.025, offset_y=0.0, height=h),
                          Envelope(half_width=0.155, floor_clearance=h - 0.10, top=h + 0.20,
                                   min_range=0.5, max_range=4.5))
    lim = ThesisLimits()
    worst = 0.0
    for d, m in zip(depth[:k], msgs[:k]):
        found, nearest, *_ = point_cloud_callback(m["fields"], m["point_step"], m["row_step"],
                                                  m["height"], m["width"], m["data"], 4.5, lim)
        ours = thesis_det.scan(d).assess(4.5)
        assert found == ours.obstacle, (found, ours)
        if found:
            worst = max(worst, abs(nearest[1] - ours.nearest_m))
    print(f"agreement with the port on {k} frames (thesis envelope): obstacle flags equal, "
          f"nearest distance within {1000 * worst:.1f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
