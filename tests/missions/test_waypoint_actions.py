"""Waypoints with actions: each node tick by tick against the mocks, the bad inputs, and missions
on the simulator that face, wait and take snapshots."""

from __future__ import annotations

import json

import cv2
import numpy as np
import py_trees
import pytest

from aroa_bt.app.mission import load_mission
from aroa_bt.behaviours import waypoint_actions as wa
from aroa_bt.core.errors import InputError
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.perception.camera_model import CameraModel
from aroa_bt.perception.depth_camera import DepthFrame
from aroa_bt.testing import blackboard_get, blackboard_set
from aroa_bt.testing.kit import acting, node, run, sense

S = py_trees.common.Status


def test_face_heading_turns_the_short_way_and_ends_when_the_rover_reports_it(kit):
    blackboard_set("/goal", Waypoint(0.0, 0.0, heading=-90.0, name="wp1"))
    kit.rover.report(Pose(0.0, 0.0, 0.0))
    sense(kit)
    b = acting(kit, wa.FaceWaypointHeading)
    assert run(b) == S.RUNNING and kit.rover.last == (Command.TURN_LEFT, -90.0)
    kit.rover.report()
    sense(kit)
    assert run(b) == S.RUNNING
    kit.rover.finish_turn()
    sense(kit)
    assert run(b) == S.SUCCESS and kit.rover.last[0] == Command.STOP


def test_face_heading_passes_without_a_heading_or_when_already_facing_it(kit):
    kit.rover.report(Pose(0.0, 0.0, 44.0))
    sense(kit)
    for goal in (Waypoint(0.0, 0.0), Waypoint(0.0, 0.0, heading=45.0)):
        blackboard_set("/goal", goal)
        assert run(acting(kit, wa.FaceWaypointHeading)) == S.SUCCESS
    assert Command.TURN_RIGHT not in kit.rover.commands and Command.TURN_LEFT not in kit.rover.commands


def test_face_heading_that_the_rover_does_not_follow_aborts_the_mission(kit):
    blackboard_set("/goal", Waypoint(0.0, 0.0, heading=90.0, name="wp1"))
    kit.rover.report(Pose(0.0, 0.0, 0.0))
    sense(kit)
    b = acting(kit, wa.FaceWaypointHeading)
    assert run(b) == S.RUNNING
    kit.rover.report(Pose(0.0, 0.0, 10.0), Command.STOP)  # took the turn, says done at 10 deg
    sense(kit)
    assert run(b) == S.FAILURE and blackboard_get("/abort_reason").startswith("pose not updated after a turn")


def test_wait_holds_stop_for_the_waypoints_wait_on_the_mission_clock(kit):
    blackboard_set("/goal", Waypoint(0.0, 0.0, wait=2.0, name="wp1"))
    b = acting(kit, wa.WaitAtWaypoint)
    statuses = []
    for _ in range(25):  # 0.1 s apart
        statuses.append(run(b))
        kit.clock.advance(0.1)
        if statuses[-1] != S.RUNNING:
            break
    assert statuses[:20] == [S.RUNNING] * 20 and statuses[20] == S.SUCCESS
    assert set(kit.rover.commands) == {Command.STOP}
    blackboard_set("/goal", Waypoint(0.0, 0.0))
    assert run(acting(kit, wa.WaitAtWaypoint)) == S.SUCCESS


def _frame() -> DepthFrame:
    depth = np.full((4, 6), 1.5, dtype=np.float32)
    depth[0, 0] = np.nan
    return DepthFrame(depth, 3.0, 17, CameraModel(6, 4, 5.0, 5.0, 3.0, 2.0))


def test_snapshot_saves_the_depth_frame_and_the_pose_named_by_the_waypoint(kit, tmp_path):
    kit.ctx.snapshot_dir = tmp_path / "snaps"
    blackboard_set("/pose", Pose(1.0, 2.0, 30.0))
    blackboard_set("/depth", _frame())
    blackboard_set("/route", Route())
    blackboard_set("/goal", Waypoint(1.0, 2.0, actions=("snapshot",), name="door"))
    b = node(kit, wa.SnapshotAtWaypoint)
    assert run(b) == S.SUCCESS
    png = cv2.imread(str(tmp_path / "snaps" / "door.png"), cv2.IMREAD_UNCHANGED)
    assert png.dtype == np.uint16 and png[0, 0] == 0 and png[1, 1] == 1500
    info = json.loads((tmp_path / "snaps" / "door.json").read_text())
    assert info["pose"] == {"x": 1.0, "y": 2.0, "heading": 30.0} and info["frame_seq"] == 17 and info["lap"] == 1
    assert b.saved == [str(tmp_path / "snaps" / "door.png"), str(tmp_path / "snaps" / "door.json")]
    # The second lap's snapshot of the same waypoint does not overwrite the first.
    blackboard_set("/route", Route(lap=1))
    assert run(b) == S.SUCCESS and (tmp_path / "snaps" / "door_lap2.png").is_file()


