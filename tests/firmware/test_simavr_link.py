"""The built firmware in a simulated ATmega328P, driven by the real driver through its UART pty.

The harness plays the RoboClaw (SoftwareSerial pins), the L3GD20 (TWI) and the IR rangers (ADC);
see firmware/simavr/aroa_sim.c. Rates are checked on the rover's own uptime stamps, so a slow
machine changes nothing.
"""

from __future__ import annotations

import math
import time

import pytest

from aroa_bt.drivers import protocol as p
from aroa_bt.drivers.arduino import ArduinoRover
from aroa_bt.drivers.rover import Command
from aroa_bt.testing.waiting import wait_until

from firmware_tools import WDT_ELF, Simulation, build_avr_wdt, build_sim, inject

pytestmark = pytest.mark.firmware


def ready(rover) -> bool:
    """Handshaken, encoders read and every ranger read once (unknown counts as blocked at boot)."""
    t = rover.telemetry()
    return rover.health().ok and t is not None and t.pose_valid and not t.faults


@pytest.fixture(scope="module")
def built():
    build_sim()


def start(*flags, **driver_args):
    sim = Simulation(*flags)
    rover = ArduinoRover(sim.port, 57600, **driver_args)
    return sim, rover


@pytest.fixture
def rig(built):
    sim, rover = start()
    yield sim, rover
    rover.close()
    sim.close()


def test_handshake_telemetry_rate_and_ack(rig):
    sim, rover = rig
    assert wait_until(lambda: ready(rover), 5), (rover.health(), rover.telemetry())
    ack = rover.hello_ack
    assert ack.version == p.VERSION and ack.telemetry_period_ms == 40 and ack.watchdog_ms == 500
    t = rover.telemetry()
    assert t.state == Command.STOP and t.pose_valid and t.faults == frozenset()
    assert t.ir_ranges[2] == pytest.approx(0.12, abs=0.01)  # the floor under the down rangers
    # Rate on the rover's clock: frames per second of its uptime
    c0 = rover.health().counters
    assert wait_until(lambda: rover.health().counters["rover_uptime_ms"] - c0["rover_uptime_ms"] >= 2000, 10)
    c1 = rover.health().counters
    rate = (c1["telemetry_frames"] - c0["telemetry_frames"]) / ((c1["rover_uptime_ms"] - c0["rover_uptime_ms"]) / 1000)
    assert 23 <= rate <= 27, rate
    assert c1["drops"] == 0 and c1["crc_errors"] == 0
    # A command is acknowledged, taken, delivered to the RoboClaw, and the pose moves
    seq = rover.send(Command.FORWARD)
    assert wait_until(lambda: rover.result(seq) == p.TAKEN, 2)
    assert wait_until(lambda: rover.telemetry().command_seq == seq and rover.telemetry().state == Command.FORWARD, 2)
    assert wait_until(lambda: (2770, 2770) in sim.speeds, 2)  # 0.1 m/s
    assert sim.serial_timeouts == [5]  # the RoboClaw stops by itself 0.5 s after the last packet
    assert wait_until(lambda: rover.telemetry().pose.y > 0.02, 3)
    assert rover.health().ok and 0 < rover.health().counters["rtt_last_s"] < 0.5
    rover.send(Command.STOP)
    assert wait_until(lambda: rover.telemetry().state == Command.STOP and sim.speeds[-1] == (0, 0), 2)


def test_turn_to_heading_with_the_gyro(rig):
    sim, rover = rig
    assert wait_until(lambda: ready(rover), 5)
    # The bias is learnt at rest from boot on (the harness's gyro reads 3 digits = 26 mdps still)
    assert wait_until(lambda: rover.health().counters["gyro_bias_dps"] == pytest.approx(0.026, abs=0.001), 3)
    # 1 s of still readings from 0.3 s after boot: then no turn needs a calibration pause
    assert wait_until(lambda: rover.health().counters["rover_uptime_ms"] > 1500, 5)
    up0 = rover.health().counters["rover_uptime_ms"]
    seq = rover.send(Command.TURN_RIGHT, 30.0)
    seen = set()

    def done():
        t = rover.telemetry()
        seen.update(t.faults)
        return t.command_seq == seq and t.state == Command.STOP

    # No calibration pause: about 0.7 s at 45 deg/s; done when it reports STOP again
    assert wait_until(done, 6)
    assert "calibrating" not in seen
    assert rover.health().counters["rover_uptime_ms"] - up0 < 1200
    assert rover.telemetry().pose.heading == pytest.approx(30.0, abs=1.5)
    assert (-2500, 2500) in sim.speeds
    assert wait_until(lambda: sim.speeds[-1] == (0, 0), 1)  # the RoboClaw hears it a moment later
    # The rotation until the motors stopped counts; then, standing still, the heading holds
    time.sleep(0.4)
    h = rover.telemetry().pose.heading
    assert h == pytest.approx(30.0, abs=2.5)
    time.sleep(0.5)
    assert rover.telemetry().pose.heading == pytest.approx(h, abs=0.2)


