"""The thesis tree, tick by tick, through each branch, against the testing kit's mocks."""

from __future__ import annotations

import pytest
import py_trees

from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.core.params import Params
from aroa_bt.testing import blackboard_get
from aroa_bt.testing.kit import make_kit

S = py_trees.common.Status
STOP, FWD, RIGHT, LEFT = Command.STOP, Command.FORWARD, Command.TURN_RIGHT, Command.TURN_LEFT


def test_turns_towards_the_waypoint_then_drives_and_resends(kit):
    kit.load(route=[(1.0, 1.0)])
    assert kit.tick() == S.RUNNING
    assert kit.rover.last == (RIGHT, pytest.approx(45.0))
    # RUNNING until the rover reports the turn done.
    for _ in range(5):
        assert kit.tick() == S.RUNNING
    assert kit.rover.commands == [RIGHT]
    kit.clock.advance(0.5)
    kit.rover.finish_turn()
    kit.tick(report=False)
    assert kit.rover.last == (FWD, 0.1)
    # FORWARD again every resend period (0.5 s), not every tick.
    t0 = kit.rover.sent[-1][0]
    for _ in range(31):
        kit.tick()
    forward_times = [t for t, c, _ in kit.rover.sent if c == FWD]
    assert len(forward_times) == 3 and forward_times[1] - t0 == pytest.approx(0.5, abs=0.04)


def test_a_turn_waits_for_the_rover_to_stop(kit):
    # Driving forward when the next waypoint needs a turn: STOP first, the turn only once the rover
    # reports it has stopped (the gyro's bias is learnt at rest, and every action ends in STOP).
    kit.load(route=[(0.0, 0.5), (1.0, 0.5)])
    kit.tick()
    assert kit.rover.last[0] == FWD
    kit.rover.drive(0.47)  # at the first waypoint (within waypoint_radius), still driving
    kit.tick(report=False)
    assert kit.rover.last[0] == STOP
    kit.clock.advance(1 / 30)
    kit.rover.report(state=FWD)  # the STOP not yet taken: still moving
    kit.obstacles.clear()
    kit.root.tick_once()
    assert RIGHT not in kit.rover.commands
    kit.clock.advance(1 / 30)
    kit.rover.report(state=STOP)  # now it has stopped
    kit.obstacles.clear()
    kit.root.tick_once()
    assert kit.rover.last == (RIGHT, pytest.approx(88.3, abs=0.1))  # to (1.0, 0.5) from (0, 0.47)


def test_goal_on_the_left_turns_left_and_behind_turns_right(kit):
    kit.load(route=[(-1.0, 0.2)])
    kit.tick()
    assert kit.rover.last[0] == LEFT and kit.rover.last[1] == pytest.approx(-78.69, abs=0.01)
    kit2 = make_kit()
    kit2.load(route=[(0.0, -1.0)])
    kit2.tick()
    assert kit2.rover.last == (RIGHT, pytest.approx(180.0))


def test_heading_error_is_wrapped(kit):
    # Heading 170, goal at bearing -170: the short way is 20 deg to the right, not 340 to the left.
    kit.rover.pose = Pose(0.0, 0.0, 170.0)
    kit.load(route=[(-0.1736, -0.9848)])
    kit.tick()
    assert kit.rover.last[0] == RIGHT and kit.rover.last[1] == pytest.approx(-170.0, abs=0.05)


def test_arrives_stops_pops_and_completes(kit):
    kit.load(route=[(0.0, 0.5), (0.0, 1.0)])
    kit.tick()
    assert kit.rover.last[0] == FWD
    kit.rover.drive(0.47)  # within waypoint_radius
    assert kit.tick(report=False) == S.RUNNING
    assert kit.rover.last[0] == STOP and len(kit.route) == 1
    assert "waypoint (0.00, 0.50) reached" in kit.events()
    kit.tick()
    assert kit.rover.last[0] == FWD
    kit.rover.drive(0.5)
    assert kit.tick(report=False) == S.RUNNING
    assert kit.rover.last[0] == STOP and len(kit.route) == 0
    assert kit.tick() == S.SUCCESS  # the next tick finds the route empty
    assert kit.rover.commands.count(FWD) == 2


