"""Marks for the whole suite.

``floors``: the tests of the code that leans on numpy, OpenCV, PyYAML, rich or pyserial, the
libraries whose lowest declared versions (tools/floors.txt, Debian bookworm's on the rover) differ
from the newest. run-tests runs these again on the floors; the rest exercise the project's own
logic, the same on any version of them. A test module is in when its path starts with one of these.
``--floors-only`` collects no other module (the floors venv has only the test libraries these use).
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

FLOOR_PATHS = (
    "tests/perception/",      # numpy and OpenCV: depth, point clouds, detection, the local map
    "tests/calibration/",     # OpenCV: chessboards, intrinsics, stereo, planes; PyYAML: calibration files
    # numpy and OpenCV: the renderer, the camera; PyYAML: the world files. Not the rover model,
    # the IR rangers, the contacts, the faults, the battery or the kidnap (plain arithmetic on
    # numpy's random generator), nor the bench's furnished rooms.
    "tests/sim/test_sim_render.py",
    "tests/sim/test_sim_camera.py",
    "tests/sim/test_sim_world.py",
    # pyserial: the link over a pty. Not the codec (test_protocol.py: struct and bytes only).
    "tests/drivers/test_arduino_pty.py",
    "tests/drivers/test_battery_pty.py",
    "tests/drivers/test_executive_over_pty.py",
    "tests/check/",           # pyserial and PyYAML: the pre-mission checks
    "tests/formats/",         # numpy arrays in CDR and MCAP
    "tests/navigation/test_planner.py",      # OpenCV: inflation and the way's clearance
    "tests/navigation/test_footprint",       # numpy: the footprint and the map queries
    "tests/executive/test_inputs.py",        # PyYAML: missions and worlds
    "tests/executive/test_yaml_inputs.py",
    "tests/executive/test_params.py",
    "tests/executive/test_view.py",          # rich: the terminal view
    "tests/executive/test_plot.py",          # OpenCV: the plot
    "tests/executive/test_camera_chain.py",
    "tests/console/test_console_wire.py",    # OpenCV: the map image sent to the page
    "tests/maps/",            # numpy, OpenCV and PyYAML: map files in the ROS map_server format
    "tests/missions/test_sim_missions.py::test_same_seed_same_run",  # one whole mission
)


#: The modules that take longest, longest first (worker seconds in a fresh clone's run of the suite
#: on 2 cores, of 989 in all; the floors run's 184 is led by test_recording.py's 60). Only the order
#: the tests are handed out in: a module missing here, or one that has grown, costs some balance at most.
HEAVIEST_FIRST = (
    "tests/navigation/test_map_route_missions.py",     # 144 s: three missions of 46-55 s
    "tests/navigation/test_failure_mechanisms.py",     # 154 s, one of 48 s
    "tests/navigation/test_poles.py",                  # 75 s, one of 45 s
    "tests/localisation/test_localisation_missions.py",  # 62 s, one of 36 s
    "tests/formats/test_recording.py",                 # 44 s; 60 s on the floors
)


def pytest_configure(config: pytest.Config) -> None:
    # Each xdist worker a session of its own, as the executive is on the rover (its terminal, its
    # systemd unit): Linux's autogroup then shares the CPU between the workers, and the nice-19
    # writers a worker's missions start (recording, ROS 2 bridge) finish at that worker's share once
    # the mission is over. In one session with the other worker's tests they got 1.5 % of a core:
    # a recorded mission waited 30 s for its file, and 3 minutes beside two busy loops.
    if os.environ.get("PYTEST_XDIST_WORKER"):
        try:
            os.setsid()
        except OSError:  # already a session's leader
            pass


def pytest_keyboard_interrupt(excinfo) -> None:
    # Ctrl-C reaches the terminal's process group, which the workers left: the controller hands
    # it on to each worker's session, so that they stop at once, as they did inside the group.
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return
    me = str(os.getpid())
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            pid, ppid = int(stat.parent.name), stat.read_text().rsplit(")", 1)[1].split()[1]
            if ppid == me and os.getsid(pid) == pid:
                os.killpg(pid, signal.SIGINT)
        except (OSError, IndexError, ValueError):  # gone meanwhile, or not ours to signal
            continue


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--floors-only", action="store_true",
                     help="collect only the test modules FLOOR_PATHS names (run-tests' run on the floors, "
                          "whose venv has only the test libraries those use)")


def _in_floors(rel: str) -> bool:
    """A test module or folder (path from the root) that is, or holds, one FLOOR_PATHS names."""
    return any(rel.startswith(p.split("::")[0]) or p.startswith(rel + "/") for p in FLOOR_PATHS)


def pytest_ignore_collect(collection_path, config: pytest.Config) -> bool | None:
    if not config.getoption("floors_only"):
        return None
    try:
        rel = collection_path.relative_to(config.rootpath).as_posix()
    except ValueError:
        return None
    return None if _in_floors(rel) else True


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.nodeid.startswith(FLOOR_PATHS):
            item.add_marker(pytest.mark.floors)
    # The longest first: run-tests hands the tests out two at a time (--dist load), so the
    # minute-long missions start while the seconds of the rest are still to come to even the
    # workers out, not last with the other worker idle. HEAVIEST_FIRST's modules, then the other
    # modules with whole simulated missions, then the rest, each module in its own order.
    def module(item: pytest.Item) -> str:
        return item.nodeid.split("::")[0]

    slow = {module(item) for item in items if item.get_closest_marker("slow")}
    rank = {m: i for i, m in enumerate(HEAVIEST_FIRST)}
    items.sort(key=lambda item: rank.get(module(item), len(HEAVIEST_FIRST) + (module(item) not in slow)))
