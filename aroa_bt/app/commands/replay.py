"""aroa replay RECORDING: re-run the perception and the tree, open loop, on a recorded mission.

The recording (``aroa run --record``) stands in for the rig: its telemetry is the rover, its depth
frames the camera, each at the time it was recorded. The tree runs as it did and its commands go
nowhere. At the end the scans computed again are compared with those the run recorded.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from aroa_bt.core.errors import InputError
from aroa_bt.core.outputs import check_output_path

END_REASON = "end of the recording"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="re-run perception and the tree open loop on a recorded mission (MCAP)")
    p.add_argument("recording", type=Path, metavar="RECORDING", help="an MCAP file written by `aroa run --record`")
    p.add_argument("--view", choices=("live", "log", "quiet"), default=None,
                   help="live tree view (default on a terminal), event log (default otherwise) or nothing")
    p.add_argument("--fast", action="store_true", help="replay as fast as the machine allows")
    p.add_argument("--result", type=Path, metavar="JSON", help="write the result and the scan comparison as JSON here")
    p.set_defaults(func=main)


class ScanCollector:
    """A view that keeps each new scan the replay computes, by frame seq; it stops the replay
    when the recording has no more telemetry."""

    def __init__(self, end: float) -> None:
        self.end = end
        self.scans: dict[int, Any] = {}

    def start(self, run) -> None:
        pass

    def update(self, run) -> None:
        scan = run.snapshot.scan if run.snapshot is not None else None
        if scan is not None and scan.seq not in self.scans:
            self.scans[scan.seq] = scan
        if run.clock.now() >= self.end:
            run.operator.stop(END_REASON)

    def stop(self, run, result) -> None:
        pass


def _same(recorded: dict[str, Any], scan) -> bool:
    """The recorded scan is the replayed one: the columns and, where the recording has it, the
    whole-view scan, every field it holds (recordings made before ``hit_bearing`` and
    ``ray_bearings`` were kept lack them)."""
    import numpy as np  # not for `aroa --help`

    from aroa_bt.app.recording.items import wide_scan

    def close(values: list, replayed) -> bool:
        a = np.array([math.inf if v is None else v for v in values], dtype=float)
        b = np.asarray(replayed, dtype=float)
        return a.shape == b.shape and np.allclose(a, b, rtol=0, atol=1e-6)

    if not (bool(recorded["blind"]) == bool(scan.blind)
            and math.isclose(recorded["valid_fraction"], scan.valid_fraction, rel_tol=0, abs_tol=1e-9)
            and close(recorded["column_nearest"], scan.column_nearest)):
        return False
    wide = recorded.get("wide")
    if wide is None or scan.wide is None:
        return wide is None and scan.wide is None
    replayed = wide_scan(scan.wide)
    return all(close(wide[f], np.frombuffer(raw, np.float64)) for f, raw in replayed.items() if f in wide)


def compare_scans(recorded: dict[int, dict[str, Any]], replayed: dict[int, Any]) -> dict[str, Any]:
    """How many of the replayed scans equal the recorded scan of the same frame (1 um)."""
    common = sorted(set(recorded) & set(replayed))
    differ = [seq for seq in common if not _same(recorded[seq], replayed[seq])]
    return {"recorded": len(recorded), "replayed": len(replayed), "compared": len(common),
            "same": len(common) - len(differ), "differ": differ[:20]}


def build_replay(path: Path, fast: bool = True):
    """The run of a recording on its recorded rover and camera: (Run, ScanCollector, RecordedRun)."""
    from aroa_bt.app.mission import Mission
    from aroa_bt.app.rig import Rig
    from aroa_bt.app.ros2.config import Ros2Config
    from aroa_bt.app.ros2.names import qualified
    from aroa_bt.app.ros2.stream import DEPTH_IMAGE
    from aroa_bt.app.runner import Run
    from aroa_bt.app.tree import resolve_tree
    from aroa_bt.core.clock import ManualClock
    from aroa_bt.core.params import Params
    from aroa_bt.core.waypoints import Waypoint
    from aroa_bt.drivers.recordings import open_depth_recording, read_recorded_run, recorded_depth_topic
    from aroa_bt.drivers.replay import RecordedRover, StampedReplayCamera
    from aroa_bt.drivers.rover import Pose
    from aroa_bt.perception.camera_model import KINECT2_IR
    from aroa_bt.perception.detector import Detector
    from aroa_bt.perception.sensor import DepthObstacleSensor

    rec = read_recorded_run(path)
    m = rec.mission
    f = str(path)
    known = {fl.name for fl in Params.schema()}
    params = Params.from_mapping({k: v for k, v in m["params"].items() if k in known}, f, "/mission.params")
    tree = Path(m["tree"])
    if not tree.is_file():  # recorded elsewhere: the packaged tree of the same name
        tree = resolve_tree(tree.stem)
    topic = recorded_depth_topic(path, DEPTH_IMAGE, qualified(Ros2Config().namespace, DEPTH_IMAGE))
    frames = open_depth_recording(path, topic)
    model = frames.camera or KINECT2_IR
    mission = Mission(file=path, name=m.get("name", path.stem), tree=tree,
                      waypoints=tuple(Waypoint(float(x), float(y)) for x, y in m["waypoints"]),
                      start=Pose(m["start"]["x"], m["start"]["y"], m["start"]["heading"]),
                      rover={"driver": "replay"}, camera={"driver": "replay", "source": f}, world=None,
                      params=params, description="replay of " + f, uses_sim=False)
    clock = ManualClock(start=0.0, pace=0.0 if fast else 1.0)
    rover = RecordedRover(rec.telemetry, clock, offset=rec.start)
    camera = StampedReplayCamera(frames, clock, model, offset=rec.start, camera_timeout=params.camera_timeout,
                                 renumber=m.get("depth_rate_hz") is not None)
    sensor = DepthObstacleSensor(camera, Detector.from_params(model, params, frames.correction))
    rig = Rig(clock, rover, sensor, None, [camera.close])
    run = Run(mission, rig)
    last_frame = frames.frames[-1].stamp - rec.start
    return run, ScanCollector(max(rover.end, last_frame)), rec


def main(args: argparse.Namespace) -> int:
    from aroa_bt.app.view import make_view

    result_path = check_output_path(args.result, "result (--result)")
    if not args.recording.exists():
        raise InputError(args.recording, None, "recording not found")
    run, collector, rec = build_replay(args.recording, fast=args.fast)
    result = run.execute([make_view(args.view), collector])
    scans = compare_scans(rec.scans, collector.scans)
    print(f"{args.recording}: {scans['replayed']} scans replayed, {scans['compared']} compared with the "
          f"recording's: {scans['same']} the same" + (f", {len(scans['differ'])} differ (frames "
                                                      f"{', '.join(map(str, scans['differ']))})" if scans["differ"] else ""))
    if result_path:
        result_path.write_text(json.dumps({"result": result.to_json(), "scans": scans}, indent=2) + "\n")
    if result.interrupted:
        print(f"aroa: {result.reason}", file=sys.stderr)
        return result.exit_code
    if result.error:
        print(f"aroa: {result.reason}", file=sys.stderr)
        return 1
    return 0
