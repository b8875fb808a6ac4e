"""What ``aroa`` imports on its way in: OpenCV, numpy and the simulator only where they are used
(each import costs seconds on the rover's board). Each case is a fresh interpreter."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("cv2", "numpy", "aroa_bt.drivers.sim")
REPO = Path(__file__).resolve().parents[2]


def imports_of(argv: list[str], cwd: Path = REPO) -> tuple[int, list[str]]:
    """Exit code of ``aroa ARGV`` and which of HEAVY it had imported by then."""
    code = ("import sys, json\nfrom aroa_bt.cli import main\n"
            "try:\n    rc = main(json.loads(sys.argv[1]))\nexcept SystemExit as e:\n    rc = e.code\n"
            f"print(json.dumps([rc, [m for m in {HEAVY!r} if m in sys.modules]]), file=sys.stderr)\n")
    r = subprocess.run([sys.executable, "-c", code, json.dumps(argv)], capture_output=True, text=True, cwd=cwd,
                       timeout=120)
    rc, mods = json.loads(r.stderr.strip().splitlines()[-1])
    return rc, mods


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["detect", "--help"], ["tree", "--help"],
                                  ["service", "--udev"], ["params", "--yaml"], ["calibrate", "--help"]])
def test_commands_that_need_no_opencv_import_none(argv):
    rc, mods = imports_of(argv)
    assert rc == 0 and mods == []


def test_a_hardware_mission_does_not_import_the_simulator(tmp_path):
    m = tmp_path / "rover.yaml"
    m.write_text("waypoints: [[0, 1]]\nrover: {driver: arduino, port: /dev/aroa-none}\ncamera: {driver: kinect2}\n")
    rc, mods = imports_of(["run", str(m), "--view", "log"], cwd=tmp_path)
    assert rc != 0  # no such port: nothing opened, nothing moved
    assert "aroa_bt.drivers.sim" not in mods


def test_a_simulated_mission_does(tmp_path):
    # The same check finds the simulator where it is used.
    rc, mods = imports_of(["run", str(REPO / "missions" / "box_avoidance.yaml"), "--fast", "--view", "quiet"])
    assert rc == 0 and set(mods) == set(HEAVY)
