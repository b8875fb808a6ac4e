"""`aroa check` and the checks before `aroa run`: on the simulator, on the replay camera, and on the
real firmware in simavr with parts missing. Nothing moves during the checks."""

from __future__ import annotations

import dataclasses
import math
import json
from pathlib import Path

import numpy as np
import pytest

from aroa_bt.cli import main
from aroa_bt.app.mission import load_mission
from aroa_bt.app.preflight import FAIL, PASS, SKIP, WARN, failures, run_checks
from aroa_bt.app.rig import build_rig

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def by_name(checks):
    return {c.name: c for c in checks}


def sim_mission(tmp_path, world: str, params: str = "") -> Path:
    (tmp_path / "w.yaml").write_text(world)
    m = tmp_path / "m.yaml"
    m.write_text(f"name: check\nwaypoints: [[0, 2]]\nworld: w.yaml\n{params}")
    return m


def test_simulated_rover_passes_and_nothing_moves():
    mission = load_mission(MISSIONS / "box_avoidance.yaml")
    rig = build_rig(mission, fast=True)
    try:
        before = rig.sim.true_pose
        checks = by_name(run_checks(mission, rig))
        assert rig.sim.rover.commands == []  # nothing sent
        assert rig.sim.true_pose == before and rig.clock.now() >= mission.params.check_duration
    finally:
        rig.close()
    assert failures(list(checks.values())) == []
    assert checks["telemetry rate"].detail.startswith("20.0 Hz")
    assert checks["camera frames"].detail.startswith("30.0 Hz of 30 Hz")
    ir = checks["IR rangers"]
    assert ir.status == PASS and "down-right 0.1" in ir.detail  # the box world has IR rangers
    assert checks["disk space"].status == SKIP


def test_a_world_without_ir_rangers_skips_them(tmp_path):
    m = sim_mission(tmp_path, "sensors: {ir: false}\nobstacles: []\n")
    rig = build_rig(load_mission(m), fast=True)
    try:
        checks = by_name(run_checks(load_mission(m), rig))
    finally:
        rig.close()
    assert checks["IR rangers"].status == SKIP


def test_something_close_in_front_fails_the_ir_check(tmp_path):
    m = sim_mission(tmp_path, "sensors: {ir: true}\nobstacles:\n  - {type: box, center: [0, 0.35], size: [0.6, 0.1], height: 0.5}\n")
    assert main(["check", str(m)]) == 1
    rig = build_rig(load_mission(m), fast=True)
    try:
        checks = by_name(run_checks(load_mission(m), rig))
    finally:
        rig.close()
    ir = checks["IR rangers"]
    assert ir.status == FAIL and "front-right sees something at 0.1" in ir.detail and "clear the way" in ir.fix
    assert rig.sim.rover.commands == []


def test_glitching_encoders_fail(tmp_path):
    m = sim_mission(tmp_path, "obstacles: []\nfaults: {encoder_glitch: {rate: 0.3}}\n")
    mission = load_mission(m)
    rig = build_rig(mission, fast=True)
    try:
        checks = by_name(run_checks(mission, rig))
    finally:
        rig.close()
    enc = checks["encoders"]
    assert enc.status == FAIL and "glitch" in enc.detail and "encoder cables" in enc.fix


def test_a_blind_camera_fails(tmp_path):
    m = sim_mission(tmp_path, "obstacles: []\nfaults: {camera_blind: {}}\n")
    mission = load_mission(m)
    rig = build_rig(mission, fast=True)
    try:
        checks = by_name(run_checks(mission, rig))
    finally:
        rig.close()
    assert checks["camera view"].status == FAIL


def test_telemetry_that_drops_out_fails_the_rate(tmp_path):
    m = sim_mission(tmp_path, "obstacles: []\nfaults: {telemetry_dropout: {start: 0.5, duration: 0.6}}\n")
    mission = load_mission(m)
    rig = build_rig(mission, fast=True)
    try:
        rate = by_name(run_checks(mission, rig))["telemetry rate"]
    finally:
        rig.close()
    assert rate.status == FAIL and "need >= 20 Hz" in rate.detail and float(rate.detail.split()[0]) < 15


