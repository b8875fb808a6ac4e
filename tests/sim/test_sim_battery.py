"""The simulated main battery: read by the simulated firmware at 2 Hz, it drains as the world says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aroa_bt.core.errors import InputError
from aroa_bt.drivers.rover import Command
from aroa_bt.drivers.sim import settings
from aroa_bt.drivers.sim.battery import READ_PERIOD, SimBattery
from aroa_bt.drivers.sim.settings import BatterySettings
from aroa_bt.drivers.sim.world import World

from simkit import make_sim


def voltages(sim, clock, seconds: float, dt: float = 0.05) -> list[tuple[float, float]]:
    out = []
    for _ in range(int(round(seconds / dt))):
        clock.advance(dt)
        t = sim.rover.telemetry()
        out.append((t.stamp, t.battery_voltage))
    return out


def test_the_default_pack_is_the_rovers_charged_4s_lipo():
    sim, clock = make_sim(seed=1)
    v = sim.rover.telemetry().battery_voltage
    assert v == pytest.approx(settings.BATTERY_START, abs=0.25)  # one reading, 0.05 V noise
    assert 16.0 <= settings.BATTERY_START <= 16.8 and settings.BATTERY_DRAIN > 0
    # 16.8 V to 14.0 V over the pack's 2 h 12 min of running
    assert 2.8 / settings.BATTERY_DRAIN == pytest.approx(132, rel=0.1)


def test_the_battery_drains_while_the_rover_drives():
    sim, clock = make_sim(seed=2, battery={"start": 15.0, "drain": 6.0, "noise": 0.0})
    assert sim.rover.telemetry().battery_voltage == pytest.approx(15.0)
    sim.rover.send(Command.FORWARD)
    got = voltages(sim, clock, 10.0)
    # 6 V a minute: 0.1 V a second, read every 0.5 s in 0.1 V steps
    assert got[-1][1] == pytest.approx(14.0, abs=0.051)
    values = [v for _, v in got]
    assert all(b <= a for a, b in zip(values, values[1:]))  # never rises without noise
    assert all(round(v * 10) == pytest.approx(v * 10, abs=1e-9) for v in values)  # the RoboClaw's steps
    # it holds between reads: at most one new value each READ_PERIOD
    changes = sum(1 for a, b in zip(values, values[1:]) if a != b)
    assert 8 <= changes <= 10.0 / READ_PERIOD
    assert sim.true_pose.y > 0.5  # and the rover drove meanwhile


def test_a_noisy_reading_scatters_round_the_drain():
    sim, clock = make_sim(seed=3, battery={"start": 12.0, "drain": 0.5, "noise": 0.2})
    got = voltages(sim, clock, 60.0, dt=0.5)
    t0 = got[0][0] - 0.5
    errors = np.array([v - (12.0 - 0.5 * (t - t0) / 60.0) for t, v in got])
    assert abs(errors.mean()) < 0.06 and 0.12 < errors.std() < 0.3
    assert got[-1][1] < got[0][1]


def test_the_same_seed_gives_the_same_readings_and_the_battery_changes_no_other_draw():
    a, ca = make_sim(seed=4, battery={"noise": 0.1})
    b, cb = make_sim(seed=4, battery={"noise": 0.1})
    c, cc = make_sim(seed=4, battery={"noise": 0.0})
    for sim in (a, b, c):
        sim.rover.send(Command.FORWARD)
    va, vb, vc = voltages(a, ca, 5.0), voltages(b, cb, 5.0), voltages(c, cc, 5.0)
    assert va == vb and va != vc
    assert a.true_pose == c.true_pose  # its own generator: the rover's flaws are drawn as before


def test_an_empty_battery_reads_zero_never_negative():
    battery = SimBattery(BatterySettings(start=1.0, drain=60.0, noise=0.5), np.random.default_rng(0))
    assert battery.true_voltage(120.0) == 0.0
    assert all(battery.read(120.0) >= 0.0 for _ in range(100))


@pytest.mark.parametrize("value, key, says", [
    ({"start": -1}, "battery.start", ">= 0"),
    ({"start": 40}, "battery.start", "<= 34"),
    ({"start": math.nan}, "battery.start", "number"),
    ({"drain": -0.1}, "battery.drain", ">= 0"),
    ({"drain": "fast"}, "battery.drain", "number"),
    ({"noise": 9}, "battery.noise", "<= 5"),
    ({"voltage": 12}, "battery.voltage", "voltage"),
    ([12.4], "battery", "mapping"),
])
def test_bad_battery_settings_name_the_file_and_the_key(value, key, says):
    with pytest.raises(InputError) as e:
        World.from_mapping({"battery": value}, "w.yaml")
    assert e.value.file == "w.yaml" and e.value.key == key and says in str(e.value)