def test_static_obstacle_is_avoided_to_the_side_away_from_it(kit):
    kit.load(route=[(0.0, 2.0)])
    kit.tick()
    assert kit.rover.last[0] == FWD
    # A box left of the centre line, 1.0 m ahead (beyond the 0.75 m near threshold; weights decide).
    kit.rover.drive(0.05)
    kit.obstacles.box(offset=-0.10, width=0.20, forward=1.0)
    kit.root.tick_once()
    assert kit.rover.last[0] == STOP
    assert kit.events()[-1].startswith("obstacle at 1.00 m")
    # Watching for the confirm wait: only STOP is sent (again every resend period), the tree runs.
    n = len(kit.rover.sent)
    for _ in range(59):
        kit.clock.advance(1 / 30)
        kit.rover.report()
        kit.obstacles.box(-0.10, 0.20, 1.0)
        assert kit.root.tick_once() is None and kit.root.status == S.RUNNING
    assert set(kit.rover.commands[n:]) == {STOP} and len(kit.rover.sent) - n == 3
    kit.clock.advance(0.05)
    kit.rover.report()
    kit.obstacles.box(-0.10, 0.20, 1.0)
    kit.root.tick_once()
    assert "static obstacle at 1.00 m" in kit.events()
    assert any(e.startswith("static: avoiding right") for e in kit.events())
    # First scan step: 10 deg to the right of the current heading.
    assert kit.rover.last == (RIGHT, pytest.approx(10.0))
    kit.clock.advance(0.4)
    kit.rover.finish_turn()
    kit.obstacles.box(-0.10, 0.20, 1.0)  # a frame taken as the turn ends does not count
    kit.root.tick_once()
    assert kit.rover.last[0] == STOP  # every action ends in STOP
    kit.clock.advance(0.04)
    kit.obstacles.box(-0.10, 0.20, 1.0)  # a frame after the turn: still in the way
    kit.root.tick_once()
    assert kit.rover.last == (RIGHT, pytest.approx(20.0))
    kit.clock.advance(0.4)
    kit.rover.finish_turn()
    kit.root.tick_once()  # no frame after the turn yet: waits, stopped
    assert kit.rover.last[0] == STOP and kit.rover.commands[-2] == RIGHT
    kit.clock.advance(0.04)
    kit.obstacles.clear()
    kit.root.tick_once()
    # Clear: a waypoint 2 x 1.0 m ahead along the new heading, before the route.
    wp = kit.route.front
    assert wp.inserted and wp.x == pytest.approx(2.0 * 0.342, abs=1e-3) and wp.y == pytest.approx(0.05 + 2.0 * 0.9397, abs=1e-3)
    assert kit.events()[-1] == f"new waypoint ({wp.x:.2f}, {wp.y:.2f})"
    assert kit.root.status == S.RUNNING
    kit.tick(clear=False)
    assert kit.rover.last[0] == FWD  # heading already points at it: drive
    assert kit.ctx.record.counts["static"] == 1 and kit.ctx.record.counts["obstacle_stop"] == 1


def test_near_obstacle_turns_away_from_the_nearest_point(kit):
    kit.load(route=[(0.0, 2.0)])
    kit.tick()
    # Mostly on the left but its nearest point (0.6 m, inside 0.75 m) is on the right: turn left.
    kit.obstacles.set([(-0.2, 0.9), (-0.15, 0.9), (-0.1, 0.9), (0.05, 0.6)])
    kit.root.tick_once()
    kit.clock.advance(2.1)
    kit.rover.report()
    kit.obstacles.set([(-0.2, 0.9), (-0.15, 0.9), (-0.1, 0.9), (0.05, 0.6)])
    kit.root.tick_once()
    assert kit.rover.last == (LEFT, pytest.approx(-10.0))