def test_a_camera_dropping_frames_fails(tmp_path):
    m = sim_mission(tmp_path, "obstacles: []\nfaults: {camera_drop: {rate: 0.5}}\n")
    mission = load_mission(m)
    rig = build_rig(mission, fast=True)
    try:
        frames = by_name(run_checks(mission, rig))["camera frames"]
    finally:
        rig.close()
    rate = float(frames.detail.split()[0])
    assert frames.status == FAIL and 10 < rate < 20 and "dropped" in frames.detail and "USB" in frames.fix


def test_a_heading_or_a_bias_that_moves_at_rest_fails(tmp_path):
    from aroa_bt.core.clock import ManualClock
    from aroa_bt.drivers.rover import LinkHealth, Pose
    from aroa_bt.app.rig import Rig
    from aroa_bt.testing import MockRover, ScriptedObstacles

    mission = load_mission(sim_mission(tmp_path, "obstacles: []\n"))

    def judged(heading_rate: float, bias_rate: float):
        clock = ManualClock()
        rover = MockRover(clock)

        def report(t0: float, t1: float) -> None:  # 25 Hz telemetry from a rover standing still
            if int(t1 * 25) != int(t0 * 25):
                rover.link = LinkHealth(True, "", {"gyro_bias_dps": 0.03 + bias_rate * t1})
                rover.report(Pose(0.0, 0.0, heading_rate * t1), ir_ranges=(float("nan"),) * 2 + (0.12, 0.12))

        clock.on_advance(report)
        rover.link = LinkHealth(True, "", {"gyro_bias_dps": 0.03})
        rover.report()
        checks = by_name(run_checks(mission, Rig(clock, rover, ScriptedObstacles(clock))))
        assert rover.sent == []
        return checks["gyro bias"]

    still = judged(0.0, 0.0)
    assert still.status == PASS and still.detail.startswith("bias +0.030 deg/s, changed +0.000, heading moved 0.00")
    turning = judged(1.0, 0.0)  # 1 deg/s: 2 deg in the 2 s of the checks
    assert turning.status == FAIL and "the heading moved 2.0" in turning.detail and "keep the rover still" in turning.fix
    walking = judged(0.0, 0.1)
    assert walking.status == FAIL and "the bias changed by 0.2" in walking.detail


def test_a_rover_just_reset_is_judged_from_its_first_pose_on(tmp_path):
    """Opening the port resets an Arduino: its first report comes before its first encoder and
    ranger reads, with their flags and no pose. That is not a fault; encoders that never read are."""
    from aroa_bt.core.clock import ManualClock
    from aroa_bt.drivers.rover import LinkHealth, Pose
    from aroa_bt.app.rig import Rig
    from aroa_bt.testing import MockRover, ScriptedObstacles

    mission = load_mission(sim_mission(tmp_path, "obstacles: []\n"))
    booting = dict(pose_valid=False, faults=frozenset({"encoder1_invalid", "encoder2_invalid", "pose_invalid", "cliff"}))

    def judged(reads_from: float):
        clock = ManualClock()
        rover = MockRover(clock)

        def report(t0: float, t1: float) -> None:  # 25 Hz; the encoders read from ``reads_from`` s on
            if int(t1 * 25) != int(t0 * 25):
                fields = {} if t1 >= reads_from else booting
                rover.report(Pose(0.0, 0.0, 0.0), ir_ranges=(float("nan"),) * 2 + (0.12, 0.12), **fields)

        clock.on_advance(report)
        rover.link = LinkHealth(True, "", {"gyro_bias_dps": 0.03})
        rover.report(**booting)
        return by_name(run_checks(mission, Rig(clock, rover, ScriptedObstacles(clock))))

    reset = judged(0.1)
    assert reset["fault flags"].status == PASS and reset["encoders"].status == PASS, reset
    broken = judged(math.inf)
    assert broken["fault flags"].status == FAIL and "encoder1_invalid" in broken["fault flags"].detail
    assert broken["encoders"].status == FAIL and "invalid in every report" in broken["encoders"].detail


