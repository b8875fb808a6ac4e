"""The simulated rover behaves as the firmware: tick by tick on a manual clock."""

from __future__ import annotations

import math

import pytest

from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.drivers.sim import rover as rover_mod
from aroa_bt.frames import wrap_deg

from simkit import make_sim, run_for, run_until


def _turn_done(rover, seq):
    def done():
        tel = rover.telemetry()
        return tel is not None and tel.command_seq == seq and tel.state == Command.STOP
    return done


def test_forward_for_ten_seconds_goes_about_a_metre_true_and_estimated():
    sim, clock = make_sim(seed=3)
    sim.rover.send(Command.FORWARD)
    run_for(clock, 10.0)
    tel = sim.rover.telemetry()
    assert tel.state == Command.FORWARD and tel.pose_valid
    assert tel.pose.y == pytest.approx(1.0, abs=0.03)
    assert tel.pose.x == 0.0 and tel.pose.heading == 0.0  # the estimate only turns with the gyro
    tp = sim.true_pose
    assert tp.y == pytest.approx(1.0, abs=0.03)
    assert sim.path_length == pytest.approx(1.0, abs=0.03)
    # Slip and scale errors: the estimate is not the truth, but close.
    assert 0.0 < math.hypot(tp.x - tel.pose.x, tp.y - tel.pose.y) < 0.08
    assert tp.heading != 0.0 and abs(tp.heading) < 5.0  # a little yaw drift the estimate does not see


def test_the_drift_and_the_errors_differ_between_seeds_but_stay_small():
    ends = []
    for seed in range(6):
        sim, clock = make_sim(seed=seed)
        sim.rover.send(Command.FORWARD)
        run_for(clock, 10.0, dt=0.05)
        ends.append((sim.true_pose, sim.rover.telemetry().pose))
    assert len({round(t.x, 6) for t, _ in ends}) == 6
    for t, e in ends:
        assert abs(t.x) < 0.1 and t.y == pytest.approx(0.98, abs=0.03) and e.y == pytest.approx(1.0, abs=0.02)


def test_stop_stops_and_the_rover_coasts_only_a_little():
    sim, clock = make_sim(seed=1)
    sim.rover.send(Command.FORWARD)
    run_for(clock, 2.0)
    sim.rover.send(Command.STOP)
    y_stop = sim.true_pose.y
    run_for(clock, 1.0)
    assert sim.rover.telemetry().state == Command.STOP
    assert 0.0 <= sim.true_pose.y - y_stop < 0.01  # motor time constant 50 ms at 0.1 m/s
    y = sim.true_pose.y
    run_for(clock, 2.0)
    assert sim.true_pose.y == y


def test_turn_right_to_90_reports_stop_within_its_own_tolerance():
    sim, clock = make_sim(seed=5)
    rover = sim.rover
    seq = rover.send(Command.TURN_RIGHT, 90.0)
    # Gyro calibration first: the state is already the turn and the rover stands still for 1 s.
    run_for(clock, 0.9)
    tel = rover.telemetry()
    assert tel.state == Command.TURN_RIGHT and tel.command_seq == seq
    assert sim.true_pose.heading == 0.0
    took = run_until(clock, _turn_done(rover, seq), timeout=10.0)
    assert 1.0 + 90.0 / rover_mod.TURN_RATE * 0.9 < took + 0.9 < 1.0 + 90.0 / rover_mod.TURN_RATE * 1.3
    est = rover.telemetry().pose.heading
    assert abs(est - 90.0) <= rover_mod.HEADING_THRESHOLD
    run_for(clock, 0.5)  # let the wheels coast to rest
    true = sim.true_pose.heading
    assert true != pytest.approx(est, abs=1e-3)
    assert abs(true - 90.0) < 4.0
    assert rover.telemetry().pose.heading == est  # no gyro outside turns


def test_turn_rate_is_about_35_deg_per_s():
    assert rover_mod.TURN_RATE == pytest.approx(35.7, abs=0.1)
    sim, clock = make_sim(seed=2)
    sim.rover.send(Command.TURN_RIGHT, 170.0)
    run_for(clock, 2.0)  # 1 s calibration, then turning
    h0 = sim.true_pose.heading
    run_for(clock, 1.0)
    assert sim.true_pose.heading - h0 == pytest.approx(rover_mod.TURN_RATE, rel=0.12)


def test_turns_take_the_short_way_and_wrap_at_180():
    sim, clock = make_sim(seed=4, start=Pose(0.0, 0.0, 170.0))
    rover = sim.rover
    seq = rover.send(Command.TURN_RIGHT, -170.0)  # 20 deg to the right, through 180
    run_until(clock, _turn_done(rover, seq), timeout=10.0)
    h = rover.telemetry().pose.heading
    assert -180.0 < h <= 180.0
    assert abs(wrap_deg(h - (-170.0))) <= 1.1
    assert abs(wrap_deg(sim.true_pose.heading + 170.0)) < 4.0
    # The firmware picks the side from the sign of the error, whatever the command says.
    seq = rover.send(Command.TURN_RIGHT, 150.0)
    run_until(clock, _turn_done(rover, seq), timeout=10.0)
    assert abs(wrap_deg(rover.telemetry().pose.heading - 150.0)) <= 1.1
    seq = rover.send(Command.TURN_LEFT, 120.0)
    run_until(clock, _turn_done(rover, seq), timeout=10.0)
    assert abs(wrap_deg(rover.telemetry().pose.heading - 120.0)) <= 1.1


