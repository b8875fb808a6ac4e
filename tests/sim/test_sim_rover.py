"""The simulated rover behaves as the firmware: tick by tick on a manual clock."""

from __future__ import annotations

import math

import pytest

import numpy as np

from aroa_bt.core.clock import ManualClock
from aroa_bt.drivers.rover import DEFAULT_BACKWARD_SPEED, MAX_LINEAR_SPEED, Command, Pose
from aroa_bt.drivers.sim import rover as rover_mod
from aroa_bt.drivers.sim.rover import SimRover
from aroa_bt.core.frames import wrap_deg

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
    tp = sim.true_pose
    # The gyro sees the platform's yaw drift: the heading and x follow the truth.
    assert tel.pose.heading != 0.0 and abs(wrap_deg(tel.pose.heading - tp.heading)) < 0.5
    assert tel.pose.x == pytest.approx(tp.x, abs=0.01)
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
    assert rover.bias_samples >= rover_mod.BIAS_MIN_SAMPLES  # it stood still before the run
    seq = rover.send(Command.TURN_RIGHT, 90.0)
    # A bias is known: no calibration pause, the rover turns at once.
    run_for(clock, 0.2)
    tel = rover.telemetry()
    assert tel.state == Command.TURN_RIGHT and tel.command_seq == seq
    assert sim.true_pose.heading > 2.0
    took = run_until(clock, _turn_done(rover, seq), timeout=10.0) + 0.2
    assert 90.0 / rover_mod.TURN_RATE * 0.9 < took < 90.0 / rover_mod.TURN_RATE * 1.3
    assert abs(rover.telemetry().pose.heading - 90.0) <= rover_mod.HEADING_THRESHOLD
    run_for(clock, 0.5)  # let the wheels coast to rest: the gyro sees the coast
    est, true = rover.telemetry().pose.heading, sim.true_pose.heading
    assert abs(true - 90.0) < 4.0
    assert abs(wrap_deg(true - est)) < 1.0
    run_for(clock, 2.0)
    assert rover.telemetry().pose.heading == est  # at rest the heading holds (the bias is learnt)


def test_the_first_turn_without_a_bias_calibrates_briefly_first():
    clock = ManualClock()
    rover = SimRover(Pose(0.0, 0.0, 0.0), 0.0, np.random.default_rng(1), np.random.default_rng(2),
                     rest_before=0.0)
    clock.on_advance(lambda t0, t1: rover.advance(t1))
    rover.report()
    assert rover.bias_samples == 0
    seq = rover.send(Command.TURN_RIGHT, 45.0)
    run_for(clock, rover_mod.BIAS_MIN_SAMPLES * rover_mod.GYRO_PERIOD - 0.02)
    assert rover.telemetry().state == Command.TURN_RIGHT and rover.true_heading == 0.0  # calibrating
    run_until(clock, _turn_done(rover, seq), timeout=5.0)
    assert rover.bias_samples >= rover_mod.BIAS_MIN_SAMPLES
    assert abs(rover.telemetry().pose.heading - 45.0) <= rover_mod.HEADING_THRESHOLD
    # The next turn, a bias known, starts at once.
    run_for(clock, 0.5)
    rover.send(Command.TURN_LEFT, 0.0)
    run_for(clock, 0.1)
    assert rover.true_heading < 45.0 - 1.0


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


# ---------------------------------------------------------------- speeds and BACKWARD
def test_forward_takes_its_speed_in_m_per_s_and_0_is_the_thesis_speed():
    sim, clock = make_sim(seed=10)
    rover = sim.rover
    seq = rover.send(Command.FORWARD, 0.2)
    run_for(clock, 5.0)
    assert rover.telemetry().command_seq == seq and rover.telemetry().state == Command.FORWARD
    assert sim.true_pose.y == pytest.approx(1.0 * (1 - rover_mod.SLIP_MEAN), abs=0.03)
    y = sim.true_pose.y
    seq = rover.send(Command.FORWARD, 0.0)  # taken while driving: only the speed changes
    run_for(clock, 5.0)
    assert rover.telemetry().command_seq == seq
    assert sim.true_pose.y - y == pytest.approx(0.5 * (1 - rover_mod.SLIP_MEAN), abs=0.03)


