"""Every fault a world can switch on, seen through the driver interfaces."""

from __future__ import annotations

import numpy as np
import pytest

from aroa_bt.drivers.rover import Command

from simkit import make_sim, run_for, run_until


def _telemetry_log(sim, clock, seconds):
    log = {}

    def poll():
        tel = sim.rover.telemetry()
        if tel is not None:
            log.setdefault(tel.seq, tel)

    run_for(clock, seconds, dt=0.01, each=poll)
    return [log[s] for s in sorted(log)]


def test_encoder_glitches_are_filtered_and_the_pose_stays_fine():
    clean, clock0 = make_sim(seed=11)
    clean.rover.send(Command.FORWARD)
    run_for(clock0, 10.0)
    sim, clock = make_sim(seed=11, faults={"encoder_glitch": {"rate": 0.3}})
    sim.rover.send(Command.FORWARD)
    log = _telemetry_log(sim, clock, 10.0)
    assert sim.rover.counters["glitches"] > 50
    counters = sim.rover.health().counters
    both = [t for t in log if not t.pose_valid]
    assert both and counters["pose_invalid"] == len(both)  # about 9 % of the reads
    assert 40 < counters["one_encoder_reads"] < 130  # about 42 %: the pose stays valid
    assert all(not t.faults for t in log)
    # No jump: the pose moves smoothly (at most 2 reads' worth between reports) and ends where the
    # clean run's does, to the scale difference of the two encoders.
    ys = [t.pose.y for t in log]
    assert max(np.diff(ys)) < 0.1 * 0.05 * 4
    assert min(np.diff(ys)) >= -1e-9
    assert sim.rover.telemetry().pose.y == pytest.approx(clean.rover.telemetry().pose.y, abs=0.01)
    assert sim.true_pose == clean.true_pose  # the truth does not see the glitches


def test_both_encoders_glitching_gives_no_pose():
    sim, clock = make_sim(faults={"encoder_glitch": {"rate": 1.0, "start": 1.0}})
    sim.rover.send(Command.FORWARD)
    run_for(clock, 0.98)
    y1 = sim.rover.telemetry().pose.y
    assert sim.rover.telemetry().pose_valid and y1 > 0.05
    log = _telemetry_log(sim, clock, 3.0)
    assert all(not t.pose_valid for t in log[1:])
    assert all(t.pose.y == pytest.approx(y1, abs=0.006) for t in log)  # the last good pose
    assert sim.true_pose.y > y1 + 0.25


def test_pose_freezes_after_the_nth_turn():
    sim, clock = make_sim(seed=2, faults={"pose_freeze_after_turn": {"turn": 2}})
    rover = sim.rover
    for target in (30.0, 0.0):
        seq = rover.send(Command.TURN_RIGHT if target > 0 else Command.TURN_LEFT, target)
        run_until(clock, lambda: rover.telemetry().command_seq == seq and rover.telemetry().state == Command.STOP, 10)
        rover.send(Command.FORWARD)
        run_for(clock, 3.0)
        rover.send(Command.STOP)
        run_for(clock, 0.5)
    # After turn 1 the pose still moved; after turn 2 it stays where turn 2 ended.
    frozen = rover.telemetry().pose
    seq0 = rover.telemetry().seq
    rover.send(Command.FORWARD)
    true0, true0_t = sim.true_pose, clock.now()
    log = _telemetry_log(sim, clock, 5.0)
    assert len(log) >= 99 and log[-1].seq > seq0
    assert all(t.pose == frozen and t.pose_valid for t in log)
    assert all(t.state == Command.FORWARD for t in log if t.stamp > true0_t), [(t.stamp, t.state) for t in log[:3]]
    assert sim.true_pose.y - true0.y > 0.4
    assert frozen.y > 0.25  # the forward leg after turn 1 was reported