def test_disk_space_for_the_recording(tmp_path):
    m = sim_mission(tmp_path, "obstacles: []\n")
    mission = load_mission(m)
    rig = build_rig(mission, fast=True)
    try:
        ok = by_name(run_checks(mission, rig, tmp_path / "run.mcap"))["disk space"]
    finally:
        rig.close()
    assert ok.status == PASS and "MB free in" in ok.detail
    m = sim_mission(tmp_path, "obstacles: []\n", "params: {check_free_disk: 10000000}\n")
    assert main(["check", str(m), "--record", str(tmp_path / "run.mcap")]) == 1
    assert main(["check", str(m), "--record", str(tmp_path / "no" / "run.mcap")]) == 2  # a missing folder


# --------------------------------------------------------------------------- the replay camera


def replay_mission(tmp_path, port: str, depth: float = 2.0, extra: str = "", waypoint: str = "[0, 1]",
                   params: str = "") -> Path:
    frames = tmp_path / "frames"
    frames.mkdir(exist_ok=True)
    for i in range(3):
        np.save(frames / f"{i:04d}.npy", np.full((424, 512), depth, np.float32))
    m = tmp_path / "m.yaml"
    m.write_text(f"name: rover\nwaypoints: [{waypoint}]\nrover: {{driver: arduino, port: '{port}'}}\n"
                 f"camera: {{driver: replay, source: frames, loop: true{extra}}}\n{params}")
    return m


# The checks' shortest watch: these two are about what the checks say, not how long they watch.
QUICK_CHECKS = "params: {connect_timeout: 0.5, check_link_timeout: 1.0, check_duration: 1.0}\n"


def test_a_port_that_is_not_there_fails_naming_it(tmp_path, capsys):
    m = replay_mission(tmp_path, "/dev/aroa-none", params=QUICK_CHECKS)
    assert main(["check", str(m)]) == 1
    assert "/dev/aroa-none" in capsys.readouterr().err


def test_a_silent_rover_fails_the_handshake(tmp_path):
    m = replay_mission(tmp_path, "loop://", params=QUICK_CHECKS)
    mission = load_mission(m)
    rig = build_rig(mission)
    try:
        checks = by_name(run_checks(mission, rig))
    finally:
        rig.close()
    assert checks["serial port"].status == PASS
    assert checks["handshake"].status == FAIL and "baud rate" in checks["handshake"].fix
    # The replay camera itself passes: frames at its rate, the view valid; no calibration files: warned
    assert checks["camera frames"].status == PASS and checks["camera frames"].detail.startswith("30.0 Hz")
    assert checks["camera view"].status == PASS
    assert checks["camera calibration"].status == WARN and checks["depth correction"].status == WARN


# --------------------------------------------------------------------------- the firmware in simavr

firmware = pytest.mark.firmware


@pytest.fixture(scope="module")
def built():
    from firmware_tools import build_sim

    build_sim()


def simavr(*flags, battery_dv: int = 160):
    """The firmware in simavr, its RoboClaw on a charged 4S pack (the harness's own is 12.4 V)."""
    from firmware_tools import Simulation

    sim = Simulation(*flags)
    sim.command(f"battery {battery_dv}")
    return sim


def checks_on(sim, tmp_path, **kw):
    m = replay_mission(tmp_path, sim.port, **kw)
    mission = load_mission(m)
    rig = build_rig(mission)
    try:
        return by_name(run_checks(mission, rig))
    finally:
        rig.close()


@firmware
def test_the_firmware_in_simavr_passes_and_nothing_moves(built, tmp_path):
    from aroa_bt.perception.camera_model import KINECT2_IR, save_camera_model
    from aroa_bt.perception.depth_correction import DepthCorrection

    save_camera_model(dataclasses.replace(KINECT2_IR, fx=360.0), tmp_path / "ir.yaml")
    DepthCorrection(-0.02, 0.01, 0.0, 0.0).save(tmp_path / "depth.yaml")
    sim = simavr()
    try:
        checks = checks_on(sim, tmp_path, extra=", calibration: ir.yaml, depth_correction: depth.yaml")
    finally:
        sim.close()
    assert failures(list(checks.values())) == [], [c for c in checks.values() if c.failed]
    assert checks["firmware version"].detail == "protocol version 3"
    assert checks["battery"].status == PASS and checks["battery"].detail.startswith("16.00 V")
    rate = float(checks["telemetry rate"].detail.split()[0])
    assert 23 <= rate <= 27 and "rover's clock" in checks["telemetry rate"].detail
    assert "bias +0.026 deg/s" in checks["gyro bias"].detail  # the harness's gyro at rest
    assert "down-right 0.12 m" in checks["IR rangers"].detail
    assert all(s == (0, 0) for s in sim.speeds)  # the RoboClaw was never told to move
    assert checks["camera calibration"].status == PASS and "fx 360.0" in checks["camera calibration"].detail
    assert checks["depth correction"].status == PASS and checks["depth correction"].detail == "depth.yaml loaded"