@pytest.mark.parametrize("speed", [-0.05, MAX_LINEAR_SPEED + 0.01, math.nan, math.inf, -math.inf])
def test_a_speed_out_of_range_is_refused_and_the_rover_keeps_doing_what_it_did(speed):
    for command in (Command.FORWARD, Command.BACKWARD):
        sim, clock = make_sim(seed=11)
        rover = sim.rover
        seq = rover.send(Command.FORWARD)
        run_for(clock, 1.0)
        y = sim.true_pose.y
        rover.send(command, speed)
        run_for(clock, 1.0)
        tel = rover.telemetry()
        assert tel.command_seq == seq and tel.state == Command.FORWARD
        assert rover.counters["refused"] == 1
        assert sim.true_pose.y - y == pytest.approx(0.1, abs=0.01)  # still forward at 0.1 m/s
    sim, clock = make_sim(seed=11)
    assert sim.rover.send(Command.FORWARD, MAX_LINEAR_SPEED) and sim.rover.counters["refused"] == 0


def test_backward_drives_back_at_its_speed_and_the_estimate_follows():
    sim, clock = make_sim(seed=12, start=Pose(0.0, 0.0, 90.0))
    rover = sim.rover
    seq = rover.send(Command.BACKWARD)
    run_for(clock, 6.0)
    tel = rover.telemetry()
    assert tel.command_seq == seq and tel.state == Command.BACKWARD
    tp = sim.true_pose
    assert tp.x == pytest.approx(-DEFAULT_BACKWARD_SPEED * 6.0, abs=0.02) and abs(tp.y) < 0.02
    assert tel.pose.x == pytest.approx(tp.x, abs=0.01) and tel.pose.y == pytest.approx(tp.y, abs=0.01)
    assert abs(wrap_deg(tel.pose.heading - tp.heading)) < 0.5
    rover.send(Command.BACKWARD, 0.2)
    run_for(clock, 1.0)
    assert sim.true_pose.x == pytest.approx(tp.x - 0.2, abs=0.02)
    rover.send(Command.STOP)
    run_for(clock, 1.0)
    assert rover.telemetry().state == Command.STOP and not rover.moving


# ---------------------------------------------------------------- heading
def test_at_rest_the_gyro_bias_is_learnt_and_the_heading_holds():
    sim, clock = make_sim(seed=13)
    rover = sim.rover
    rover.send(Command.FORWARD)
    run_for(clock, 2.0)
    rover.send(Command.STOP)
    run_for(clock, 0.5)  # the wheels settle
    h = rover.telemetry().pose.heading
    run_for(clock, 5.0)
    assert rover.telemetry().pose.heading == h
    # A running mean of the still samples of this rest (the old bias counting as BIAS_PRIOR of
    # them): within a few times the noise of its mean and the walk of the bias over the rest.
    n = rover.bias_samples
    assert rover_mod.BIAS_PRIOR + 500 <= n < rover_mod.BIAS_WINDOW
    spread = math.hypot(rover_mod.GYRO_NOISE / math.sqrt(n),
                        rover_mod.GYRO_BIAS_WALK * math.sqrt(n * rover_mod.GYRO_PERIOD / 3.0))
    assert abs(rover.bias - rover._gyro_bias) < 4 * spread


def test_driving_straight_the_heading_blends_in_the_encoders_yaw_with_its_weight(monkeypatch):
    # With all the weight on the encoders the heading is their differential yaw, which misses
    # the platform's yaw drift; with the firmware's small weight it follows the gyro, and the truth.
    ends = {}
    assert rover_mod.ENCODER_WEIGHT == 0.05
    for weight in (1.0, 0.05):
        monkeypatch.setattr(rover_mod, "ENCODER_WEIGHT", weight)
        sim, clock = make_sim(seed=14)
        rover = sim.rover
        rover.send(Command.FORWARD)
        run_for(clock, 20.0)
        counts = rover._counts()
        enc = math.degrees((counts[0] - counts[1]) / rover_mod.COUNTS_PER_M / rover_mod.TRACK_WIDTH)
        ends[weight] = (rover.telemetry().pose.heading, enc, sim.true_pose.heading)
    est, enc, true = ends[1.0]
    assert est == pytest.approx(enc, abs=0.01)
    missed = abs(wrap_deg(true - enc))
    assert missed > 1.0  # the drift the encoders do not see
    est, _, true = ends[0.05]
    assert abs(wrap_deg(est - true)) < min(1.0, missed / 3)


