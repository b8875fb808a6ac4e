"""aroa detect FILE: run the obstacle detection on one recorded frame and say what it sees.

The frame is a depth image (16-bit PNG/TIFF with --depth-scale, float TIFF, .npy, .npz) or an
organized PCL .pcd cloud. The mount and the envelope come from a mission's params:, the
camera model from a calibration file (default: the Kinect v2 IR model).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aroa_bt.core.errors import InputError
from aroa_bt.core.outputs import check_output_path
from aroa_bt.core.params import Params

if TYPE_CHECKING:
    import numpy as np

    from aroa_bt.perception.scan import Assessment, ObstacleScan


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("detect", help="obstacle detection on one recorded depth frame or cloud")
    p.add_argument("file", metavar="FILE", help="depth frame (.png .tif .tiff .npy .npz), organized .pcd cloud, or a "
                                                "recording: MCAP, ROS 1 .bag, ROS 2 bag (folder, .db3, .mcap)")
    p.add_argument("--topic", metavar="TOPIC", help="the depth image topic of a recording, e.g. "
                                                   "/kinect2/sd/image_depth_rect (default: its one depth image topic)")
    p.add_argument("--frame", type=int, metavar="N", help="only frame N (from 0) of a recording (default: every frame)")
    p.add_argument("--mission", metavar="FILE", help="take the mount and envelope from this mission's params:")
    p.add_argument("--camera", metavar="FILE", help="camera calibration (iai_kinect2 calib_ir.yaml or the project's YAML); "
                                                   "default: the mission's camera.calibration, else the Kinect v2 IR model")
    p.add_argument("--correction", metavar="FILE", help="depth correction (calib_depth.yaml or the project's YAML)")
    p.add_argument("--depth-scale", type=float, metavar="S", help="metres per unit of a 16-bit image (default 0.001; TUM: 0.0002)")
    p.add_argument("--depth", type=float, metavar="D", help="detection depth, m (default: max_range)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="PNG", help="write the depth image with the envelope's hits and the obstacle vector")
    p.set_defaults(func=main)


def read_mission(path: str | None) -> tuple[Params, Path | None]:
    """The mission's parameters and its camera calibration file (``camera: calibration:``,
    relative to the mission), if it names one; the whole mission is checked as ``aroa run`` does."""
    if path is None:
        return Params(), None
    from aroa_bt.app.mission import load_mission

    mission = load_mission(path)
    calib = mission.camera.get("calibration")
    return mission.params, (mission.file.parent / calib) if calib else None


def load_frame(path: str, depth_scale: float | None) -> tuple[str, np.ndarray]:
    """("depth", HxW metres) or ("cloud", HxWx3 camera frame)."""
    if Path(path).suffix.lower() == ".pcd":
        from aroa_bt.perception.pointcloud import read_pcd

        return "cloud", read_pcd(path)
    from aroa_bt.drivers.frame_readers import read_depth_file

    return "depth", read_depth_file(path, depth_scale)


def _r(x: float | None) -> float | None:
    """Micrometres are more than the camera resolves: keep the JSON readable."""
    return None if x is None else round(float(x), 6)


def result_dict(scan: ObstacleScan, a: Assessment, depth: float) -> dict[str, Any]:
    import numpy as np

    return {
        "valid_fraction": _r(scan.valid_fraction),
        "blind": scan.blind,
        "detection_depth_m": depth,
        "obstacle": a.obstacle,
        "nearest_m": _r(a.nearest_m),
        "nearest_offset_m": _r(a.nearest_offset_m),
        "weight_left": _r(a.weight_left),
        "weight_right": _r(a.weight_right),
        "turn": a.turn.value if a.turn else None,
        "columns": int(scan.column_offsets.size),
        "columns_hit": int(np.count_nonzero(scan.column_nearest <= depth)),
    }


def write_detection_plot(path: str, depth: np.ndarray, hits: np.ndarray, envelope_mask: np.ndarray,
                         scan: ObstacleScan, max_depth: float, params: Params) -> None:
    """Left: the depth image colour-mapped (invalid black), the envelope's pixels outlined and its
    hits in magenta. Right: the obstacle vector seen from above (rover at the bottom, + right)."""
    import cv2
    import numpy as np

    h, w = depth.shape
    finite = np.isfinite(depth) & (depth > 0)
    lo, hi = params.min_range, params.max_range
    norm = np.clip((np.where(finite, depth, hi) - lo) / (hi - lo), 0, 1)
    img = cv2.applyColorMap((255 * (1 - norm)).astype(np.uint8), cv2.COLORMAP_JET)
    img[~finite] = 0
    img[hits] = (255, 0, 255)
    contours, _ = cv2.findContours(envelope_mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(img, contours, -1, (255, 255, 255), 1)

    # Top view: metres to pixels so that max_range fills the panel's height.
    pw = max(h, 320)
    top = np.full((h, pw, 3), 30, np.uint8)
    scale = (h - 30) / max(params.max_range, 1e-3)
    ox, oy = pw // 2, h - 15

    def px(lateral: float, forward: float) -> tuple[int, int]:
        return int(round(ox + lateral * scale)), int(round(oy - forward * scale))

    half = params.envelope_half_width
    for m in range(1, int(params.max_range) + 1):   # a line every metre ahead
        cv2.line(top, px(-pw / 2 / scale, m), px(pw / 2 / scale, m), (55, 55, 55), 1)
        cv2.putText(top, f"{m} m", px(half + 0.05, m - 0.02), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                    (140, 140, 140), 1, cv2.LINE_AA)
    cv2.rectangle(top, px(-half, params.max_range), px(half, 0.0), (90, 90, 90), 1)
    cv2.line(top, px(-half, max_depth), px(half, max_depth), (0, 200, 255), 1)
    cv2.line(top, px(params.side_split_offset, 0), px(params.side_split_offset, params.max_range), (70, 70, 70), 1)
    cw = scan.column_offsets[1] - scan.column_offsets[0] if scan.column_offsets.size > 1 else 0.01
    for off, d in zip(scan.column_offsets, scan.column_nearest):
        if np.isfinite(d):
            colour = (0, 0, 255) if d <= max_depth else (0, 160, 0)
            cv2.rectangle(top, px(off - cw / 2, d), px(off + cw / 2, d - 0.02), colour, -1)
    cv2.rectangle(top, px(-params.robot_width / 2, params.robot_length / 2),
                  px(params.robot_width / 2, -params.robot_length / 2), (255, 255, 255), 1)
    a = scan.assess(max_depth, params.near_threshold, params.side_split_offset)
    label = (f"nearest {a.nearest_m:.2f} m at {a.nearest_offset_m:+.2f} m, turn {a.turn.value}"
             if a.obstacle else "no obstacle") + (" BLIND" if scan.blind else "")
    cv2.putText(top, label, (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    cv2.putText(img, f"valid {100 * scan.valid_fraction:.0f} %", (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                (255, 255, 255), 1, cv2.LINE_AA)
    if not cv2.imwrite(str(path), np.hstack([img, top])):
        raise InputError(str(path), None, "cannot write the plot (expected a writable .png path)")


def main(args: argparse.Namespace) -> int:
    # numpy, OpenCV and the detection are imported here, not for `aroa --help` (seconds on the board).
    from aroa_bt.drivers.recordings import is_recording
    from aroa_bt.perception.camera_model import KINECT2_IR, CameraModel, load_camera_model
    from aroa_bt.perception.depth_correction import load_depth_correction
    from aroa_bt.perception.detector import Detector

    check_output_path(args.plot, "plot (--plot)")  # before any work: a bad path fails at once
    params, mission_calib = read_mission(args.mission)
    if args.depth_scale is not None and not (args.depth_scale > 0 and math.isfinite(args.depth_scale)):
        raise InputError(None, "--depth-scale", f"expected a positive number of metres per unit, got {args.depth_scale}")
    if is_recording(args.file):
        return _detect_recording(args, params, mission_calib)
    for option, value in (("--topic", args.topic), ("--frame", args.frame)):
        if value is not None:
            raise InputError(None, option, f"is for recordings (.mcap, .bag, a ROS 2 bag); {args.file} is a frame")
    kind, data = load_frame(args.file, args.depth_scale)
    h, w = data.shape[:2]
    calib = args.camera or (str(mission_calib) if mission_calib else None)
    if calib:
        camera: CameraModel = load_camera_model(calib)
        if (camera.width, camera.height) != (w, h):
            raise InputError(calib, None, f"the camera model is {camera.width}x{camera.height} "
                                          f"but {args.file} is {w}x{h}")
    else:
        camera = KINECT2_IR
        if (camera.width, camera.height) != (w, h):
            raise InputError(args.file, None, f"the frame is {w}x{h}, the default camera model (Kinect v2 IR) "
                                              f"is {camera.width}x{camera.height}: give the frame's calibration with --camera")
    correction = load_depth_correction(args.correction) if args.correction else None
    depth = params.max_range if args.depth is None else args.depth
    if not (depth > 0 and math.isfinite(depth)):
        raise InputError(None, "--depth", f"expected a positive detection depth in m, got {depth}")
    det = Detector.from_params(camera, params, correction)
    scan = det.scan_points(data) if kind == "cloud" else det.scan(data)
    a = scan.assess(depth, params.near_threshold, params.side_split_offset)
    result = result_dict(scan, a, depth)
    if args.plot:
        z = data[..., 2] if kind == "cloud" else data
        hits = det.hit_mask_points(data) if kind == "cloud" else det.hit_mask(data)
        write_detection_plot(args.plot, z, hits, det.envelope_mask, scan, depth, params)
        result["plot"] = args.plot
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{args.file}: {w}x{h} {kind}, valid in envelope {100 * scan.valid_fraction:.1f} %"
          + (" - BLIND" if scan.blind else ""))
    if a.obstacle:
        side = "right" if a.nearest_offset_m > params.side_split_offset else "left"
        print(f"obstacle within {depth:g} m: nearest {a.nearest_m:.3f} m ahead, {abs(a.nearest_offset_m):.3f} m "
              f"{side} of centre, in {result['columns_hit']} of {result['columns']} columns")
        print(f"weights left {a.weight_left:.2f} right {a.weight_right:.2f}: turn {a.turn.value}")
    else:
        print(f"no obstacle within {depth:g} m")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0


def _detect_recording(args: argparse.Namespace, params: Params, mission_calib: Path | None) -> int:
    """Every frame of a recording's depth topic (or ``--frame N``): one line, or JSON object, each.
    The camera model: --camera, the mission's calibration, the recording's camera info, Kinect v2."""
    from aroa_bt.drivers.recordings import open_depth_recording
    from aroa_bt.perception.camera_model import KINECT2_IR, load_camera_model
    from aroa_bt.perception.depth_correction import load_depth_correction
    from aroa_bt.perception.detector import Detector

    rec = open_depth_recording(args.file, args.topic)
    if args.frame is not None and not 0 <= args.frame < len(rec):
        raise InputError(None, "--frame", f"expected a frame from 0 to {len(rec) - 1} of {args.file} ({rec.topic}), "
                                          f"got {args.frame}")
    if args.plot and args.frame is None and len(rec) > 1:
        raise InputError(None, "--plot", f"draws one frame: {args.file} has {len(rec)}; pick one with --frame N")
    first = rec.depth(args.frame or 0)
    h, w = first.shape
    calib = args.camera or (str(mission_calib) if mission_calib else None)
    camera = load_camera_model(calib) if calib else (rec.camera or KINECT2_IR)
    if (camera.width, camera.height) != (w, h):
        raise InputError(calib or args.file, rec.topic if not calib else None,
                         f"the camera model is {camera.width}x{camera.height} but the frames are {w}x{h}"
                         + ("" if calib else ": give their calibration with --camera"))
    correction = load_depth_correction(args.correction) if args.correction else rec.correction
    depth = params.max_range if args.depth is None else args.depth
    if not (depth > 0 and math.isfinite(depth)):
        raise InputError(None, "--depth", f"expected a positive detection depth in m, got {depth}")
    det = Detector.from_params(camera, params, correction)
    indices = [args.frame] if args.frame is not None else range(len(rec))
    if not args.json:
        print(f"{args.file} {rec.topic}: {len(rec)} frames {w}x{h}")
    for i in indices:
        data = first if i == (args.frame or 0) else rec.depth(i)
        info = rec.frames[i]
        scan = det.scan(data)
        a = scan.assess(depth, params.near_threshold, params.side_split_offset)
        result = {"frame": i, "seq": info.seq, "stamp": _r(info.stamp), **result_dict(scan, a, depth)}
        if args.plot:
            write_detection_plot(args.plot, data, det.hit_mask(data), det.envelope_mask, scan, depth, params)
            result["plot"] = args.plot
        if args.json:
            print(json.dumps(result))
            continue
        seen = (f"obstacle {a.nearest_m:.3f} m ahead at {a.nearest_offset_m:+.3f} m, turn {a.turn.value}"
                if a.obstacle else f"no obstacle within {depth:g} m")
        print(f"frame {i} ({info.stamp:.3f} s): valid {100 * scan.valid_fraction:.1f} %"
              + (" BLIND" if scan.blind else "") + f", {seen}")
    if args.plot and not args.json:
        print(f"wrote {args.plot}")
    return 0
