"""ArduinoRover on a real pty: the battery voltage of the rover's telemetry reaches Telemetry."""

from __future__ import annotations

import dataclasses
import math

import pytest

from aroa_bt.core.clock import WallClock
from aroa_bt.drivers import protocol as p
from aroa_bt.drivers.arduino import ArduinoRover
from aroa_bt.testing.waiting import wait_until

from rover_peer import RoverPeer


class BatteryPeer(RoverPeer):
    """The scripted firmware, reporting ``battery_dv`` (tenths of a volt; 0: not read)."""

    battery_dv = 148

    def telemetry_msg(self) -> p.TelemetryMsg:
        return dataclasses.replace(super().telemetry_msg(), battery_dv=self.battery_dv)


@pytest.fixture
def peer(tmp_path):
    r = BatteryPeer(tmp_path)
    yield r
    r.close()


@pytest.fixture
def rover(peer):
    d = ArduinoRover(peer.path, 57600, WallClock(), reconnect_period=0.1)
    yield d
    d.close()


def voltage(rover) -> float | None:
    t = rover.telemetry()
    return None if t is None else t.battery_voltage


def test_the_voltage_is_in_volts(peer, rover):
    assert wait_until(lambda: rover.health().ok), rover.health()
    assert voltage(rover) == pytest.approx(14.8)
    peer.battery_dv = 131
    assert wait_until(lambda: voltage(rover) == pytest.approx(13.1))
    peer.battery_dv = 65535  # the field's whole range
    assert wait_until(lambda: voltage(rover) == pytest.approx(6553.5))


def test_an_unread_voltage_is_nan_and_the_link_stays_ok(peer, rover):
    assert wait_until(lambda: voltage(rover) == pytest.approx(14.8))
    peer.battery_dv = 0
    assert wait_until(lambda: voltage(rover) is not None and math.isnan(voltage(rover)))
    assert rover.health().ok  # judging the battery is the executive's, not the link's


def test_a_version_2_firmware_without_the_field_is_refused_by_name(peer):
    # A firmware of the previous protocol (no battery_dv): its HELLO_ACK says version 2, and the
    # driver names the version instead of taking the rover as ready. The peer is version 2 before
    # the driver opens the port: set after, a loaded machine could have let the first handshake
    # be answered as version 3 already.
    peer.hello_version = 2
    rover = ArduinoRover(peer.path, 57600, WallClock(), reconnect_period=0.1)
    try:
        assert wait_until(lambda: "version 2" in rover.health().reason, 5), rover.health()
        assert not rover.health().ok
    finally:
        rover.close()