def test_dynamic_obstacle_resumes_without_avoidance(kit):
    kit.load(route=[(0.0, 2.0)])
    kit.tick()
    kit.obstacles.box(0.0, 0.4, 1.2)
    kit.root.tick_once()
    assert kit.rover.last[0] == STOP
    kit.clock.advance(2.1)
    kit.rover.report()
    kit.obstacles.clear()  # gone after the wait
    kit.root.tick_once()
    assert "obstacle gone: dynamic, resuming the route" in kit.events()
    kit.tick()
    assert kit.rover.last[0] == FWD and len(kit.route) == 1 and not kit.route.inserted


def test_obstacle_beyond_the_waypoint_is_ignored(kit):
    kit.load(route=[(0.0, 0.8)])
    kit.tick()
    kit.obstacles.box(0.0, 0.4, 1.5)
    kit.root.tick_once()
    assert kit.rover.last[0] == FWD


def test_no_detection_while_turning(kit):
    kit.load(route=[(1.0, 1.0)])
    kit.tick()
    kit.obstacles.box(0.0, 0.4, 0.8)
    kit.clock.advance(0.1)
    kit.root.tick_once()
    assert kit.rover.commands == [RIGHT]


def test_scan_bound_ends_the_mission_as_a_safe_failure():
    kit = make_kit(Params(scan_max_total=30.0))
    kit.load(route=[(0.0, 2.0)])
    kit.tick()
    wall = lambda: kit.obstacles.box(0.0, 0.6, 0.9)  # noqa: E731
    wall()
    kit.root.tick_once()
    kit.clock.advance(2.1)
    kit.rover.report()
    wall()
    kit.root.tick_once()
    for step in range(3):
        assert kit.root.status == S.RUNNING
        kit.clock.advance(0.5)
        kit.rover.finish_turn()
        kit.clock.advance(0.04)
        wall()
        kit.root.tick_once()
    # Gave up: STOP now, nothing else sent, and the mission fails on the next tick.
    assert kit.root.status == S.RUNNING and kit.rover.last[0] == STOP
    n = len(kit.rover.sent)
    kit.tick(clear=False)
    assert kit.root.status == S.FAILURE and len(kit.rover.sent) == n
    assert blackboard_get("/abort_reason") == "no free direction within 30 deg"
    assert kit.rover.last[0] == STOP
    assert [c for c in kit.rover.commands if c in (RIGHT, LEFT)].__len__() == 3


def test_turn_timeout_fails_the_mission_and_stops():
    kit = make_kit(Params(turn_timeout=3.0))
    kit.load(route=[(1.0, 1.0)])
    kit.tick()
    status = None
    for _ in range(100):
        kit.clock.advance(0.1)
        kit.rover.report(state=RIGHT)  # took it, never finishes
        kit.obstacles.clear()
        kit.root.tick_once()
        status = kit.root.status
        if status != S.RUNNING:
            break
    assert status == S.FAILURE and kit.rover.last[0] == STOP
    assert kit.clock.now() == pytest.approx(3.1 + 1 / 30, abs=0.11)


def test_lost_turn_command_is_sent_again(kit):
    kit.load(route=[(1.0, 1.0)])
    kit.tick()
    for _ in range(20):
        kit.clock.advance(1 / 30)
        kit.rover.report(take_commands=False)  # the rover never got it
        kit.obstacles.clear()
        kit.root.tick_once()
    assert kit.rover.commands == [RIGHT, RIGHT]


def test_gauss_stops_and_waits_then_resumes(kit):
    kit.load("gauss", route=[(0.0, 2.0)])
    kit.tick()
    kit.obstacles.box(0.0, 0.3, 0.9)
    kit.root.tick_once()
    assert kit.rover.last[0] == STOP
    for _ in range(200):
        kit.clock.advance(0.1)
        kit.rover.report()
        kit.obstacles.box(0.0, 0.3, 0.9)
        kit.root.tick_once()
    assert kit.rover.last[0] == STOP and not kit.route.inserted
    kit.clock.advance(0.1)
    kit.rover.report()
    kit.obstacles.clear()
    kit.root.tick_once()
    assert kit.root.status == S.RUNNING
    kit.tick()
    assert kit.rover.last[0] == FWD
