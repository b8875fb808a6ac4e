"""Each AROA behaviour alone, ticked against the mocks: every outcome and what it sent."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest
import py_trees

from aroa_bt.behaviours import avoidance, path, safety, sensing
from aroa_bt.behaviours.acting import Actuate
from aroa_bt.behaviours.timing import Timeout
from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.testing import blackboard_get, blackboard_set
from aroa_bt.testing.maps import centred_map
from aroa_bt.app.tree import aroa_nodes, groot_models
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.testing.kit import acting, make_kit, node, run, sense

S = py_trees.common.Status


def test_sense_rover_publishes_telemetry(kit):
    b = node(kit, sensing.SenseRover)
    assert run(b) == S.SUCCESS and b.feedback_message == "no telemetry yet"
    kit.rover.report(Pose(0.1, 0.2, 3.0))
    assert run(b) == S.SUCCESS and blackboard_get("/pose") == Pose(0.1, 0.2, 3.0)


def test_sense_obstacles_publishes_the_scan(kit):
    b = node(kit, sensing.SenseObstacles)
    assert run(b) == S.SUCCESS
    scan = kit.obstacles.box(0.0, 0.2, 1.0)
    run(b)
    assert blackboard_get("/scan") is scan


def test_waypoint_conditions(kit):
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    blackboard_set("/goal", Waypoint(0.02, 0.02))
    assert run(node(kit, path.WaypointReached)) == S.SUCCESS
    blackboard_set("/goal", Waypoint(0.05, 0.05))  # 0.07 m: beyond the radius
    assert run(node(kit, path.WaypointReached)) == S.FAILURE
    blackboard_set("/goal", Waypoint(0.0, 0.2))
    assert run(node(kit, path.WaypointReached)) == S.FAILURE
    assert run(node(kit, path.HeadingAligned)) == S.SUCCESS
    blackboard_set("/goal", Waypoint(0.1, 1.0))  # 5.7 deg right
    assert run(node(kit, path.HeadingAligned)) == S.FAILURE


def test_abreast_the_waypoint_is_reached_where_the_rover_passes_it_not_the_radius_short(kit):
    blackboard_set("/abreast", True)
    blackboard_set("/goal", Waypoint(0.0, 1.0))
    for y, reached in ((0.95, False), (0.97, False), (0.999, False), (1.0, True), (1.01, True), (0.94, False)):
        blackboard_set("/pose", Pose(0.0, y, 0.0))  # facing +y, the goal ahead until y = 1
        assert (run(node(kit, path.WaypointReached)) == S.SUCCESS) is reached, y
    # Within the radius and beside the line, ahead: not reached, and driven straight, not turned to.
    blackboard_set("/pose", Pose(0.01, 0.97, 0.0))  # the goal 18 deg left, 0.03 m ahead
    assert run(node(kit, path.WaypointReached)) == S.FAILURE
    assert run(node(kit, path.HeadingAligned)) == S.SUCCESS
    blackboard_set("/pose", Pose(0.01, 0.97, 180.0))  # facing away: behind, so reached
    assert run(node(kit, path.WaypointReached)) == S.SUCCESS
    blackboard_set("/pose", Pose(0.01, 0.97, 0.0))
    blackboard_set("/goal", Waypoint(0.0, 1.0, inserted=True))  # a detour's corner: the radius alone
    assert run(node(kit, path.WaypointReached)) == S.SUCCESS
    assert run(node(kit, path.HeadingAligned)) == S.FAILURE
    blackboard_set("/goal", Waypoint(0.0, 1.0))
    blackboard_set("/pose", Pose(0.05, 0.90, 0.0))  # beyond the radius: turned to as before
    assert run(node(kit, path.HeadingAligned)) == S.FAILURE
    blackboard_set("/abreast", False)  # the thesis's: the radius alone
    blackboard_set("/pose", Pose(0.01, 0.97, 0.0))
    assert run(node(kit, path.WaypointReached)) == S.SUCCESS
    assert run(node(kit, path.HeadingAligned)) == S.FAILURE


def test_next_pop_and_complete(kit):
    blackboard_set("/route", Route.of([(0, 1), (1, 1)]))
    assert run(node(kit, path.NextWaypoint)) == S.SUCCESS and blackboard_get("/goal") == Waypoint(0, 1)
    assert run(node(kit, path.MissionComplete)) == S.FAILURE
    pop = path.PopWaypoint(name="Pop", context=kit.ctx)
    pop.setup_ports({"route": "/route", "route_out": "/route"})  # the in/out pair on one key, as the trees wire it
    assert run(pop) == S.SUCCESS and run(pop) == S.SUCCESS
    assert blackboard_get("/route").reached == (Waypoint(0, 1), Waypoint(1, 1))
    assert run(pop) == S.FAILURE
    assert run(node(kit, path.NextWaypoint)) == S.FAILURE
    assert run(node(kit, path.MissionComplete)) == S.SUCCESS


def test_turn_to_bearing_runs_until_done(kit):
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    blackboard_set("/goal", Waypoint(-1.0, 0.0))
    b = acting(kit, path.TurnToBearing)
    kit.rover.report()
    sense(kit)
    assert run(b) == S.RUNNING and kit.rover.last == (Command.TURN_LEFT, -90.0)
    kit.rover.report()  # taken: state TURN_LEFT
    sense(kit)
    assert run(b) == S.RUNNING and kit.rover.commands == [Command.TURN_LEFT]
    kit.rover.finish_turn()
    sense(kit)
    assert run(b) == S.SUCCESS and kit.rover.last[0] == Command.STOP  # every action ends in STOP


def test_sense_rover_counts_the_net_rotation_across_the_wrap(kit):
    b = node(kit, sensing.SenseRover)
    for heading in (170.0, 179.0, -175.0, -160.0, 175.0, 10.0):
        kit.rover.report(Pose(0.0, 0.0, heading))
        run(b)
    # +9, +6, +15, then -25 back over the wrap, then -165 the short way: 170 -> 10 is -160 net.
    assert blackboard_get("/winding") == pytest.approx(-160.0)


def test_a_turn_starts_only_once_the_rover_has_stood_still_for_turn_rest():
    """The firmware learns the gyro's bias only at rest: a mission that turns the moment the rover
    reports STOP never stands still, and the bias it drives on is the one from before the start."""
    kit = make_kit()  # turn_rest at its default
    rest = kit.ctx.params.turn_rest
    assert rest > 0
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    blackboard_set("/goal", Waypoint(-1.0, 0.0))
    b = acting(kit, path.TurnToBearing)
    kit.rover.report(state=Command.FORWARD)  # still coasting: the rest has not begun
    sense(kit)
    assert run(b) == S.RUNNING and kit.rover.last[0] == Command.STOP
    kit.clock.advance(1.0)
    kit.rover.report()  # STOP taken
    sense(kit)
    assert run(b) == S.RUNNING and kit.rover.last[0] == Command.STOP
    kit.clock.advance(rest - 0.05)
    kit.rover.report()
    sense(kit)
    assert run(b) == S.RUNNING and kit.rover.last[0] == Command.STOP
    kit.clock.advance(0.1)
    kit.rover.report()
    sense(kit)
    assert run(b) == S.RUNNING and kit.rover.last == (Command.TURN_LEFT, -90.0)


def _half_turn(kit, winding: float, goal=Waypoint(0.02, -1.0)):
    """TurnToBearing from heading 0 to a goal just right of straight behind (+178.9 deg), the
    net rotation so far ``winding``, an empty map around the rover."""
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    blackboard_set("/goal", goal)
    blackboard_set("/local_map", centred_map(kit.ctx.params, Pose(0.0, 0.0, 0.0)))
    b = acting(kit, path.TurnToBearing)
    kit.rover.report()
    sense(kit)
    blackboard_set("/winding", winding)
    assert run(b) == S.RUNNING
    return b


def test_a_half_turn_goes_the_way_that_unwinds_by_a_heading_on_that_way(kit):
    target = path.heading_error(Pose(0.0, 0.0, 0.0), Waypoint(0.02, -1.0))
    assert 178.0 < target < 180.0  # the short way is right
    b = _half_turn(kit, winding=175.0)  # half a turn right already: this one goes left
    cmd, via = kit.rover.last
    assert cmd == Command.TURN_LEFT and via == pytest.approx((target - 360.0) / 2.0)
    kit.rover.finish_turn()
    sense(kit)
    assert run(b) == S.RUNNING and kit.rover.last == (Command.TURN_LEFT, pytest.approx(target))
    kit.rover.report()  # taken
    sense(kit)
    assert run(b) == S.RUNNING
    kit.rover.finish_turn()
    sense(kit)
    assert run(b) == S.SUCCESS and kit.rover.last[0] == Command.STOP
    assert [c for c in kit.rover.commands if c != Command.STOP] == [Command.TURN_LEFT, Command.TURN_LEFT]


def test_a_half_turn_goes_the_short_way_when_that_unwinds_or_is_not_a_half_turn(kit):
    _half_turn(kit, winding=-175.0)
    assert kit.rover.last[0] == Command.TURN_RIGHT and kit.rover.last[1] == pytest.approx(178.85, abs=0.1)
    kit = make_kit(kit.ctx.params)
    _half_turn(kit, winding=175.0, goal=Waypoint(1.0, -1.0))  # +135 deg: under unwind_turn
    assert kit.rover.last == (Command.TURN_RIGHT, pytest.approx(135.0))


def test_a_half_turn_goes_the_short_way_without_room_the_long_way(kit, monkeypatch):
    # No room the long way (its first half, to the heading on that way, is blocked); the short
    # way has room (RoomToTurn found it so, and the turn checks it again at every tick).
    swept = []
    short = path.heading_error(Pose(0.0, 0.0, 0.0), Waypoint(0.02, -1.0))
    monkeypatch.setattr(path, "swept_clear", lambda planner, x, y, h, target, margin:
                        swept.append(target) or abs(target - short) < 1e-6)
    _half_turn(kit, winding=175.0)
    assert swept and swept[0] != pytest.approx(short) and kit.rover.last[0] == Command.TURN_RIGHT


def test_a_half_turn_without_the_winding_wired_goes_the_short_way_as_the_thesis(kit):
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    blackboard_set("/goal", Waypoint(0.02, -1.0))
    b = path.TurnToBearing(name="TurnToBearing", context=kit.ctx)
    b.setup_ports({p: f"/{p}" for p in ("pose", "telemetry", "sent", "goal", "command", "abort_reason")})
    act = Actuate(name="Act", child=b, context=kit.ctx)
    act.setup_ports({"command": "/command"})
    blackboard_set("/winding", 175.0)  # on the blackboard, but not this node's port
    kit.rover.report()
    sense(kit)
    assert run(act) == S.RUNNING and kit.rover.last[0] == Command.TURN_RIGHT


def test_drive_forward_resends_and_stops_when_no_longer_asked(kit):
    b = acting(kit, path.DriveForward)
    assert run(b) == S.RUNNING and kit.rover.last == (Command.FORWARD, 0.1)
    kit.clock.advance(0.49)
    run(b)
    kit.clock.advance(0.02)
    run(b)
    assert kit.rover.commands == [Command.FORWARD] * 2
    # A tick in which nothing asks for FORWARD sends STOP at once.
    act = Actuate(name="Act", child=node(kit, safety.MissionNotAborted), context=kit.ctx)
    act.setup_ports({"command": "/command"})
    run(act)
    assert kit.rover.last[0] == Command.STOP


def test_stop_and_hold(kit):
    assert run(acting(kit, path.StopRover)) == S.SUCCESS and kit.rover.commands == [Command.STOP]
    kit.clock.advance(0.5)
    h = acting(kit, safety.HoldStop)
    for _ in range(35):
        assert run(h) == S.RUNNING
        kit.clock.advance(1 / 30)
    assert kit.rover.commands == [Command.STOP] * 4  # again every resend period


def test_mission_not_aborted(kit):
    b = node(kit, safety.MissionNotAborted)
    assert run(b) == S.SUCCESS
    blackboard_set("/abort_reason", "no free direction")
    assert run(b) == S.FAILURE


def _route(kit, forward_obstacle=None):
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    blackboard_set("/route", Route.of([(0.0, 2.0)]))
    if forward_obstacle is not None:
        kit.obstacles.box(0.0, 0.3, forward_obstacle)
    else:
        kit.obstacles.clear()
    sense(kit)


def test_obstacle_ahead_while_driving_or_about_to(kit):
    _route(kit, 1.0)
    b = node(kit, avoidance.ObstacleAhead)
    # Stopped, facing the waypoint: the rover is about to drive, so it looks first.
    assert run(b) == S.SUCCESS and blackboard_get("/obstacle_distance") == pytest.approx(1.0)
    kit.ctx.link.send(Command.FORWARD)
    sense(kit)
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    assert run(b) == S.SUCCESS
    _route(kit, 2.5)  # beyond the waypoint
    assert run(b) == S.FAILURE
    # Turning: off until the rover reports the turn done.
    _route(kit, 1.0)
    kit.ctx.link.send(Command.TURN_RIGHT, 30.0)
    kit.rover.report()  # taken, turning
    sense(kit)
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    assert run(b) == S.FAILURE
    kit.rover.finish_turn()
    sense(kit)  # now facing 30 deg away from the waypoint: no drive next
    assert run(b) == S.FAILURE


def test_confirm_static_and_dynamic(kit):
    _route(kit, 1.0)
    b = node(kit, avoidance.ConfirmStatic)
    assert run(b) == S.RUNNING
    kit.clock.advance(2.0)
    _route(kit, 0.98)
    assert run(b) == S.SUCCESS and blackboard_get("/confirmed_distance") == pytest.approx(0.98)
    assert run(b) == S.RUNNING  # a new confirmation starts
    kit.clock.advance(2.0)
    _route(kit, None)
    assert run(b) == S.FAILURE


def test_confirm_static_decides_on_a_frame_taken_after_the_wait(kit):
    # A frame from before the wait's end says nothing about whether the obstacle is still there.
    _route(kit, 1.0)
    b = node(kit, avoidance.ConfirmStatic)
    assert run(b) == S.RUNNING
    kit.clock.advance(1.9)
    kit.obstacles.clear()  # the last frame before the wait ends shows it gone ...
    run(node(kit, sensing.SenseObstacles))
    kit.clock.advance(0.2)  # ... the wait is over, but no frame since
    assert run(b) == S.RUNNING and b.feedback_message == "watching"
    _route(kit, 1.0)  # a frame after the wait: still there
    assert run(b) == S.SUCCESS


def test_choose_side(kit):
    _route(kit)
    kit.obstacles.set([(-0.1, 1.2), (-0.12, 1.2), (0.1, 1.2)])
    run(node(kit, sensing.SenseObstacles))
    b = node(kit, avoidance.ChooseSide)
    assert run(b) == S.SUCCESS and blackboard_get("/turn_side") == "RIGHT"
    _route(kit)
    assert run(b) == S.FAILURE  # nothing to avoid


def test_scan_turn_steps_until_clear(kit):
    _route(kit, 0.9)
    blackboard_set("/turn_side", "LEFT")
    blackboard_set("/confirmed_distance", 0.9)
    b = acting(kit, avoidance.ScanTurn)
    kit.rover.report()
    sense(kit)
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    assert run(b) == S.RUNNING and kit.rover.last == (Command.TURN_LEFT, -10.0)
    kit.rover.finish_turn()
    blackboard_set("/pose", kit.rover.pose)
    kit.clock.advance(0.04)
    _route(kit, 0.95)  # the box a little farther than the confirmed distance: clear
    assert run(b) == S.SUCCESS


def test_insert_waypoint(kit):
    blackboard_set("/pose", Pose(1.0, 1.0, 90.0))
    blackboard_set("/confirmed_distance", 0.5)
    blackboard_set("/route", Route.of([(0.0, 2.0)]))
    assert run(node(kit, avoidance.InsertWaypoint)) == S.SUCCESS
    front = blackboard_get("/route_out").front
    assert front.inserted and (front.x, front.y) == pytest.approx((2.0, 1.0))


def test_wait_until_clear(kit):
    _route(kit, 1.0)
    b = node(kit, avoidance.WaitUntilClear)
    assert run(b) == S.RUNNING
    _route(kit, None)
    assert run(b) == S.SUCCESS


def test_timeout_reads_the_project_clock(kit):
    child = node(kit, safety.HoldStop)
    t = Timeout(name="t", child=child, context=kit.ctx, duration="1.5")
    t.setup_ports({})
    for _ in range(15):
        t.tick_once()
        assert t.status == S.RUNNING
        kit.clock.advance(0.1)
    kit.clock.advance(0.01)
    t.tick_once()
    assert t.status == S.FAILURE and child.status == S.INVALID


def test_groot_models_list_every_node_and_port():
    root = ET.fromstring(groot_models())
    models = {n.attrib["ID"]: n for n in root.find("TreeNodesModel")}
    assert set(models) == set(aroa_nodes())
    scan = models["ScanTurn"]
    assert scan.tag == "Action"
    assert {p.attrib["name"] for p in scan.findall("input_port")} == {
        "scan", "pose", "telemetry", "sent", "turn_rest", "turn_side", "confirmed_distance", "scan_step",
        "scan_max_total"}
    assert {p.attrib["name"] for p in scan.findall("output_port")} == {"command", "abort_reason"}
    assert models["IsSafe"].tag == "Condition" and models["Timeout"].tag == "Decorator"


def test_tree_show_and_dot(tmp_path, capsys):
    from aroa_bt.cli import main

    assert main(["tree", "show", "thesis", "--dot", str(tmp_path / "aroa.dot")]) == 0
    out = capsys.readouterr().out
    assert "ScanTurn" in out
    dot = (tmp_path / "aroa.dot").read_text()
    assert dot.startswith("digraph") and "ScanTurn" in dot
    assert main(["tree", "models", "--out", str(tmp_path / "m.xml")]) == 0
    assert "TreeNodesModel" in (tmp_path / "m.xml").read_text()
