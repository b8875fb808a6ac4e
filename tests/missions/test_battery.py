"""The battery failsafe: the filter and its hold at the thresholds, tick by tick; the node; the
parameters' bad values; the pre-mission check; a battery that runs down mid-mission."""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest

from aroa_bt.app.mission import load_mission
from aroa_bt.app.preflight import FAIL, PASS, WARN, run_checks
from aroa_bt.app.rig import build_rig
from aroa_bt.behaviours import sensing
from aroa_bt.behaviours.battery import JudgeBattery
from aroa_bt.core.battery import CRITICAL, LOW, OK, UNKNOWN, BatteryFilter
from aroa_bt.core.errors import InputError
from aroa_bt.core.params import Params
from aroa_bt.drivers.rover import Command
from aroa_bt.testing import blackboard_get
from aroa_bt.testing.kit import node, run

S = py_trees.common.Status


def feed(f: BatteryFilter, volts, t0: float = 0.0, dt: float = 0.05) -> list[str]:
    """The levels after each reading, ``dt`` apart from ``t0``."""
    return [f.update(v, t0 + i * dt).level for i, v in enumerate(volts)]


def test_unknown_until_the_first_reading_and_nan_changes_nothing():
    f = BatteryFilter(14.0, 13.2, 5.0, 5.0)
    assert feed(f, [math.nan] * 10) == [UNKNOWN] * 10
    assert f.update(15.0, 1.0).level == OK and f.state.volts == 15.0
    assert f.update(math.nan, 1.05).volts == 15.0 and math.isnan(f.state.reading)


def test_low_only_after_the_hold_below_the_threshold():
    f = BatteryFilter(14.0, 13.2, 0.0, 5.0)  # no filter: the hold alone
    levels = feed(f, [13.9] * 101)  # 5.0 s below
    assert levels[:100] == [OK] * 100 and levels[100] == LOW
    assert f.state.reason == "battery low: 13.90 V (filtered) below 14 V for 5 s"


def test_a_dip_shorter_than_the_hold_starts_the_hold_again():
    f = BatteryFilter(14.0, 13.2, 0.0, 5.0)
    levels = feed(f, [13.9] * 99 + [14.0] + [13.9] * 99)  # 4.95 s below, at the threshold, 4.95 s below
    assert set(levels) == {OK}


def test_the_filter_rides_out_noise_round_a_voltage_above_the_threshold():
    rng = np.random.default_rng(4)
    f = BatteryFilter(14.0, 13.2, 5.0, 5.0)
    noisy = np.round((14.15 + rng.normal(0.0, 0.15, 4000)) * 10) / 10  # 0.1 V steps, often below 14
    assert (noisy < 14.0).mean() > 0.05  # some 350 readings of the 4000
    assert set(feed(f, noisy)) == {OK} and abs(f.state.volts - 14.15) < 0.1


def test_low_then_critical_and_both_stay_when_the_voltage_recovers():
    f = BatteryFilter(14.0, 13.2, 0.0, 1.0)
    levels = feed(f, [13.5] * 30 + [13.0] * 30 + [16.0] * 30)
    assert levels[19] == OK and levels[20] == LOW and levels[50] == CRITICAL and levels[-1] == CRITICAL


def test_the_node_ends_the_mission_on_critical_and_says_each_level_once(kit):
    kit.ctx.params = Params(battery_filter=0.0, battery_hold=0.5)
    b = node(kit, JudgeBattery)
    sense = node(kit, sensing.SenseRover)
    for volts in [15.0] * 5 + [13.8] * 20 + [13.0] * 20:
        kit.clock.advance(0.05)
        kit.rover.report(battery_voltage=volts)
        run(sense)
        assert run(b) == S.SUCCESS
    assert blackboard_get("/battery").level == CRITICAL
    assert blackboard_get("/abort_reason").startswith("battery critical: 13.00 V")
    assert [e.split(":")[0] for e in kit.events("battery")] == ["battery low", "battery critical"]


@pytest.mark.parametrize("params, key, words", [
    ("{battery_low: 40}", "params.battery_low", "<= 34"),
    ("{battery_low: -1}", "params.battery_low", ">= 0"),
    ("{battery_critical: .nan}", "params.battery_critical", "expected"),
    ("{battery_critical: 14.5}", "params.battery_critical", "below battery_low (14 V)"),
    ("{battery_hold: -2}", "params.battery_hold", ">= 0"),
    ("{battery_filter: fast}", "params.battery_filter", "expected"),
])
def test_bad_battery_values_name_the_file_and_the_key(missions, params, key, words):
    path = missions.write(f"waypoints: [[0, 1]]\nparams: {params}\n")
    with pytest.raises(InputError) as e:
        load_mission(path)
    assert str(path) in str(e.value) and key in str(e.value) and words in str(e.value), str(e.value)


@pytest.mark.parametrize("start, status", [(16.4, PASS), (14.2, WARN), (13.9, FAIL)])
def test_the_pre_mission_check_judges_the_voltage(missions, start, status):
    mission = load_mission(missions.write("waypoints: [[0, 1]]\n",
                                          world=f"obstacles: []\nbattery: {{start: {start}, noise: 0.05}}\n"))
    rig = build_rig(mission, fast=True, seed=2)
    try:
        check = next(c for c in run_checks(mission, rig) if c.name == "battery")
    finally:
        rig.close()
    assert check.status == status, check
    assert abs(float(check.detail.split()[0]) - start) < 0.1  # filtered over the 2 s watch


@pytest.mark.slow
def test_a_battery_running_flat_on_the_way_home_stops_the_rover_with_the_reason(missions):
    # 14.2 V at the start, 2 V a minute: low some 16 s in (home is 3 m behind the start, further
    # than the rover gets before critical), critical some 40 s in.
    result, run = missions.run("waypoints: [[0, 3]]\nhome: {x: 0, y: -3}\n",
                               world="obstacles: []\nbattery: {start: 14.2, drain: 2.0, noise: 0.05}\n")
    assert not result.arrived and result.last_command == "STOP" and result.collisions == 0
    assert result.reason.startswith("failed safely: battery critical: "), result.reason
    assert result.reason.endswith("(on the way home: " + result.home["why"] + ")") and not result.home["reached"]
    t_end = next(e.t for e in run.record.events if e.kind == "battery" and "critical" in e.text)
    true_at_end = run.rig.sim.rover.battery.true_voltage(t_end)
    assert 12.7 < true_at_end < 13.2  # the filter's lag and the hold: some tenths below, no more
    # Nothing but STOP was sent once critical was said.
    assert {c for t, c, _ in run.rig.sim.rover.commands if t >= t_end} == {Command.STOP}
