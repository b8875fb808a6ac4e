"""The IR rangers, the firmware's front_obstacle stop and contact that stops the rover, tick by tick."""

from __future__ import annotations

import math

import pytest

from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.drivers.sim import ir as ir_mod
from aroa_bt.drivers.sim.world import World

from simkit import make_sim, run_for, run_until

HALF_L = 0.305 / 2
WALL = {"type": "box", "center": [0, 0.6], "size": [0.6, 0.2], "height": 0.3}  # its face at y = 0.5


def test_the_front_rangers_measure_what_is_ahead_and_the_down_rangers_the_floor():
    sim, clock = make_sim([WALL], seed=1)
    ranges = sim.rover.telemetry().ir_ranges
    assert len(ranges) == 4
    fr, fl, dr, dl = ranges
    assert fr == pytest.approx(0.5 - HALF_L, abs=ir_mod.NOISE_LIMIT)
    assert fl == pytest.approx(0.5 - HALF_L, abs=ir_mod.NOISE_LIMIT) and fr != fl  # each its own noise
    assert dr == pytest.approx(ir_mod.DOWN_RANGE, abs=ir_mod.NOISE_LIMIT)
    assert dl == pytest.approx(ir_mod.DOWN_RANGE, abs=ir_mod.NOISE_LIMIT)
    assert not sim.rover.telemetry().faults


def test_a_ranger_reads_nan_beyond_its_range_and_only_sees_what_is_in_its_beam():
    far, _ = make_sim([{"type": "box", "center": [0, 1.2], "size": [0.6, 0.2], "height": 0.3}])
    fr, fl, _, _ = far.rover.telemetry().ir_ranges
    assert math.isnan(fr) and math.isnan(fl)  # 0.95 m: beyond the GP2D12's 0.80 m
    right, _ = make_sim([{"type": "box", "center": [0.2, 0.6], "size": [0.3, 0.2], "height": 0.3}])
    fr, fl, _, _ = right.rover.telemetry().ir_ranges
    assert fr == pytest.approx(0.5 - HALF_L, abs=0.03) and math.isnan(fl)
    cyl, _ = make_sim([{"type": "cylinder", "center": [-0.1415, 0.75], "radius": 0.1, "height": 1.0}])
    fr, fl, _, _ = cyl.rover.telemetry().ir_ranges
    assert fl == pytest.approx(0.65 - HALF_L, abs=0.03) and math.isnan(fr)
    # A table top above the beams and a low bar under them are not seen.
    table, _ = make_sim([{"type": "box", "center": [0, 0.6], "size": [0.6, 0.2], "height": 0.05, "base": 0.2},
                         {"type": "box", "center": [0, 0.4], "size": [0.6, 0.05], "height": 0.05}])
    assert all(math.isnan(r) for r in table.rover.telemetry().ir_ranges[:2])


def test_the_rangers_follow_the_true_pose_as_it_turns():
    sim, clock = make_sim([{"type": "box", "center": [0.6, 0.0], "size": [0.2, 0.6], "height": 0.3}], seed=2)
    assert all(math.isnan(r) for r in sim.rover.telemetry().ir_ranges[:2])
    seq = sim.rover.send(Command.TURN_RIGHT, 90.0)
    run_until(clock, lambda: sim.rover.telemetry().command_seq == seq
              and sim.rover.telemetry().state == Command.STOP, timeout=10.0)
    run_for(clock, 0.2)
    fr, fl, _, _ = sim.rover.telemetry().ir_ranges
    assert fr == pytest.approx(0.5 - HALF_L, abs=0.05) and fl == pytest.approx(0.5 - HALF_L, abs=0.05)


def test_front_obstacle_stops_forward_refuses_it_and_backward_clears_it():
    sim, clock = make_sim([WALL], seed=3)
    rover = sim.rover
    seq = rover.send(Command.FORWARD)
    run_until(clock, lambda: "front_obstacle" in rover.telemetry().faults, timeout=10.0)
    tel = rover.telemetry()
    assert tel.state == Command.STOP and tel.command_seq == seq
    run_for(clock, 0.5)
    gap = 0.5 - (sim.true_pose.y + HALF_L)
    # Two readings in a row at <= 0.20 m (+-3 cm noise), 50 ms apart, then the wheels coast.
    assert 0.20 - 0.03 - 0.015 < gap <= 0.20 + 0.03
    assert sim.collisions == 0
    assert rover.send(Command.FORWARD) and rover.counters["refused"] == 1
    run_for(clock, 0.5)
    assert rover.telemetry().command_seq == seq and not rover.moving
    back = rover.send(Command.BACKWARD)
    run_until(clock, lambda: "front_obstacle" not in rover.telemetry().faults, timeout=5.0)
    assert rover.telemetry().command_seq == back
    run_for(clock, 1.0)  # 5 cm more, out of the rangers' noise
    rover.send(Command.STOP)
    run_for(clock, 0.5)
    fwd = rover.send(Command.FORWARD)
    run_for(clock, 0.2)
    assert rover.telemetry().command_seq == fwd and rover.telemetry().state == Command.FORWARD


def test_one_near_reading_is_not_enough_for_front_obstacle(monkeypatch):
    sim, clock = make_sim(seed=4)
    rover = sim.rover
    readings = iter([(True, False), (False, False), (False, True), (False, True)])
    monkeypatch.setattr(rover, "ir", lambda pose: ((0.15, math.nan, 0.12, 0.12), next(readings)))
    rover.send(Command.FORWARD)
    flags = []
    for _ in range(4):
        clock.advance(0.05)
        flags.append("front_obstacle" in rover.telemetry().faults)
    assert flags == [False, False, False, True]
    assert rover.telemetry().state == Command.STOP