def test_telemetry_dropout_stops_the_reports_for_a_while():
    sim, clock = make_sim(faults={"telemetry_dropout": {"start": 2.0, "duration": 1.0}})
    sim.rover.send(Command.FORWARD)
    log = _telemetry_log(sim, clock, 5.0)
    stamps = [t.stamp for t in log]
    assert not [s for s in stamps if 2.0 - 1e-6 <= s < 3.0 - 1e-6]
    gaps = np.diff([t.seq for t in log])
    assert sorted(gaps)[-1] == 21 and sorted(gaps)[-2] == 1  # one gap of 20 reports
    assert sim.rover.health().ok
    assert sim.rover.counters["telemetry_lost"] == 20
    assert log[-1].command_seq == 1  # the rover took the command all along


def test_camera_frame_drops_leave_sequence_gaps():
    sim, clock = make_sim(faults={"camera_drop": {"rate": 0.3}})
    seqs = {sim.camera.latest().seq}
    run_for(clock, 10.0, dt=1 / 30, each=lambda: seqs.add(sim.camera.latest().seq))
    seqs = sorted(seqs)
    dropped = sim.camera.health().dropped
    assert 60 < dropped < 120
    assert len(seqs) + dropped == sim.camera.frames
    assert max(np.diff(seqs)) >= 2


def test_a_blind_camera_sends_frames_of_nan():
    sim, clock = make_sim(faults={"camera_blind": {"start": 1.0, "duration": 1.0}})
    seen = []
    run_for(clock, 3.0, dt=1 / 30, each=lambda: seen.append(sim.camera.latest()))
    for f in seen:
        blind = np.isnan(f.depth).all()
        assert blind == (1.0 - 1e-6 <= f.stamp < 2.0 - 1e-6), f.stamp
    assert len({f.seq for f in seen}) == len(seen)  # still on time, one new frame each 1/30 s


def test_a_link_fault_shows_in_health_and_stops_telemetry():
    sim, clock = make_sim(faults={"link_fault": {"start": 1.0, "duration": 1.0}})
    sim.rover.send(Command.FORWARD)
    run_for(clock, 1.2)
    h = sim.rover.health()
    assert not h.ok and "link" in h.reason
    stamp = sim.rover.telemetry().stamp
    assert stamp < 1.0
    seq = sim.rover.send(Command.STOP)  # gets through by default
    run_for(clock, 1.0)
    assert sim.rover.health().ok
    assert sim.rover.telemetry().command_seq == seq and sim.rover.telemetry().state == Command.STOP


def test_a_link_fault_can_lose_commands():
    sim, clock = make_sim(faults={"link_fault": {"start": 1.0, "duration": 1.0, "lose_commands": True}})
    run_for(clock, 1.5)
    seq = sim.rover.send(Command.FORWARD)
    run_for(clock, 1.0)
    tel = sim.rover.telemetry()
    assert tel.command_seq == 0 and tel.state == Command.STOP and sim.true_pose.y == 0.0
    assert sim.rover.counters["lost"] == 1
    assert sim.rover.send(Command.FORWARD) == seq + 1
    run_for(clock, 0.2)
    assert sim.rover.telemetry().command_seq == seq + 1


def test_false_positives_are_drawn_at_capture_and_cost_nothing_unread():
    sim, clock = make_sim(seed=5)
    run_for(clock, 100.0, dt=0.5)  # 3000 frames; none of them read, so none rendered
    n = len(sim.camera.false_positives)
    assert 12 <= n <= 50
    assert sim.camera.rendered == 0


def test_a_dropped_camera_frame_shows_in_health_like_the_kinect():
    sim, clock = make_sim(faults={"camera_drop": {"rate": 0.3}})
    seen = []

    def look():
        f, h = sim.camera.latest(), sim.camera.health()
        seen.append((f.seq, h))

    run_for(clock, 5.0, dt=1 / 30, each=look)
    last = None
    for seq, h in seen:
        if last is not None and seq > last + 1:
            assert not h.ok and h.reason == f"{seq - last - 1} frame(s) dropped before frame {seq}"
        elif last is not None and seq == last + 1:
            assert h.ok
        last = seq
    assert any(not h.ok for _, h in seen) and any(h.ok for _, h in seen)