def test_backward_and_forward_speeds(rig):
    sim, rover = rig
    assert wait_until(lambda: ready(rover), 5)
    seq = rover.send(Command.BACKWARD)
    assert wait_until(lambda: rover.result(seq) == p.TAKEN and rover.telemetry().state == Command.BACKWARD, 2)
    assert wait_until(lambda: (-1385, -1385) in sim.speeds, 2)  # 0.05 m/s
    assert wait_until(lambda: rover.telemetry().pose.y < -0.01, 3)
    seq = rover.send(Command.FORWARD, 0.25)
    assert wait_until(lambda: (6925, 6925) in sim.speeds, 2)
    seq = rover.send(Command.FORWARD, 0.5)  # beyond MAX_LINEAR_SPEED
    assert wait_until(lambda: rover.result(seq) == p.BAD_PARAMETER, 2)
    rover.send(Command.STOP)
    assert wait_until(lambda: sim.speeds[-1] == (0, 0), 2)


def test_roboclaw_stops_the_motors_when_the_avr_hangs_mid_forward(rig):
    sim, rover = rig
    assert wait_until(lambda: ready(rover), 5)
    rover.send(Command.FORWARD)
    assert wait_until(lambda: sim.speeds and sim.speeds[-1] == (2770, 2770), 2)
    sim.command("hang")
    assert wait_until(lambda: "TIMEOUT_STOP" in sim.seen, 5)
    # The RoboClaw's 0.5 s serial timeout (its last packet came at most 200 ms before the hang),
    # in simulated time
    assert 300 <= sim.sim_ms["TIMEOUT_STOP"] - sim.sim_ms["HANG"] <= 510
    assert sim.speeds[-1] == (0, 0)
    assert wait_until(lambda: "no telemetry" in rover.health().reason, 2)


def test_avr_watchdog_restarts_a_hung_firmware(built):
    build_avr_wdt()
    sim = Simulation(elf=WDT_ELF)
    rover = ArduinoRover(sim.port, 57600)
    try:
        assert wait_until(lambda: ready(rover), 5)
        assert not rover.hello_ack.reset_cause & 0x08
        rover.send(Command.FORWARD)
        assert wait_until(lambda: sim.speeds and sim.speeds[-1] == (2770, 2770), 2)
        sim.command("hang")
        assert wait_until(lambda: "HANG" in sim.seen, 2)
        # 250 ms of watchdog and a boot that stops the motors at once: before the RoboClaw's
        # 0.5 s timeout would have (it never fires)
        assert wait_until(lambda: sim.speeds[-1] == (0, 0), 3)
        assert "TIMEOUT_STOP" not in sim.seen
        assert wait_until(lambda: rover.health().counters["handshakes"] == 2 and rover.health().ok, 5), rover.health()
        assert rover.hello_ack.reset_cause & 0x08  # MCUSR's WDRF: a watchdog reset
        assert rover.health().counters["firmware_resets"] == 1
        assert rover.telemetry().state == Command.STOP
    finally:
        rover.close()
        sim.close()


