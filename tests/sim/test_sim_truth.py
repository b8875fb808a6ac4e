"""Truth and scoring: collisions, clearance, paths, and repeatable runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aroa_bt.core.clock import ManualClock
from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.drivers.sim.contact import polygon_distance, rect_circle_distance, rect_corners, rect_distance
from aroa_bt.drivers.sim.simulation import Simulation
from aroa_bt.drivers.sim.world import World
from aroa_bt.core.params import Params

from simkit import make_sim, run_for

HALF_L, HALF_W = 0.305 / 2, 0.343 / 2


def test_geometry_of_the_outlines():
    square = rect_corners(0, 0, 1, 1, 0)
    assert polygon_distance(square, rect_corners(3, 0, 1, 1, 0)) == pytest.approx(1.0)
    assert polygon_distance(square, rect_corners(1.5, 0.5, 1, 1, 0)) == 0.0
    # Turned 45 deg the corner reaches sqrt(2).
    assert polygon_distance(rect_corners(0, 0, 1, 1, 45), rect_corners(3, 0, 1, 1, 0)) == pytest.approx(2 - math.sqrt(2))
    # Clockwise: a long thin rectangle turned 90 deg lies along y.
    thin = rect_corners(0, 0, 2, 0.1, 90)
    assert max(abs(x) for x, _ in thin) == pytest.approx(0.1) and max(abs(y) for _, y in thin) == pytest.approx(2)
    assert rect_circle_distance(0, 0, 1, 1, 0, 3, 0, 0.5) == pytest.approx(1.5)
    assert rect_circle_distance(0, 0, 1, 1, 0, 2, 2, 0.5) == pytest.approx(math.sqrt(2) - 0.5)
    assert rect_circle_distance(0, 0, 2, 0.1, 90, 0, 3, 0.5) == pytest.approx(0.5)


def test_the_fast_rectangle_distance_agrees_with_the_polygon_distance():
    rng = np.random.default_rng(0)
    overlaps = 0
    for _ in range(2000):
        a = (*rng.uniform(-1, 1, 2), *rng.uniform(0.05, 0.6, 2), rng.uniform(-180, 180))
        b = (*rng.uniform(-1, 1, 2), *rng.uniform(0.05, 0.6, 2), rng.uniform(-180, 180))
        d = polygon_distance(rect_corners(*a), rect_corners(*b))
        assert rect_distance(a, b) == pytest.approx(d, abs=1e-12)
        overlaps += d == 0.0
    assert 200 < overlaps < 1800  # both cases were tried


def test_clearance_to_a_box_ahead_at_the_start():
    sim, _ = make_sim([{"type": "box", "center": [0, 1.0], "size": [0.2, 0.2], "height": 0.3}])
    assert sim.min_clearance == pytest.approx(0.9 - HALF_L)
    assert sim.collisions == 0


def test_the_footprint_turns_with_the_true_heading():
    box = {"type": "box", "center": [1.0, 0.0], "size": [0.2, 0.2], "height": 0.3}
    facing, _ = make_sim([box], start=Pose(0, 0, 90.0))
    assert facing.min_clearance == pytest.approx(0.9 - HALF_L)
    side, _ = make_sim([box], start=Pose(0, 0, 0.0))
    assert side.min_clearance == pytest.approx(0.9 - HALF_W)


def test_driving_into_a_box_is_one_collision_and_zero_clearance():
    sim, clock = make_sim([{"type": "box", "center": [0, 0.6], "size": [0.6, 0.2], "height": 0.3}], seed=1,
                          platform={"contact": "pass"}, sensors={"ir": False})
    sim.rover.send(Command.FORWARD)
    run_for(clock, 8.0, dt=0.05)  # it drives on into the box (contact: pass)
    assert sim.collisions == 1
    assert sim.min_clearance == 0.0
    t, i = sim.collision_events[0]
    # Contact when the front (0.1525 m ahead of the centre) reaches y = 0.5: at about 3.5 s.
    assert i == 0 and t == pytest.approx((0.5 - HALF_L) / 0.1 / (1 - 0.012), abs=0.2)
    assert sim.collision_points[0][1] == pytest.approx(0.5 - HALF_L, abs=0.01)


def test_passing_beside_a_cylinder_keeps_its_clearance():
    sim, clock = make_sim([{"type": "cylinder", "center": [0.6, 0.5], "radius": 0.2, "height": 1.0}], seed=2)
    sim.rover.send(Command.FORWARD)
    run_for(clock, 12.0, dt=0.05)
    xs = [x for _, x, _ in sim.true_path]
    # Nearest when level with it: 0.6 - 0.2 - half the width, minus however far the rover drifted right.
    expect = 0.6 - 0.2 - HALF_W - max(xs)
    assert sim.min_clearance == pytest.approx(expect, abs=0.01)
    assert sim.collisions == 0


def test_a_table_above_the_rover_is_no_collision_a_low_bar_is():
    table = {"type": "box", "center": [0, 1.0], "size": [0.8, 0.6], "height": 0.05, "base": 0.70}
    sim, clock = make_sim([table])
    sim.rover.send(Command.FORWARD)
    run_for(clock, 15.0, dt=0.05)
    assert sim.true_pose.y > 1.3  # under and beyond it
    assert sim.collisions == 0 and sim.min_clearance == math.inf
    bar = dict(table, base=0.25)  # below robot_height (0.30 m)
    sim, clock = make_sim([bar])
    sim.rover.send(Command.FORWARD)
    run_for(clock, 15.0, dt=0.05)
    assert sim.collisions == 1 and sim.min_clearance == 0.0
    # With a lower rover the same bar is clear.
    low = Params().with_overrides(robot_height=0.2)
    sim, clock = make_sim([bar], params=low)
    sim.rover.send(Command.FORWARD)
    run_for(clock, 15.0, dt=0.05)
    assert sim.collisions == 0


def test_a_person_walking_into_the_standing_rover_is_a_collision_event_each_time():
    person = {"type": "cylinder", "center": [-2.0, 0.0], "radius": 0.2, "height": 1.7,
              "motion": {"waypoints": [[2.0, 0.0], [-2.0, 0.0]], "speed": 1.0, "start": 1.0}}
    sim, clock = make_sim([person])
    run_for(clock, 10.0, dt=0.05)
    assert sim.collisions == 2  # there and back
    assert [i for _, i in sim.collision_events] == [0, 0]
    t0 = sim.collision_events[0][0]
    assert t0 == pytest.approx(1.0 + (2.0 - 0.2 - HALF_W), abs=0.02)


def test_paths_are_sampled_at_10_hz_and_path_length_is_the_true_distance():
    sim, clock = make_sim(seed=4)
    sim.rover.send(Command.FORWARD)
    run_for(clock, 5.0, dt=1 / 30)
    ts = [t for t, _, _ in sim.true_path]
    assert len(ts) == 51 and np.allclose(np.diff(ts), 0.1)
    assert [t for t, _, _ in sim.estimated_path] == ts
    steps = np.hypot(np.diff([x for _, x, _ in sim.true_path]), np.diff([y for _, _, y in sim.true_path]))
    assert sim.path_length == pytest.approx(steps.sum(), abs=0.005)
    assert sim.path_length == pytest.approx(0.5, abs=0.02)
    assert sim.estimated_path[-1][2] == pytest.approx(sim.rover.telemetry().pose.y, abs=0.006)


def test_a_start_pose_away_from_the_origin():
    sim, clock = make_sim(start=Pose(1.0, -1.0, -90.0))
    sim.rover.send(Command.FORWARD)
    run_for(clock, 5.0)
    tp = sim.true_pose
    assert tp.x == pytest.approx(0.5, abs=0.03) and tp.y == pytest.approx(-1.0, abs=0.03)
    est = sim.rover.telemetry().pose
    assert est.x == pytest.approx(0.5, abs=0.02) and est.y == pytest.approx(-1.0, abs=0.02)
    assert est.heading == pytest.approx(-90.0, abs=1.0)


def _scenario(seed):
    world = {"obstacles": [{"type": "box", "center": [0.2, 2.0], "size": [0.4, 0.3], "height": 0.4}],
             "faults": {"encoder_glitch": {"rate": 0.1}, "camera_drop": {"rate": 0.1}}}
    clock = ManualClock()
    sim = Simulation(World.from_mapping(world), clock, Params(), seed=seed, start=Pose(0, 0, 0))
    frames, tels = [], []
    sim.rover.send(Command.TURN_RIGHT, 20.0)
    for i in range(240):
        clock.advance(1 / 30)
        f = sim.camera.latest()
        if i % 10 == 0:
            frames.append((f.seq, f.depth.copy()))
        tels.append(sim.rover.telemetry())
        if i == 120:
            sim.rover.send(Command.FORWARD)
    return sim, frames, tels


def test_the_same_seed_gives_the_same_run_another_seed_another():
    a, fa, ta = _scenario(7)
    b, fb, tb = _scenario(7)
    c, fc, tc = _scenario(8)
    assert a.true_path == b.true_path and ta == tb
    assert all(sa == sb and np.array_equal(da, db, equal_nan=True) for (sa, da), (sb, db) in zip(fa, fb))
    assert a.true_path != c.true_path and ta != tc
    assert not all(np.array_equal(da, dc, equal_nan=True) for (_, da), (_, dc) in zip(fa, fc))


def test_reading_frames_or_not_does_not_change_the_run():
    world = World.from_mapping({"obstacles": [{"type": "box", "center": [0, 2.0], "size": [0.4, 0.3], "height": 0.4}]})
    runs = []
    for read in (True, False):
        clock = ManualClock()
        sim = Simulation(world, clock, Params(), seed=3, start=Pose(0, 0, 0))
        sim.rover.send(Command.FORWARD)
        for i in range(90):
            clock.advance(1 / 30)
            if read or i == 89:
                f = sim.camera.latest()
        runs.append((sim.true_path, f.seq, f.depth))
    assert runs[0][0] == runs[1][0] and runs[0][1] == runs[1][1]
    assert np.array_equal(runs[0][2], runs[1][2], equal_nan=True)


def test_the_camera_follows_the_true_pose_not_the_estimate():
    # The pose freezes after the first turn; the frames still come from where the rover really is.
    box = {"type": "box", "center": [0.0, 3.0], "size": [1.0, 0.2], "height": 0.5}
    sim, clock = make_sim([box], faults={"pose_freeze_after_turn": {"turn": 1}}, seed=1)
    sim.rover.send(Command.TURN_RIGHT, 0.5)
    run_for(clock, 2.0)
    sim.rover.send(Command.FORWARD)
    near = []
    for _ in range(3):
        run_for(clock, 4.0)
        d = sim.camera.latest().depth
        near.append(float(np.nanmedian(d[150:200, 240:280])))
    assert near[0] > near[1] > near[2]
    assert near[0] - near[2] == pytest.approx(0.8, abs=0.05)


def test_times_in_a_world_count_from_the_start_of_the_run():
    world = World.from_mapping({
        "obstacles": [{"type": "cylinder", "center": [-2.0, 1.0], "radius": 0.2, "height": 1.7,
                       "motion": {"waypoints": [[2.0, 1.0]], "speed": 1.0, "start": 1.0}}],
        "faults": {"camera_blind": {"start": 2.0, "duration": 1.0}, "link_fault": {"start": 0.5, "duration": 0.2}}})
    clock = ManualClock(start=100.0)
    sim = Simulation(world, clock, Params(), seed=0, start=Pose(0, 0, 0))
    assert sim.rover.health().ok and not np.isnan(sim.camera.latest().depth).all()
    clock.advance(0.6)
    assert not sim.rover.health().ok
    clock.advance(1.0)  # 1.6 s into the run: the person has walked 0.6 m
    assert sim.camera.latest().stamp == pytest.approx(101.6, abs=1 / 30)
    # The clearance so far is the person's distance now, at x = -1.4.
    assert sim.min_clearance == pytest.approx(math.hypot(1.4 - HALF_W, 1.0 - HALF_L) - 0.2, abs=1e-6)
    clock.advance(0.5)
    assert sim.rover.health().ok and np.isnan(sim.camera.latest().depth).all()
    assert sim.rover.telemetry().stamp == pytest.approx(102.1)


def test_frames_come_at_30_fps_with_consecutive_numbers():
    sim, clock = make_sim()
    frames = {}
    run_for(clock, 3.0, dt=0.01, each=lambda: frames.setdefault(sim.camera.latest().seq, sim.camera.latest()))
    seqs = sorted(frames)
    assert seqs == list(range(1, 92))  # one at the start, then 30 a second
    stamps = [frames[s].stamp for s in seqs]
    assert np.allclose(np.diff(stamps), 1 / 30, atol=1e-9)
    f = frames[seqs[-1]]
    assert f.depth.shape == (424, 512) and f.depth.dtype == np.float32
    assert f.camera.fx == pytest.approx(364.967)


def test_a_moving_obstacle_is_rendered_where_it_is_at_the_frame_time():
    crossing = {"type": "box", "center": [-1.0, 2.0], "size": [0.3, 0.3], "height": 0.6,
                "motion": {"waypoints": [[1.0, 2.0]], "speed": 0.5, "start": 0.0}}
    sim, clock = make_sim([crossing])
    centres = []
    for _ in range(3):
        run_for(clock, 1.0)
        f = sim.camera.latest()
        row = f.depth[200]  # just above the camera's height: only the box is there
        cols = np.nonzero(~np.isnan(row))[0]
        x_world = -1.0 + 0.5 * f.stamp
        centres.append((cols.mean(), x_world))
    for u, x in centres:
        # Camera 0.03 m left of the reference point, 0.10 m behind; the box's near face 1.95 m ahead.
        expect = 364.967 * (x + 0.03) / (2.0 - 0.15 + 0.10) + 257.188
        assert u == pytest.approx(expect, abs=6)  # the face's centre, within the far face's overhang
    assert centres[0][0] < centres[1][0] < centres[2][0]