def test_without_ir_the_readings_are_nan_and_nothing_stops_forward():
    sim, clock = make_sim([WALL], seed=5, sensors={"ir": False})
    assert all(math.isnan(r) for r in sim.rover.telemetry().ir_ranges)
    sim.rover.send(Command.FORWARD)
    run_for(clock, 5.0)
    assert sim.rover.telemetry().state == Command.FORWARD and not sim.rover.telemetry().faults
    assert sim.collisions == 1


# ---------------------------------------------------------------- contact
def test_contact_stops_the_true_rover_while_its_wheels_spin():
    sim, clock = make_sim([WALL], seed=6, sensors={"ir": False})
    rover = sim.rover
    rover.send(Command.FORWARD)
    run_for(clock, 5.0)
    tp = sim.true_pose
    assert tp.y + HALF_L == pytest.approx(0.5, abs=0.002)  # at the wall, not into it
    assert sim.collisions == 1 and sim.min_clearance == 0.0
    length, est = sim.path_length, rover.telemetry().pose.y
    run_for(clock, 3.0)
    assert sim.true_pose == tp and sim.path_length == length
    assert rover.telemetry().pose.y - est == pytest.approx(0.3, abs=0.02)  # the encoders still count
    assert rover.telemetry().state == Command.FORWARD
    assert sim.collisions == 1  # one contact, however long it is pushed
    # Backing away leaves the contact; driving in again is another.
    rover.send(Command.BACKWARD)
    run_for(clock, 2.0)
    assert sim.true_pose.y < tp.y - 0.08
    rover.send(Command.FORWARD)
    run_for(clock, 4.0)
    assert sim.collisions == 2 and sim.true_pose.y + HALF_L == pytest.approx(0.5, abs=0.002)


def test_a_turn_against_an_obstacle_does_not_turn_through_it():
    # A post 3.5 mm right of the rover's side: a turn in place swings a corner into it.
    post = {"type": "box", "center": [0.26, 0.0], "size": [0.17, 0.1], "height": 0.3}
    free, clock = make_sim([post], seed=7, sensors={"ir": False}, platform={"contact": "pass"})
    assert free.min_clearance == pytest.approx(0.26 - 0.085 - 0.343 / 2, abs=1e-9)
    free.rover.send(Command.TURN_RIGHT, 90.0)
    run_until(clock, lambda: free.collisions == 1, timeout=5.0, dt=0.01)
    at_contact = free.true_pose.heading
    run_for(clock, 3.0)
    assert free.true_pose.heading > 85.0  # it turned through the post
    sim, clock = make_sim([post], seed=7, sensors={"ir": False})
    sim.rover.send(Command.TURN_RIGHT, 90.0)
    run_for(clock, 4.0)
    assert sim.collisions == 1 and 0.0 < sim.true_pose.heading <= at_contact
    # The wheels spin against the post; the gyro sees no turn, so the turn goes on.
    assert sim.rover.telemetry().state == Command.TURN_RIGHT
    assert abs(sim.rover.telemetry().pose.heading - sim.true_pose.heading) < 1.0


def test_a_person_walking_into_the_rover_is_not_stopped_and_the_rover_may_leave():
    person = {"type": "cylinder", "center": [1.0, 0.0], "radius": 0.2, "height": 1.7,
              "motion": {"waypoints": [[-1.0, 0.0]], "speed": 0.5}}
    sim, clock = make_sim([person], seed=8, sensors={"ir": False})
    run_for(clock, 4.0)
    assert sim.collisions == 1 and sim.true_pose == Pose(0.0, 0.0, 0.0)


def test_contact_is_world_settable():
    w = World.from_mapping({"platform": {"contact": "pass", "turn_slip": 0.1}, "sensors": {"ir": False}})
    assert w.platform.contact == "pass" and w.platform.turn_slip == 0.1 and not w.sensors.ir
    sim, clock = make_sim([WALL], seed=9, sensors={"ir": False}, platform={"contact": "pass"})
    sim.rover.send(Command.FORWARD)
    run_for(clock, 6.0)
    assert sim.true_pose.y > 0.5 and sim.collisions == 1


def test_the_centre_gap_never_exceeds_the_footprints_distance():
    """The contact checks skip an obstacle whose gap from the rover's centre, less the
    footprint's reach, is beyond what counts: that bound is checked against the exact distance
    on random boxes (long walls at any yaw among them) and cylinders, from random poses."""
    import numpy as np

    rng = np.random.default_rng(3)
    obstacles = []
    for _ in range(80):
        center = [float(v) for v in rng.uniform(-3.0, 3.0, 2)]
        if rng.random() < 0.5:
            obstacles.append({"type": "cylinder", "center": center, "radius": float(rng.uniform(0.02, 0.6)), "height": 1.0})
        else:
            obstacles.append({"type": "box", "center": center, "size": [float(v) for v in rng.uniform(0.05, 8.0, 2)],
                              "height": 1.0, "yaw": float(rng.uniform(-180.0, 180.0))})
    sim, _ = make_sim(obstacles)
    tight = 0
    for _ in range(300):
        x, y, h = (float(v) for v in (*rng.uniform(-4.0, 4.0, 2), rng.uniform(-180.0, 180.0)))
        for i, ob in enumerate(sim.world.obstacles):
            ox, oy = ob.center
            gap, exact = sim._centre_gap(i, x, y, ox, oy), sim._footprint_distance(i, x, y, h, ox, oy)
            assert gap <= exact + 1e-9, (i, x, y, h)
            tight += exact > 0.0 and gap > exact - 0.3
    assert tight > 1000  # and it is near the distance, not a loose bound that skips nothing
