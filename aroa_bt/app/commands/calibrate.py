"""aroa calibrate: camera intrinsics, stereo extrinsics, depth bias and the camera mount.

Each subcommand checks all its input first and writes its files only when the calibration
succeeded: a bad picture set, a wall that is not flat or mismatched counts write nothing.

  aroa calibrate intrinsics ir/*.png --board 5x7 --square 0.03 --out calib_ir.yaml --format iai --plot cov.png
  aroa calibrate stereo --left-camera calib_ir.yaml --right-camera calib_color.yaml \\
      --pairs i1.png c1.png i2.png c2.png ... --board 5x7 --square 0.03 --out calib_pose.yaml --format iai
  aroa calibrate depth wall_1m.png wall_2m.png --distances 1.0 2.0 --camera calib_ir.yaml --out depth.yaml
  aroa calibrate mount floor*.png --camera calib_ir.yaml --out mount.yaml

The depth correction is the model of aroa_bt.perception.depth_correction; the mount is written as a
params: block (camera_height, camera_pitch, camera_roll) for a mission.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from aroa_bt.core.errors import InputError
from aroa_bt.core.outputs import check_output_path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="calibrate the camera: intrinsics, stereo, depth bias, mount",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    cal = p.add_subparsers(dest="calibration", required=True, metavar="WHAT")

    q = cal.add_parser("intrinsics", help="camera matrix and distortion from chessboard pictures")
    q.add_argument("images", nargs="+", metavar="IMAGES", help="pictures of the chessboard")
    _board_args(q)
    q.add_argument("--fix-aspect", action="store_true", help="fx = fy (CALIB_FIX_ASPECT_RATIO)")
    q.add_argument("--terms", type=int, default=5, choices=(5, 4, 2),
                   help="distortion terms: 5 = k1 k2 p1 p2 k3, 4 = no k3, 2 = k1 k2 only")
    q.add_argument("--json", action="store_true", help="print the result as one JSON object")
    q.add_argument("--plot", metavar="PNG", help="draw the coverage of the corners over the image")
    q.add_argument("--out", metavar="FILE", help="write the camera file (YAML)")
    q.add_argument("--format", choices=("aroa", "iai"), default="aroa",
                   help="camera file format: the project's YAML or iai_kinect2's calib_ir.yaml")
    q.set_defaults(func=main_intrinsics)

    s = cal.add_parser("stereo", help="rotation and translation between two calibrated cameras")
    s.add_argument("--left-camera", required=True, metavar="FILE", help="camera file of the left (IR) camera")
    s.add_argument("--right-camera", required=True, metavar="FILE", help="camera file of the right (colour) camera")
    s.add_argument("--pairs", nargs="+", required=True, metavar="IMAGE",
                   help="pictures taken together: L1 R1 L2 R2 ...")
    _board_args(s)
    s.add_argument("--json", action="store_true", help="print the result as one JSON object")
    s.add_argument("--out", metavar="FILE", help="write R, T and the RMS as YAML")
    s.add_argument("--format", choices=("aroa", "iai"), default="aroa",
                   help="the project's YAML or iai_kinect2's calib_pose.yaml")
    s.set_defaults(func=main_stereo)

    d = cal.add_parser("depth", help="depth bias and its drift across the image from a flat wall")
    d.add_argument("frames", nargs="+", metavar="FRAMES", help="depth frames of a wall facing the camera")
    d.add_argument("--distances", nargs="+", type=float, required=True, metavar="D",
                   help="true distance of the wall for each frame, m, along the optical axis")
    _depth_args(d)
    d.add_argument("--out", metavar="FILE", help="write the depth correction (YAML)")
    d.set_defaults(func=main_depth)

    m = cal.add_parser("mount", help="camera height, pitch and roll from frames of the empty floor")
    m.add_argument("frames", nargs="+", metavar="FRAMES", help="depth frames of the empty floor")
    _depth_args(m)
    m.add_argument("--out", metavar="FILE", help="write a YAML params: block for a mission")
    m.set_defaults(func=main_mount)

    g = cal.add_parser("gyro", help="the gyro's scale: turns in place both ways, checked by the scan matcher",
                       description="Turns the rover in place, TURNS full turns clockwise and as many back, "
                                   "facing furniture or a room's corner, and checks each way against the view "
                                   "before: the gyro's scale error apart from its bias. Writes the scale into "
                                   "the firmware's gyro_scale.h (rebuild and upload the firmware after).")
    g.add_argument("mission", type=Path, metavar="MISSION", help="a mission file: its rover and camera are used")
    g.add_argument("--turns", type=int, default=2, metavar="N", help="full turns each way (default 2)")
    g.add_argument("--out", type=Path, metavar="FILE",
                   help="write the scale here (the firmware's firmware/aroa_rover/gyro_scale.h)")
    g.add_argument("--scale-before", type=float, metavar="S",
                   help="the GYRO_SCALE the firmware runs with (default: read from --out, else 1.01)")
    g.add_argument("--seed", type=int, default=0, metavar="N", help="the simulator's seed")
    g.add_argument("--skip-checks", action="store_true", help="a real rover without the pre-mission checks")
    g.add_argument("--json", action="store_true", help="print the result as one JSON object")
    g.set_defaults(func=main_gyro)


def _board_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--board", required=True, metavar="COLSxROWS", help="inner corners of the chessboard, e.g. 9x6")
    p.add_argument("--square", required=True, type=float, metavar="METRES", help="side of one square, m")


def _depth_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--camera", metavar="FILE", help="camera file (default: the Kinect v2 IR calibration)")
    p.add_argument("--depth-scale", type=float, default=None, metavar="S",
                   help="metres per unit of the stored depth (default: by file type)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")


def _check_out(path: str | None, key: str = "--out") -> None:
    """Fail before any work when the output cannot be written where asked."""
    check_output_path(path, f"output ({key})")


def _print(obj: dict, as_json: bool, text: str) -> None:
    print(json.dumps(obj, indent=2) if as_json else text)


def main_intrinsics(args: argparse.Namespace) -> int:
    from aroa_bt.calibration.chessboard import Board
    from aroa_bt.calibration.intrinsics import calibrate_images
    from aroa_bt.calibration.plots import coverage_image, write_png

    board = Board.parse(args.board, args.square)
    _check_out(args.out)
    _check_out(args.plot, "--plot")
    result = calibrate_images(args.images, board, fix_aspect=args.fix_aspect, terms=args.terms)
    picture = coverage_image(result.detections, (result.model.width, result.model.height)) if args.plot else None
    if args.out:
        from aroa_bt.perception.camera_model import save_camera_model
        save_camera_model(result.model, args.out, format=args.format)
    if picture is not None:
        write_png(args.plot, picture)
    m = result.model
    lines = [f"camera {m.width}x{m.height}: fx {m.fx:.3f}  fy {m.fy:.3f}  cx {m.cx:.3f}  cy {m.cy:.3f} px",
             "distortion k1 k2 p1 p2 k3: " + " ".join(f"{x:.6g}" for x in m.dist),
             f"RMS reprojection error {result.rms:.4f} px over {len(result.used)} images"]
    lines += [f"  {Path(p).name}: {e:.4f} px" for p, e in result.per_image.items()]
    lines += [f"rejected {Path(p).name}: {r}" for p, r in result.rejected]
    if args.out:
        lines.append(f"wrote {args.out} ({args.format})")
    if args.plot:
        lines.append(f"wrote {args.plot}")
    _print(result.to_dict(), args.json, "\n".join(lines))
    return 0


def main_stereo(args: argparse.Namespace) -> int:
    from aroa_bt.calibration.chessboard import Board
    from aroa_bt.calibration.stereo import calibrate_pairs, save_stereo
    from aroa_bt.perception.camera_model import load_camera_model

    board = Board.parse(args.board, args.square)
    _check_out(args.out)
    if len(args.pairs) % 2:
        raise InputError(None, "--pairs", f"expected pictures in pairs L1 R1 L2 R2 ..., got an odd number ({len(args.pairs)})")
    left, right = load_camera_model(args.left_camera), load_camera_model(args.right_camera)
    pairs = list(zip(args.pairs[0::2], args.pairs[1::2]))
    result = calibrate_pairs(pairs, board, left, right)
    if args.out:
        save_stereo(result, args.out, format=args.format)
    lines = ["rotation (left camera -> right camera):"]
    lines += ["  " + "  ".join(f"{x: .6f}" for x in row) for row in result.rotation]
    lines.append("translation, m: " + "  ".join(f"{x: .5f}" for x in result.translation))
    lines.append(f"RMS reprojection error {result.rms:.4f} px over {len(result.used)} pairs")
    lines += [f"rejected {Path(a).name} {Path(b).name}: {r}" for (a, b), r in result.rejected]
    if args.out:
        lines.append(f"wrote {args.out}")
    _print(result.to_dict(), args.json, "\n".join(lines))
    return 0


def _camera(path: str | None):
    if path is None:
        from aroa_bt.perception.camera_model import KINECT2_IR
        return KINECT2_IR
    from aroa_bt.perception.camera_model import load_camera_model
    return load_camera_model(path)


def main_depth(args: argparse.Namespace) -> int:
    from aroa_bt.calibration.depth_bias import fit_depth_bias
    from aroa_bt.calibration.depth_io import read_frames

    _check_out(args.out)
    if len(args.frames) != len(args.distances):
        raise InputError(None, "--distances", f"expected one distance per frame: {len(args.frames)} frames, "
                         f"{len(args.distances)} distances")
    camera = _camera(args.camera)
    frames = read_frames(args.frames, args.depth_scale, camera)
    result = fit_depth_bias(frames, args.distances, camera, names=args.frames)
    if args.out:
        result.correction.save(args.out)
    c = result.correction
    lines = [f"depth correction (add to the measured depth), m: a {c.a:+.4f}  b {c.b:+.4f} (x, left -1 to "
             f"right +1)  c {c.c:+.4f} (y, top -1 to bottom +1)  shift {c.shift_m:+.4f}",
             f"residuals after correction: RMS {result.rms * 1000:.1f} mm, max {result.max_abs * 1000:.1f} mm "
             f"over {result.n_points} pixels"]
    lines += [f"  {Path(n).name}: wall at {d:.3f} m, mean error before {e * 1000:+.1f} mm, flatness "
              f"{f * 1000:.1f} mm RMS" for n, d, e, f in zip(args.frames, args.distances, result.mean_error,
                                                           result.flatness)]
    if args.out:
        lines.append(f"wrote {args.out}")
    _print(result.to_dict(), args.json, "\n".join(lines))
    return 0


def main_mount(args: argparse.Namespace) -> int:
    from aroa_bt.calibration.depth_io import read_frames
    from aroa_bt.calibration.mount import fit_mount, params_yaml

    _check_out(args.out)
    camera = _camera(args.camera)
    frames = read_frames(args.frames, args.depth_scale, camera)
    result = fit_mount(frames, camera, names=args.frames)
    text = params_yaml(result)
    if args.out:
        Path(args.out).write_text(text)
    lines = [f"camera height {result.height:.4f} m, pitch {result.pitch:+.2f} deg (down +), roll "
             f"{result.roll:+.2f} deg (clockwise from behind +)",
             f"floor plane residual RMS {result.rms * 1000:.1f} mm over {result.n_inliers} points "
             f"({result.inlier_fraction:.0%} of the valid pixels)", "", text.rstrip()]
    if args.out:
        lines.append(f"wrote {args.out}")
    _print(result.to_dict(), args.json, "\n".join(lines))
    return 0


def main_gyro(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from aroa_bt.app.mission import load_mission
    from aroa_bt.app.rig import build_rig
    from aroa_bt.calibration.gyro import DEFAULT_SCALE, CalibrationError, GyroCalibrator, read_scale, write_scale
    from aroa_bt.drivers.link import RoverLink

    if args.turns < 1 or args.turns > 20:
        raise InputError(None, "--turns", f"expected 1 to 20 full turns, got {args.turns}")
    _check_out(str(args.out) if args.out else None)
    try:
        before = args.scale_before if args.scale_before is not None else (
            read_scale(args.out) if args.out else DEFAULT_SCALE)
    except CalibrationError as e:
        raise InputError(str(args.out), "GYRO_SCALE", str(e)) from None
    if not (0.5 < before < 2.0):
        raise InputError(None, "--scale-before", f"expected a scale near 1, got {before}")
    mission = load_mission(args.mission)
    rig = build_rig(mission, fast=True, seed=args.seed)
    try:
        if not (args.skip_checks or mission.uses_sim):
            from aroa_bt.app.preflight import passes_before_run

            if not passes_before_run(mission, rig, None):
                return 1
        link = RoverLink(rig.rover, rig.clock, mission.params.resend_period)
        try:
            cal = GyroCalibrator(link, rig.obstacles, rig.clock, mission.params, before).measure(args.turns)
        except CalibrationError as e:
            print(f"aroa calibrate gyro: {e} (the rover was sent STOP; nothing written)", file=sys.stderr)
            return 1
    finally:
        rig.close()
    if args.out:
        write_scale(args.out, cal)
    lines = cal.lines() + ([f"wrote {args.out}: rebuild and upload the firmware"] if args.out else [])
    _print(asdict(cal) | {"scale": cal.scale, "uncertainty": cal.uncertainty}, args.json, "\n".join(lines))
    return 0