def test_watchdog_stops_when_host_goes_silent(built):
    sim, rover = start(heartbeat_period=3600.0)  # one heartbeat after the handshake, then silence
    try:
        assert wait_until(lambda: ready(rover), 5)
        rover.send(Command.FORWARD)
        assert wait_until(lambda: rover.telemetry().state == Command.FORWARD, 2)
        assert wait_until(lambda: "watchdog_stop" in rover.telemetry().faults, 3)
        t = rover.telemetry()
        assert t.state == Command.STOP and "host_silent" in t.faults
        assert wait_until(lambda: sim.speeds[-1] == (0, 0), 1)
        h = rover.health()
        assert not h.ok and "watchdog_stop" in h.reason
        # A command clears it
        rover.send(Command.STOP)
        assert wait_until(lambda: rover.health().ok, 2), rover.health()
    finally:
        rover.close()
        sim.close()


def test_garbage_and_corrupted_frames_are_rejected(rig):
    sim, rover = rig
    assert wait_until(lambda: ready(rover), 5)
    inject(sim.port, b"\x00\x42 line noise \xff\xfe\x17" * 4 + b"\x00")
    wire = bytearray(p.encode(p.CommandMsg(1, int(Command.FORWARD), 0.0), 40000))
    wire[4] ^= 0x20  # a FORWARD that got corrupted on the way
    inject(sim.port, bytes(wire))
    assert wait_until(lambda: rover.health().counters["rover_rx_bad"] >= 2, 2), rover.health().counters
    assert rover.telemetry().state == Command.STOP  # the corrupted command moved nothing
    assert wait_until(lambda: rover.health().ok, 2)
    seq = rover.send(Command.FORWARD)  # and the link works on
    assert wait_until(lambda: rover.result(seq) == p.TAKEN and rover.telemetry().state == Command.FORWARD, 2)
    rover.send(Command.STOP)


def test_firmware_reset_mid_run_is_noticed(rig):
    sim, rover = rig
    assert wait_until(lambda: ready(rover), 5)
    rover.send(Command.FORWARD)
    assert wait_until(lambda: rover.telemetry().state == Command.FORWARD, 2)
    boot = rover.hello_ack.boot_id
    sim.command("reset")
    assert wait_until(lambda: rover.health().counters["firmware_resets"] == 1, 5), rover.health()
    assert wait_until(lambda: rover.health().ok and rover.health().counters["handshakes"] == 2, 5)
    t = rover.telemetry()
    assert t.state == Command.STOP and t.command_seq == 0 and t.pose.y == 0.0
    assert rover.hello_ack.boot_id == (boot + 1) & 0xFFFF  # the EEPROM boot counter


def test_missing_roboclaw_and_gyro_are_faults_not_hangs(built):
    sim, rover = start("--no-roboclaw", "--no-gyro")
    try:
        assert wait_until(lambda: rover.telemetry() is not None and
                          {"gyro_missing", "roboclaw_no_ack"} <= rover.telemetry().faults, 5)
        h = rover.health()
        assert not h.ok and h.reason == "rover reports gyro_missing, roboclaw_no_ack"
        t = rover.telemetry()
        assert not t.pose_valid and "pose_invalid" in t.faults
        seq = rover.send(Command.TURN_RIGHT, 45.0)
        assert wait_until(lambda: rover.result(seq) == p.REFUSED_FAULT, 2)
        seq = rover.send(Command.FORWARD)  # taken: the motor state is reported, the watchdog observable
        assert wait_until(lambda: rover.result(seq) == p.TAKEN and rover.telemetry().state == Command.FORWARD, 2)
        c0 = rover.health().counters
        assert wait_until(lambda: rover.health().counters["rover_uptime_ms"] - c0["rover_uptime_ms"] >= 1000, 5)
        c1 = rover.health().counters
        assert c1["telemetry_frames"] - c0["telemetry_frames"] >= 23  # the loop never blocks
        t = rover.telemetry()  # still known missing, never taken for working
        assert {"gyro_missing", "roboclaw_no_ack", "pose_invalid"} <= t.faults and not rover.health().ok
        assert math.isnan(t.battery_voltage)  # no RoboClaw, no voltage: unknown, never 0 V
    finally:
        rover.close()
        sim.close()


def test_ir_obstacle_stops_forward(rig):
    sim, rover = rig
    assert wait_until(lambda: ready(rover), 5)
    rover.send(Command.FORWARD)
    assert wait_until(lambda: rover.telemetry().state == Command.FORWARD, 2)
    sim.command("ir 0 2200")  # something 11 cm ahead of the front-right ranger
    assert wait_until(lambda: "front_obstacle" in rover.telemetry().faults, 2)
    assert rover.telemetry().state == Command.STOP
    assert wait_until(lambda: sim.speeds[-1] == (0, 0), 1)
    assert rover.telemetry().ir_ranges[0] == pytest.approx(0.11, abs=0.01)
    seq = rover.send(Command.FORWARD)
    assert wait_until(lambda: rover.result(seq) == p.REFUSED_FAULT, 2)



