"""Unknown is not free: every way the rover's knowledge can fail ends in STOP, tick by tick."""

from __future__ import annotations

import pytest
import py_trees

from aroa_bt.drivers.rover import Command, LinkHealth, Pose
from aroa_bt.core.params import Params
from aroa_bt.perception.depth_camera import CameraHealth
from aroa_bt.testing import blackboard_get
from aroa_bt.testing.kit import make_kit

S = py_trees.common.Status
STOP, FWD = Command.STOP, Command.FORWARD


def driving(kit):
    kit.load(route=[(0.0, 3.0)])
    kit.tick()
    assert kit.rover.last[0] == FWD
    return kit


def test_stale_pose_stops_and_resumes_when_telemetry_returns(kit):
    driving(kit)
    for _ in range(15):  # 0.5 s without telemetry: still trusted
        kit.tick(report=False)
    assert kit.rover.last[0] == FWD
    for _ in range(2):
        kit.tick(report=False)
    assert kit.rover.last[0] == STOP
    assert any(e.startswith("stop: pose stale: no telemetry for") for e in kit.events())
    kit.rover.drive(0.01)
    kit.tick(report=False)
    assert kit.events()[-1] == "safe again: resuming"
    kit.rover.drive(0.01)
    kit.tick(report=False)
    assert kit.rover.last[0] == FWD


def test_link_fault_stops(kit):
    driving(kit)
    kit.rover.link = LinkHealth(False, "no telemetry for 0.6 s")
    kit.tick()
    assert kit.rover.last[0] == STOP and "stop: rover link: no telemetry for 0.6 s" in kit.events()
    # Held: STOP again every resend period, never FORWARD.
    for _ in range(40):
        kit.tick()
    assert set(kit.rover.commands[2:]) == {STOP} and kit.rover.commands.count(STOP) >= 3


def test_rover_fault_flags_and_invalid_pose_stop(kit):
    driving(kit)
    kit.rover.report(faults=frozenset({"gyro_missing"}))
    kit.tick(report=False)
    assert kit.rover.last[0] == STOP and "stop: rover faults: gyro_missing" in kit.events()
    kit2 = driving(make_kit())
    kit2.rover.report(pose_valid=False)
    kit2.tick(report=False)
    assert kit2.rover.last[0] == STOP


def test_blind_camera_stops(kit):
    driving(kit)
    kit.clock.advance(1 / 30)
    kit.rover.report()
    kit.obstacles.set([], valid_fraction=0.05)
    kit.root.tick_once()
    assert kit.rover.last[0] == STOP and "stop: camera blind: 5% of the envelope valid" in kit.events()


def test_silent_camera_stops(kit):
    driving(kit)
    for _ in range(16):
        kit.tick(clear=False)
    assert kit.rover.last[0] == STOP and any("camera silent for" in e for e in kit.events())


def test_camera_driver_fault_stops(kit):
    driving(kit)
    kit.obstacles.camera = CameraHealth(False, "3 frames dropped")
    kit.tick()
    assert kit.rover.last[0] == STOP and "stop: camera: 3 frames dropped" in kit.events()


def test_no_telemetry_or_frame_at_start_never_moves(kit):
    kit.load(route=[(0.0, 1.0)])
    for _ in range(10):
        kit.tick(report=False, clear=False)
    assert set(kit.rover.commands) == {STOP}


def test_pose_that_stops_updating_while_driving_aborts_the_mission(kit):
    driving(kit)
    # Telemetry keeps coming, the pose never changes: the thesis's failure after a turn.
    status = None
    for _ in range(60):
        status = kit.tick()
        if status != S.RUNNING:
            break
    assert kit.rover.last[0] == STOP
    assert blackboard_get("/abort_reason").startswith("pose not updating: driving forward for 1.")
    assert status == S.FAILURE


def test_pose_jump_aborts_the_mission(kit):
    driving(kit)
    kit.rover.drive(0.01)
    kit.tick(report=False)
    kit.rover.report(Pose(2.0, 0.0, 0.0))
    kit.tick(report=False)
    assert kit.rover.last[0] == STOP
    assert blackboard_get("/abort_reason").startswith("implausible pose: jumped")
    kit.tick(report=False)
    assert kit.root.status == S.FAILURE


def test_turn_reported_done_without_the_heading_following_aborts(kit):
    """The thesis's failure: the firmware says the turn is done but the pose never changed."""
    kit.load(route=[(1.0, 0.0)])
    kit.tick()
    assert kit.rover.last == (Command.TURN_RIGHT, 90.0)
    kit.clock.advance(1.0)
    kit.rover.report(state=STOP)  # done, heading still 0
    kit.obstacles.clear()
    kit.root.tick_once()
    assert kit.root.status == S.FAILURE and kit.rover.last[0] == STOP
    assert blackboard_get("/abort_reason").startswith("pose not updated after a turn")
    assert kit.rover.commands.count(FWD) == 0


def test_non_finite_pose_stops_and_never_becomes_a_command(kit):
    driving(kit)
    kit.rover.report(Pose(float("nan"), 0.0, 0.0))
    kit.tick(report=False)
    assert kit.rover.last[0] == STOP
    assert all(abs(p) < 1e6 for _, _, p in kit.rover.sent)  # no NaN target went out
    assert "is not a number" in blackboard_get("/abort_reason")


def test_heading_jump_while_driving_aborts(kit):
    driving(kit)
    kit.rover.drive(0.01)
    kit.tick(report=False)
    kit.rover.report(Pose(kit.rover.pose.x, kit.rover.pose.y, 170.0))
    kit.tick(report=False)
    assert kit.rover.last[0] == STOP
    assert blackboard_get("/abort_reason") == "implausible pose: heading changed 170.0 deg while driving forward"


def test_drift_while_driving_stops_before_turning(kit):
    kit.load(route=[(0.0, 2.0)])
    kit.tick()
    assert kit.rover.last[0] == FWD
    kit.rover.drive(0.2)
    kit.tick(report=False)
    assert kit.rover.last[0] == FWD
    kit.rover.report(Pose(0.08, 0.25, 0.0))  # pushed sideways: the goal is now 2.6 deg to the left
    kit.tick(report=False)
    assert kit.rover.last[0] == STOP  # not a turn while still rolling forward
    kit.tick(report=False)  # the rover has not reported STOP yet
    assert kit.rover.last[0] == STOP
    kit.rover.report(state=STOP)
    kit.tick(report=False)
    assert kit.rover.last[0] == Command.TURN_LEFT


def test_interrupted_turn_stops_the_rover(kit):
    # A turn whose branch loses (here: the guard finds the camera silent) is no longer asked for,
    # and a tick in which nothing asks to move sends STOP.
    kit.load(route=[(1.0, 0.0)])
    assert kit.tick() == S.RUNNING and kit.rover.last[0] == Command.TURN_RIGHT
    kit.clock.advance(1.0)
    kit.rover.report()
    kit.root.tick_once()  # no new frame for 1 s
    assert kit.rover.last[0] == STOP