def test_snapshot_passes_where_none_is_asked_and_goes_on_when_it_cannot_save(kit, tmp_path):
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    blackboard_set("/goal", Waypoint(0.0, 0.0, name="wp1"))
    b = node(kit, wa.SnapshotAtWaypoint)
    kit.ctx.snapshot_dir = tmp_path
    assert run(b) == S.SUCCESS and not list(tmp_path.iterdir())
    (tmp_path / "file").write_text("")
    kit.ctx.snapshot_dir = tmp_path / "file"  # not a folder
    blackboard_set("/goal", Waypoint(0.0, 0.0, actions=("snapshot",), name="wp1"))
    assert run(b) == S.SUCCESS and not b.saved
    assert any("snapshot failed" in t for t in kit.events(wa.WAYPOINT_ACTION))


def test_a_mission_reads_both_forms_of_waypoint(missions):
    m = load_mission(missions.write("waypoints: [[0, 1], {x: 1, y: 2, heading: 90, wait: 5, action: snapshot},"
                                    " {x: 2, y: 2, action: [snapshot], name: dock}]\n"))
    a, b, c = m.waypoints
    assert a == Waypoint(0.0, 1.0) and a.name == "wp1"
    assert (b.heading, b.wait, b.actions, b.name, b.index) == (90.0, 5.0, ("snapshot",), "wp2", 1)
    assert c.actions == ("snapshot",) and c.name == "dock"


@pytest.mark.parametrize("waypoint, key, words", [
    ("{x: 1, y: 1, action: photo}", "waypoints[1].action", "unknown action 'photo'; expected one of: snapshot"),
    ("{x: 1, y: 1, action: 3}", "waypoints[1].action", "expected an action's name"),
    ("{x: 1, y: 1, action: [snapshot, '']}", "waypoints[1].action", "expected an action's name"),
    ("{x: 1, y: 1, heading: 270}", "waypoints[1].heading", "<= 180"),
    ("{x: 1, y: 1, heading: .nan}", "waypoints[1].heading", "expected a number"),
    ("{x: 1, y: 1, wait: -1}", "waypoints[1].wait", ">= 0"),
    ("{x: 1, y: 1, wait: 1e9}", "waypoints[1].wait", "<= 3600"),
    ("{x: 1}", "waypoints[1].y", "missing"),
    ("{x: 1, y: 1, photo: true}", "waypoints[1].photo", "unknown key"),
    ("{x: 1, y: 1, name: 'a/b'}", "waypoints[1].name", "expected a name"),
])
def test_bad_waypoint_actions_name_the_file_and_the_key(missions, waypoint, key, words):
    path = missions.write(f"waypoints: [[0, 1], {waypoint}]\n")
    with pytest.raises(InputError) as e:
        load_mission(path)
    assert str(path) in str(e.value) and key in str(e.value) and words in str(e.value), str(e.value)


def test_an_action_the_tree_cannot_do_is_bad_input(missions):
    # The thesis's tree keeps its own path following: it has no node to face a heading or snap.
    path = missions.write("tree: thesis\nwaypoints: [{x: 0, y: 1, action: snapshot}]\n")
    with pytest.raises(InputError, match=r"waypoints\[0\]\.action.*no node that does 'snapshot'"):
        load_mission(path)
    path = missions.write("tree: thesis\nwaypoints: [{x: 0, y: 1, heading: 10}]\n")
    with pytest.raises(InputError, match=r"waypoints\[0\]\.heading"):
        load_mission(path)


@pytest.mark.slow
def test_a_mission_faces_waits_and_snaps_at_the_waypoints_that_ask(missions):
    result, run = missions.run("waypoints: [[0, 1], {x: 1, y: 1, heading: 180, wait: 3, action: snapshot, "
                               "name: corner}, {x: 1, y: 0}]\n")
    assert result.arrived and result.collisions == 0 and result.last_command == "STOP", result.reason
    names = sorted(p.rsplit("/", 1)[-1] for p in result.snapshots)
    assert names == ["corner.json", "corner.png"]
    info = json.loads((missions.folder / "snaps" / "corner.json").read_text())
    assert abs(((info["pose"]["heading"] - 180.0) + 180.0) % 360.0 - 180.0) <= 2.0  # faced 180 deg first
    reached = [e.t for e in run.record.events if e.kind == "waypoint_reached"]
    snap = next(e.t for e in run.record.events if e.kind == wa.WAYPOINT_ACTION)
    assert snap - reached[0] > 3.0 and snap == reached[1]  # the wait before the snapshot, popped after it
    # The rover stood still through the wait: only STOP sent between arriving and facing, and after.
    stood = [c for t, c, _ in run.rig.sim.rover.commands if snap - 3.0 < t < snap]
    assert set(stood) <= {Command.STOP}
