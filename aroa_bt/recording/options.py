"""``aroa run`` options that record the mission: ``--record FILE`` and ``--record-depth-rate HZ``."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from aroa_bt.errors import InputError
from aroa_bt.outputs import check_output_path


def rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a positive number of frames per second, got {text!r}")
    return value


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--record", type=Path, metavar="FILE",
                   help="record the mission into this MCAP file (depth frames, telemetry and pose, commands, "
                        "the tree each tick, events, scans, the local map, the mission), for Foxglove and "
                        "`aroa replay`. Needs mcap (the formats extra)")
    p.add_argument("--record-depth-rate", type=rate, metavar="HZ",
                   help="record depth frames no faster than this (default: every frame the camera gives)")


def recorder_views(args: argparse.Namespace) -> list:
    """The recorder the options ask for, checked before any driver opens: the file can be written
    and the mcap package is there."""
    path = getattr(args, "record", None)
    if path is None:
        if getattr(args, "record_depth_rate", None) is not None:
            raise InputError(None, "--record-depth-rate", "needs --record FILE")
        return []
    check_output_path(path, "recording (--record)")
    from aroa_bt.drivers.recordings import missing_formats

    missing = missing_formats("--record", ("mcap",))
    if missing:
        raise InputError(None, "--record", missing)
    from aroa_bt.recording.mcap_writer import McapRecorder

    return [McapRecorder(path, args.record_depth_rate)]