@firmware
def test_a_flat_battery_fails_the_checks(built, tmp_path):
    sim = simavr(battery_dv=138)
    try:
        checks = checks_on(sim, tmp_path)
    finally:
        sim.close()
    assert checks["battery"].status == FAIL and checks["battery"].detail.startswith("13.80 V (low 14 V")
    assert "charge the battery" in checks["battery"].fix


@firmware
def test_no_gyro_fails_the_gyro_and_the_flags(built, tmp_path):
    sim = simavr("--no-gyro")
    try:
        checks = checks_on(sim, tmp_path)
    finally:
        sim.close()
    assert checks["gyro bias"].status == FAIL and checks["gyro bias"].detail == "gyro missing"
    assert checks["fault flags"].status == FAIL and "gyro_missing" in checks["fault flags"].detail
    # (The encoders are not judged here: on a loaded machine the emulated AVR, waiting out the
    # missing gyro's I2C timeouts, may miss an encoder read.)
    assert checks["handshake"].status == PASS
    assert all(s == (0, 0) for s in sim.speeds)


@firmware
def test_no_roboclaw_fails_the_encoders_and_the_flags(built, tmp_path):
    sim = simavr("--no-roboclaw")
    try:
        checks = checks_on(sim, tmp_path)
    finally:
        sim.close()
    assert checks["encoders"].status == FAIL and "pose is invalid" in checks["encoders"].detail
    assert "roboclaw_no_ack" in checks["fault flags"].detail and "RoboClaw" in checks["fault flags"].fix
    assert checks["gyro bias"].status == PASS


@firmware
def test_run_refuses_to_start_on_a_failed_check(built, tmp_path, capsys):
    sim = simavr("--no-gyro")
    try:
        m = replay_mission(tmp_path, sim.port)
        out = tmp_path / "r.json"
        assert main(["run", str(m), "--view", "log", "--result", str(out)]) == 1
        err = capsys.readouterr().err
        # (On a loaded machine the simulated AVR may miss an encoder read too: that check may fail as well.)
        assert "pre-mission check failed:" in err and "gyro_missing" in err and "gyro bias (gyro missing)" in err
        assert not out.exists() and all(s == (0, 0) for s in sim.speeds)
    finally:
        sim.close()


@firmware
def test_run_starts_once_the_checks_pass(built, tmp_path, capsys):
    sim = simavr()
    try:
        # A waypoint within reach of where it stands: arrived as soon as the mission starts.
        m = replay_mission(tmp_path, sim.port, waypoint="[0, 0.05]")
        assert main(["run", str(m), "--view", "log"]) == 0
        out = capsys.readouterr()
        assert "pre-mission check failed" not in out.err and "ARRIVED" in out.out
    finally:
        sim.close()


@firmware
def test_skip_checks_starts_without_them(built, tmp_path, capsys):
    sim = simavr("--no-roboclaw")
    try:
        m = replay_mission(tmp_path, sim.port, params="params: {time_limit: 1.5}\n")
        assert main(["check", str(m)]) == 1
        assert "roboclaw_no_ack" in capsys.readouterr().out
        out = tmp_path / "r.json"
        assert main(["run", str(m), "--view", "log", "--skip-checks", "--result", str(out)]) == 1
        assert "pre-mission check failed" not in capsys.readouterr().err
        # It started: the guard held STOP on the rover's faults until the time limit
        assert json.loads(out.read_text())["reason"] == "time limit: not arrived after 1.5 s"
    finally:
        sim.close()