def test_battery_voltage_reaches_the_executive(rig):
    sim, rover = rig
    assert wait_until(lambda: ready(rover), 5)
    # The harness's RoboClaw reads 12.4 V; the firmware asks it twice a second (command 24)
    assert wait_until(lambda: rover.telemetry().battery_voltage == pytest.approx(12.4), 10), rover.telemetry()
    for dv in (118, 161):
        up0 = rover.health().counters["rover_uptime_ms"]
        sim.command(f"battery {dv}")
        assert wait_until(lambda: rover.telemetry().battery_voltage == pytest.approx(dv / 10), 10)
        # on the rover's clock within a second: read at 1 Hz or more (2 Hz, and the host's lag)
        assert rover.health().counters["rover_uptime_ms"] - up0 <= 1000
    # The RoboClaw stops answering command 24: unknown (NaN), not the last reading; the rest of
    # the link is unharmed (its other replies reset the miss count)
    sim.command("battery -1")
    assert wait_until(lambda: math.isnan(rover.telemetry().battery_voltage), 10)
    assert rover.health().ok and "roboclaw_no_ack" not in rover.telemetry().faults
    sim.command("battery 150")
    assert wait_until(lambda: rover.telemetry().battery_voltage == pytest.approx(15.0), 10)
    # Read while driving too
    rover.send(Command.FORWARD)
    assert wait_until(lambda: rover.telemetry().state == Command.FORWARD, 10)
    sim.command("battery 149")
    assert wait_until(lambda: rover.telemetry().battery_voltage == pytest.approx(14.9), 10)
    assert wait_until(lambda: rover.telemetry().pose.y > 0.02, 10)
    rover.send(Command.STOP)
    assert wait_until(lambda: sim.speeds[-1] == (0, 0), 10)


def test_gyro_bias_is_learnt_again_after_a_move(rig):
    # The bias moves (3 -> 23 digits: 26 -> 201 mdps) while the rover drives. In the rest after
    # it, the old bias counts as 1 s of readings and each still reading as one more: after about
    # 2 s still the bias has come most of the way (a fixed 1/250 weight had moved it a fifth).
    sim, rover = rig
    assert wait_until(lambda: ready(rover), 5)
    # 2 s of still readings at boot (from 0.3 s on): the bias is known, n is past the prior
    assert wait_until(lambda: rover.health().counters["rover_uptime_ms"] > 2300, 15)
    assert rover.health().counters["gyro_bias_dps"] == pytest.approx(0.026, abs=0.001)
    rover.send(Command.FORWARD)
    assert wait_until(lambda: rover.telemetry().state == Command.FORWARD, 10)
    sim.command("gyro_bias 23")
    time.sleep(0.5)
    assert rover.health().counters["gyro_bias_dps"] == pytest.approx(0.026, abs=0.001)  # not learnt moving
    rover.send(Command.STOP)
    assert wait_until(lambda: rover.telemetry().state == Command.STOP and sim.speeds[-1] == (0, 0), 10)
    up0 = rover.health().counters["rover_uptime_ms"]
    assert wait_until(lambda: rover.health().counters["rover_uptime_ms"] - up0 >= 2300, 10)
    still_ms = rover.health().counters["rover_uptime_ms"] - up0 - 300  # GYRO_SETTLE_MS
    k = still_ms / 40
    expected = (3 + 20 * k / (25 + k)) * 8.75 / 1000
    bias = rover.health().counters["gyro_bias_dps"]
    assert bias == pytest.approx(expected, abs=0.012), (bias, expected, k)
    assert bias > 0.12  # the fixed weight: 0.026 + 0.175 * (1 - (1 - 1/250) ** 50) = 0.058
    # Standing, the heading holds with the bias learnt
    h = rover.telemetry().pose.heading
    time.sleep(0.5)
    assert rover.telemetry().pose.heading == pytest.approx(h, abs=0.2)
