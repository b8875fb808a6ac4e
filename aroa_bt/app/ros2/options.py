"""``aroa run`` options of the ROS 2 bridge: ``--ros2 [ENDPOINT]`` and ``--ros2-control``."""

from __future__ import annotations

import argparse
import importlib.util

from aroa_bt.app.ros2.config import DEFAULT_ENDPOINT, Ros2Config, check_endpoint
from aroa_bt.core.errors import InputError


def endpoint(text: str) -> str:
    try:
        return check_endpoint(text, None, "--ros2")
    except InputError as e:
        raise argparse.ArgumentTypeError(e.detail) from None


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ros2", nargs="?", const="", default=None, type=lambda t: endpoint(t) if t else "",
                   metavar="ENDPOINT",
                   help=f"publish the rover as a ROS 2 node over Zenoh, as rmw_zenoh does (odom, tf, scan, maps, "
                        f"plan, diagnostics, rosout), through the Zenoh router at ENDPOINT (default {DEFAULT_ENDPOINT}; "
                        "the mission's ros2: block sets the rest). Needs eclipse-zenoh (the ros2 extra)")
    p.add_argument("--ros2-control", action="store_true",
                   help="also take goal_pose (adds a waypoint), aroa/stop and aroa/pause from the ROS 2 graph")


def missing() -> str | None:
    """What the bridge needs that is not installed, as an instruction; None when all is there."""
    gone = [name for module, name in (("zenoh", "eclipse-zenoh"), ("rosbags", "rosbags"))
            if importlib.util.find_spec(module) is None]
    if gone:
        return f"needs {' and '.join(gone)}: pip install 'aroa-bt[ros2]'"
    return None


def checks_said(args: argparse.Namespace, mission) -> str:
    """The pre-mission checks as ``diagnostics`` says them (a real rover's run only starts once they pass)."""
    if mission.uses_sim:
        return "not run: simulator"
    if getattr(args, "skip_checks", False):
        return "skipped: --skip-checks"
    return "passed (aroa check, before the run)"


def ros2_views(args: argparse.Namespace, mission) -> list:
    """The bridge these options (or the mission's ``ros2:`` block) ask for, on the graph before any
    driver opens: no router is an error now, with nothing moved."""
    wanted = getattr(args, "ros2", None)
    config: Ros2Config | None = getattr(mission, "ros2", None)
    control = bool(getattr(args, "ros2_control", False))
    if wanted is None and config is None:
        if control:
            raise InputError(None, "--ros2-control", "needs --ros2 [ENDPOINT] (or a ros2: block in the mission)")
        return []
    need = missing()
    if need:
        raise InputError(None, "--ros2", need)
    config = (config or Ros2Config()).with_options(wanted or None, control)
    from aroa_bt.app.ros2.view import Ros2View

    view = Ros2View(config, mission.params, checks_said(args, mission))
    view.connect()
    return [view]
