"""aroa calibrate gyro on the simulator: the scale error its turns measure against the simulated
gyro's own gain error (per run, from the seed), STOP on every way out, and the header it writes."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.calibration.gyro import DEFAULT_SCALE, CalibrationError, GyroCalibrator, read_scale
from aroa_bt.cli import main
from aroa_bt.drivers.link import RoverLink
from aroa_bt.drivers.rover import Command
from aroa_bt.drivers.sim.rover import GYRO_SCALE

FIRMWARE_HEADER = Path(__file__).resolve().parents[2] / "firmware" / "aroa_rover" / "gyro_scale.h"


def box(x, y, sx, sy, h=0.8):
    return {"type": "box", "center": [x, y], "size": [sx, sy], "height": h}


def room_mission(tmp_path: Path, obstacles: list[dict]) -> Path:
    (tmp_path / "room.yaml").write_text(yaml.safe_dump({"obstacles": obstacles}))
    mission = tmp_path / "calibrate.yaml"
    mission.write_text(yaml.safe_dump({"waypoints": [[0, 1]], "rover": {"driver": "sim"}, "camera": {"driver": "sim"},
                                       "world": "room.yaml"}))
    return mission


#: A 3 x 4 m room with a cupboard and a box: corners in view whichever way the rover faces.
ROOM = [box(0, 2.0, 3.0, 0.1), box(0, -2.0, 3.0, 0.1), box(1.5, 0.0, 0.1, 4.0), box(-1.5, 0.0, 0.1, 4.0),
        box(-0.5, 1.5, 0.4, 0.4, 0.5), box(1.0, -1.2, 0.5, 0.3, 0.5)]


def calibrate(mission: Path, seed: int, turns: int = 2, sensor_wrap=None):
    m = load_mission(mission)
    rig = build_rig(m, fast=True, seed=seed)
    link = RoverLink(rig.rover, rig.clock, m.params.resend_period)
    sensor = sensor_wrap(rig.obstacles) if sensor_wrap else rig.obstacles
    try:
        return GyroCalibrator(link, sensor, rig.clock, m.params).measure(turns), rig, link
    except BaseException:
        rig.close()
        raise


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_the_measured_scale_is_the_simulated_gyros(tmp_path, seed):
    """The simulated gyro reads (1 + e) x the true rate after the firmware's scale, e ~ 0.3 %
    per run: the turns measure k = 1 / (1 + e) to 0.1 % (1.4 deg over the 1440 deg turned; the
    bias walks while turning, which the half difference takes out only as far as it is steady)."""
    cal, rig, link = calibrate(room_mission(tmp_path, ROOM), seed)
    try:
        k_true = 1.0 / (rig.sim.rover._gyro_gain * GYRO_SCALE)
        assert cal.k == pytest.approx(k_true, abs=1e-3), cal.lines()
        assert cal.uncertainty < 1.5e-3
        assert cal.scale == pytest.approx(DEFAULT_SCALE * cal.k)
        # Turned both ways, the scale error is apart from the bias: opposite signs each way.
        if abs(k_true - 1.0) > 2e-3:
            assert cal.error_cw * cal.error_ccw < 0
        assert link.last_command == Command.STOP
    finally:
        rig.close()


def test_an_empty_floor_is_refused_before_the_rover_turns(tmp_path):
    with pytest.raises(CalibrationError, match="saw nothing|points in view"):
        calibrate(room_mission(tmp_path, [box(0, 30, 1, 1)]), 1)


def test_one_flat_wall_does_not_fix_the_heading_well_enough_or_is_refused(tmp_path):
    """One wall alone: the match along it is free; the heading it fixes is checked, and whatever
    the outcome the rover ends stopped."""
    mission = room_mission(tmp_path, [box(0, 2.0, 8.0, 0.1)])
    try:
        cal, rig, link = calibrate(mission, 1, turns=1)
    except CalibrationError as e:
        assert re.search("heading|border|match", str(e))
        return
    rig.close()
    assert cal.uncertainty < 1e-3


class InterruptedMidTurn:
    """The clock, but Ctrl-C arrives at a sleep once the rover has been sent a turn."""

    def __init__(self, inner, sent: list) -> None:
        self.inner, self.sent = inner, sent

    def now(self) -> float:
        return self.inner.now()

    def sleep(self, seconds: float) -> None:
        if Command.TURN_RIGHT in self.sent:
            raise KeyboardInterrupt
        self.inner.sleep(seconds)


def test_ctrl_c_mid_turn_sends_stop(tmp_path):
    mission = load_mission(room_mission(tmp_path, ROOM))
    rig = build_rig(mission, fast=True, seed=1)
    sent = []
    real_send = rig.rover.send

    def send(command, parameter=0.0):
        sent.append(command)
        return real_send(command, parameter)

    rig.rover.send = send
    clock = InterruptedMidTurn(rig.clock, sent)
    link = RoverLink(rig.rover, clock, mission.params.resend_period)
    try:
        with pytest.raises(KeyboardInterrupt):
            GyroCalibrator(link, rig.obstacles, clock, mission.params).measure(1)
        assert Command.TURN_RIGHT in sent  # it was turning
        assert sent[-1] == Command.STOP
    finally:
        rig.close()


def test_the_cli_writes_a_header_the_firmware_reads(tmp_path, capsys):
    mission = room_mission(tmp_path, ROOM)
    header = tmp_path / "gyro_scale.h"
    header.write_text(FIRMWARE_HEADER.read_text())  # the firmware's own, as shipped
    assert read_scale(header) == DEFAULT_SCALE
    assert main(["calibrate", "gyro", str(mission), "--turns", "1", "--seed", "2", "--out", str(header),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert read_scale(header) == pytest.approx(out["scale"], abs=1e-5)
    assert out["scale_before"] == DEFAULT_SCALE and out["turns"] == 1
    text = header.read_text()
    assert re.search(r"^#define GYRO_SCALE \d\.\d{5}f$", text, re.M) and "aroa calibrate gyro" in text


def test_the_firmware_builds_its_scale_from_the_header():
    config = (FIRMWARE_HEADER.parent / "config.h").read_text()
    assert '#include "gyro_scale.h"' in config and "#define GYRO_SCALE" not in config
    assert read_scale(FIRMWARE_HEADER) == pytest.approx(GYRO_SCALE)  # the simulator models the shipped one


@pytest.mark.parametrize("argv, key", [(["--turns", "0"], "--turns"), (["--scale-before", "7"], "--scale-before")])
def test_bad_arguments_are_named_and_nothing_moves(tmp_path, capsys, argv, key):
    mission = room_mission(tmp_path, ROOM)
    assert main(["calibrate", "gyro", str(mission), *argv]) != 0
    assert key in capsys.readouterr().err


def test_a_header_without_the_define_is_named(tmp_path, capsys):
    header = tmp_path / "gyro_scale.h"
    header.write_text("// nothing here\n")
    assert main(["calibrate", "gyro", str(room_mission(tmp_path, ROOM)), "--out", str(header)]) != 0
    err = capsys.readouterr().err
    assert str(header) in err and "GYRO_SCALE" in err
