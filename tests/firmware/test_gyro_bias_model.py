"""The simulator's model of the firmware's gyro bias filter (drivers/sim/gyro_bias.py) is the
firmware's (firmware/aroa_rover/gyro_filter.h): the same readings give the same bias."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

from aroa_bt.drivers.sim import gyro_bias as model
from aroa_bt.drivers.sim import rover as sim_rover

from firmware_tools import BUILD, FIRMWARE, make, need

pytestmark = pytest.mark.firmware

DPS_PER_DIGIT = 0.00875


@pytest.fixture(scope="module")
def firmware_filter():
    need("g++", "g++")
    r = make("host-test")
    assert r.returncode == 0, r.stdout + r.stderr
    return BUILD / "host" / "bias_stdin"


def run_firmware(binary, readings: list[tuple[bool, int]]) -> list[tuple[int, float]]:
    text = "".join(f"{int(still)} {z}\n" for still, z in readings)
    out = subprocess.run([str(binary)], input=text, capture_output=True, text=True, timeout=30, check=True)
    return [(int(n), float(m)) for n, m in (line.split() for line in out.stdout.splitlines())]


def run_model(readings: list[tuple[bool, int]], period: float = model.FIRMWARE_PERIOD) -> list[tuple[int, float]]:
    b = model.GyroBias(period)
    out = []
    for still, z in readings:
        if still:
            b.add(z)
        else:
            b.moved()
        out.append((b.n, b.mean))
    return out


def rover_day(seed: int) -> list[tuple[bool, int]]:
    """The rover's gyro every 40 ms through rests and moves, in digits: an L3GD20 at rest reads
    its bias (12 digits, 0.1 deg/s, walking with the motors' warmth) plus noise of about 17
    digits (0.15 deg/s); turns read thousands. Rests of 0.1 s to 30 s, as a mission has them
    (a pause before each turn, waits at waypoints)."""
    rng = np.random.default_rng(seed)
    bias, out = 12.0, []
    for _ in range(40):
        for _ in range(int(rng.choice([3, 10, 50, 250, 750]))):  # a rest
            out.append((True, int(round(bias + rng.normal(0, 17)))))
        rate = rng.choice([0.0, 45.0, -45.0])  # then a straight run or a turn
        for _ in range(int(rng.integers(5, 200))):
            bias += rng.normal(0, 0.3)
            out.append((False, int(round(bias + rate / DPS_PER_DIGIT + rng.normal(0, 17)))))
    return out


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_model_and_firmware_learn_the_same_bias(firmware_filter, seed):
    readings = rover_day(seed)
    assert sum(s for s, _ in readings) > 5000 and sum(not s for s, _ in readings) > 1000
    fw, py = run_firmware(firmware_filter, readings), run_model(readings)
    assert len(fw) == len(py) == len(readings)
    assert [n for n, _ in fw] == [n for n, _ in py]
    # float32 on the rover against float64 here: within a thousandth of a digit (0.01 mdps)
    worst = max(abs(a - b) for (_, a), (_, b) in zip(fw, py))
    assert worst < 1e-3, worst
    # and the sequence moves the bias about: the comparison is not of constants
    means = [m for _, m in py]
    assert max(means) - min(means) > 5


def test_a_long_rest_learns_a_new_bias_a_short_one_a_little(firmware_filter):
    # 20 s at 10 digits, a turn, then at 30 digits: after 0.4 s still the bias has moved
    # 10 / 35 of the way, after 9 s 9/10 (the former fixed weight 1/250: 4 % and 59 %).
    before = [(True, 10)] * 500 + [(False, 5000)] * 50
    short = run_firmware(firmware_filter, before + [(True, 30)] * 10)[-1]
    long = run_firmware(firmware_filter, before + [(True, 30)] * 225)[-1]
    assert short[1] == pytest.approx(10 + 20 * 10 / 35, abs=1e-3)
    assert long[0] == 250 and long[1] == pytest.approx(30 - 20 * 25 / 250, abs=1e-3)
    assert run_model(before + [(True, 30)] * 225)[-1][1] == pytest.approx(long[1], abs=1e-3)


def test_the_model_has_the_firmwares_constants():
    config = (FIRMWARE / "aroa_rover" / "config.h").read_text()

    def define(name: str) -> int:
        return int(re.search(rf"^#define {name} (\d+)", config, re.M).group(1))

    assert define("GYRO_PERIOD_MS") / 1000 == model.FIRMWARE_PERIOD
    assert define("GYRO_BIAS_MIN_SAMPLES") == model.FIRMWARE_MIN_SAMPLES
    assert define("GYRO_BIAS_WINDOW") == model.FIRMWARE_WINDOW
    assert define("GYRO_BIAS_PRIOR") == model.FIRMWARE_PRIOR
    # The simulated rover samples its gyro every 10 ms: the same times in its own samples
    p = sim_rover.GYRO_PERIOD
    assert sim_rover.BIAS_MIN_SAMPLES * p == pytest.approx(model.FIRMWARE_MIN_SAMPLES * model.FIRMWARE_PERIOD)
    assert sim_rover.BIAS_WINDOW * p == pytest.approx(model.FIRMWARE_WINDOW * model.FIRMWARE_PERIOD)
    assert sim_rover.BIAS_PRIOR * p == pytest.approx(model.FIRMWARE_PRIOR * model.FIRMWARE_PERIOD)


def test_the_simulated_rover_learns_through_the_model():
    # A simulated rover that drove, then stood: its bias is what the model makes of the readings
    # it took at rest, the old bias counting as the prior (not the former fixed 1 s window).
    import math

    from aroa_bt.core.clock import ManualClock
    from aroa_bt.drivers.rover import Command, Pose
    from aroa_bt.drivers.sim.rover import SimRover

    clock = ManualClock()
    rover = SimRover(Pose(0.0, 0.0, 0.0), 0.0, np.random.default_rng(4), np.random.default_rng(5))
    clock.on_advance(lambda t0, t1: rover.advance(t1))
    assert rover.bias_samples == 200  # it stood 2 s before the run
    rover.send(Command.FORWARD)
    clock.advance(1.0)
    assert rover.bias_samples == sim_rover.BIAS_PRIOR  # moving lowered it to the prior
    rover.send(Command.STOP)
    clock.advance(1.0)  # the wheels come to rest, the rest begins
    seen: list[float] = []
    gyro = rover._gyro
    rover._gyro = lambda rate: seen.append(gyro(rate)) or seen[-1]  # the readings it takes
    before, n0 = rover.bias, rover.bias_samples
    clock.advance(3.0)
    assert rover.bias_samples == n0 + len(seen) and len(seen) == 300
    expected = model.GyroBias(sim_rover.GYRO_PERIOD)
    expected.n, expected.mean = n0, before
    for z in seen:
        expected.add(z)
    assert rover.bias == pytest.approx(expected.mean, abs=1e-12)
    assert math.isfinite(rover.bias)
