"""``aroa run`` options that record the mission: ``--record FILE`` and ``--record-depth-rate HZ``."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

from aroa_bt.core.errors import InputError
from aroa_bt.core.outputs import check_output_path

if TYPE_CHECKING:
    from aroa_bt.app.mission import Mission


def rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected frames per second, 0 or more (0: every frame), got {text!r}")
    return value


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--record", type=Path, metavar="FILE",
                   help="record the mission into this MCAP file (depth frames, telemetry and pose, commands, "
                        "the tree each tick, events, scans, the local map, the mission; and the ROS 2 topics "
                        "--ros2 publishes, under the same names and types), for Foxglove and `aroa replay`. "
                        "Needs mcap and rosbags (the formats extra)")
    p.add_argument("--record-depth-rate", type=rate, metavar="HZ",
                   help="record depth frames no faster than this, 0: every frame the camera gives (default: the "
                        "record_depth_rate parameter, `aroa params`)")


def recorder_views(args: argparse.Namespace, mission: Mission) -> list:
    """The recorder the options ask for, checked before any driver opens: the file can be written
    and mcap and rosbags are there. The depth rate is the option's, else the mission's parameter;
    the ROS 2 topics are in the mission's ``ros2:`` namespace (default ``/aroa``), as ``--ros2`` has them."""
    params = mission.params
    path = getattr(args, "record", None)
    if path is None:
        if getattr(args, "record_depth_rate", None) is not None:
            raise InputError(None, "--record-depth-rate", "needs --record FILE")
        return []
    check_output_path(path, "recording (--record)")
    from aroa_bt.drivers.recordings import missing_formats

    missing = missing_formats("--record", ("mcap", "rosbags"))
    if missing:
        raise InputError(None, "--record", missing)
    from aroa_bt.app.recording.mcap_writer import McapRecorder
    from aroa_bt.app.ros2.config import Ros2Config
    from aroa_bt.app.ros2.options import checks_said

    hz = params.record_depth_rate if args.record_depth_rate is None else args.record_depth_rate
    return [McapRecorder(path, hz or None, ros2=getattr(mission, "ros2", None) or Ros2Config(),
                         checks=checks_said(args, mission))]