def test_telemetry_comes_at_20_hz_stamped_with_the_clock():
    sim, clock = make_sim()
    seen = {}

    def poll():
        tel = sim.rover.telemetry()
        seen.setdefault(tel.seq, tel.stamp)

    run_for(clock, 10.0, dt=0.01, each=poll)
    seqs = sorted(seen)
    assert seqs == list(range(seqs[0], seqs[-1] + 1))
    rate = (len(seqs) - 1) / (seen[seqs[-1]] - seen[seqs[0]])
    assert rate == pytest.approx(20.0, rel=1e-6)
    for s in seqs[1:]:
        assert seen[s] - seen[s - 1] == pytest.approx(0.05, abs=1e-9)
        assert seen[s] <= clock.now() + 1e-9


def test_telemetry_stamps_stay_on_time_with_odd_steps():
    sim, clock = make_sim()
    stamps = set()
    for i in range(400):
        clock.advance(0.013 if i % 2 else 0.031)
        stamps.add(sim.rover.telemetry().stamp)
    stamps = sorted(stamps)
    assert all(b - a == pytest.approx(0.05, abs=1e-9) for a, b in zip(stamps, stamps[1:]))


def test_commands_during_a_turn_are_ignored_except_stop():
    sim, clock = make_sim(seed=7)
    rover = sim.rover
    seq_turn = rover.send(Command.TURN_LEFT, -90.0)
    run_for(clock, 1.5)
    h_mid = sim.true_pose.heading
    assert h_mid < -5.0  # turning left
    seq_fwd = rover.send(Command.FORWARD)
    assert seq_fwd == seq_turn + 1
    run_for(clock, 0.2)
    tel = rover.telemetry()
    assert tel.command_seq == seq_turn and tel.state == Command.TURN_LEFT
    assert rover.counters["ignored"] == 1
    assert sim.true_pose.heading < h_mid  # still turning
    seq_stop = rover.send(Command.STOP)
    run_for(clock, 0.1)
    tel = rover.telemetry()
    assert tel.command_seq == seq_stop and tel.state == Command.STOP
    run_for(clock, 0.5)
    h = sim.true_pose.heading
    run_for(clock, 1.0)
    assert sim.true_pose.heading == h  # stopped mid-turn, not resumed
    assert -90.0 + 10.0 < h
    # The estimate kept what the gyro measured up to the STOP.
    assert abs(wrap_deg(tel.pose.heading - h)) < 5.0 and tel.pose.heading < -5.0


def test_stopped_by_user_is_taken_during_a_turn():
    sim, clock = make_sim(seed=8)
    sim.rover.send(Command.TURN_RIGHT, 120.0)
    run_for(clock, 2.0)
    seq = sim.rover.send(Command.STOPPED_BY_USER)
    run_for(clock, 0.1)
    tel = sim.rover.telemetry()
    assert tel.state == Command.STOPPED_BY_USER and tel.command_seq == seq
    h = sim.true_pose.heading
    run_for(clock, 0.5)
    assert abs(sim.true_pose.heading - h) < 2.0


def test_forward_again_is_taken_and_changes_nothing():
    sim, clock = make_sim(seed=9)
    sim.rover.send(Command.FORWARD)
    run_for(clock, 1.0)
    seq = sim.rover.send(Command.FORWARD)
    run_for(clock, 1.0)
    assert sim.rover.telemetry().command_seq == seq
    assert sim.true_pose.y == pytest.approx(0.2 * (1 - rover_mod.SLIP_MEAN), abs=0.01)


def test_every_command_is_recorded_with_its_time_and_sequence_numbers_count_up():
    sim, clock = make_sim()
    rover = sim.rover
    assert rover.send(Command.FORWARD) == 1
    clock.advance(0.5)
    assert rover.send(Command.TURN_RIGHT, 45.0) == 2
    clock.advance(0.5)
    assert rover.send(Command.FORWARD) == 3  # ignored (turning) but recorded
    assert rover.send(Command.STOP) == 4
    assert [(t, c, p) for t, c, p in rover.commands] == [
        (0.0, Command.FORWARD, 0.0), (0.5, Command.TURN_RIGHT, 45.0), (1.0, Command.FORWARD, 0.0),
        (1.0, Command.STOP, 0.0)]
    with pytest.raises(ValueError):
        rover.send(9)


def test_telemetry_before_and_at_the_start_and_health():
    sim, clock = make_sim(start=Pose(1.0, 2.0, 30.0))
    tel = sim.rover.telemetry()
    assert tel is not None and tel.stamp == 0.0 and tel.command_seq == 0
    assert tel.pose == Pose(1.0, 2.0, 30.0) and tel.state == Command.STOP
    assert sim.rover.health().ok


def test_close_stops_the_rover():
    sim, clock = make_sim()
    sim.rover.send(Command.FORWARD)
    run_for(clock, 1.0)
    sim.rover.close()
    run_for(clock, 0.5)
    y = sim.true_pose.y
    assert sim.rover.telemetry().state == Command.STOP
    sim.rover.send(Command.FORWARD)
    run_for(clock, 1.0)
    assert sim.true_pose.y == y
    assert not sim.rover.health().ok