def test_driving_straight_the_gyro_keeps_the_heading_close():
    errors = []
    for seed in range(8):
        sim, clock = make_sim(seed=seed)
        sim.rover.send(Command.FORWARD)
        run_for(clock, 40.0, dt=0.05)
        errors.append(abs(wrap_deg(sim.rover.telemetry().pose.heading - sim.true_pose.heading)))
    # The platform yaws about 0.15 deg/s, 6 deg in 40 s: the gyro sees it.
    assert sorted(errors)[len(errors) // 2] < 1.5 and max(errors) < 4.0


def test_the_heading_error_does_not_grow_with_the_number_of_turns():
    # 40 scan-like turns of 10 deg the same way, a 0.3 m leg after every second one, a second at
    # rest after each stop: the coasts, the legs' drift and the bias all add up turn after turn
    # unless the gyro is integrated all the time.
    finals = []
    for seed in range(6):
        sim, clock = make_sim(seed=seed)
        rover = sim.rover
        mid = None
        for k in range(40):
            seq = rover.send(Command.TURN_RIGHT, wrap_deg(rover.telemetry().pose.heading + 10.0))
            run_until(clock, _turn_done(rover, seq), timeout=10.0, dt=0.02)
            run_for(clock, 1.0, dt=0.02)
            if k % 2:
                rover.send(Command.FORWARD)
                run_for(clock, 3.0, dt=0.02)
                rover.send(Command.STOP)
                run_for(clock, 1.0, dt=0.02)
            if k == 9:
                mid = wrap_deg(rover.telemetry().pose.heading - sim.true_pose.heading)
        assert rover.turns_done == 40 and mid is not None
        finals.append(abs(wrap_deg(rover.telemetry().pose.heading - sim.true_pose.heading)))
    # What is left is the gyro's gain error (0.3 %) over 400 deg and its bias walk.
    assert sorted(finals)[len(finals) // 2] < 3.0 and max(finals) < 6.0
    assert sim.summary()["position_error"] < 0.15


def _turn_yaw_ratios(turn_slip: float, seed: int = 15) -> list[float]:
    """True yaw / the encoders' differential yaw, turn by turn (90 deg each)."""
    sim, clock = make_sim(seed=seed, platform={"turn_slip": turn_slip})
    rover = sim.rover
    out = []
    for k in range(8):
        counts, h = rover._counts(), sim.true_pose.heading
        seq = rover.send(Command.TURN_RIGHT, wrap_deg(rover.telemetry().pose.heading + 90.0))
        run_until(clock, _turn_done(rover, seq), timeout=10.0, dt=0.02)
        run_for(clock, 1.0, dt=0.02)
        c = rover._counts()
        enc = math.degrees(((c[0] - counts[0]) - (c[1] - counts[1])) / rover_mod.COUNTS_PER_M / rover_mod.TRACK_WIDTH)
        out.append(wrap_deg(sim.true_pose.heading - h) / enc)
    return out


def test_skid_steer_turns_slip_differently_each_turn_and_the_gyro_still_gets_the_angle():
    slipping = _turn_yaw_ratios(0.1)
    assert np.std(slipping) > 0.04  # the wheels' yaw is not the rover's, by a different amount each turn
    steady = _turn_yaw_ratios(0.0)
    assert np.std(steady) < 0.005  # only the encoders' fixed scale errors
    sim, clock = make_sim(seed=15, platform={"turn_slip": 0.1})
    seq = sim.rover.send(Command.TURN_RIGHT, 90.0)
    run_until(clock, _turn_done(sim.rover, seq), timeout=10.0)
    run_for(clock, 1.0)
    assert abs(sim.true_pose.heading - 90.0) < 2.0
