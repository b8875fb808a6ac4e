"""Home: the track and the way back, GoHome tick by tick, the bad inputs, and missions on the
simulator that turn for home on a low battery and after a failure."""

from __future__ import annotations

import math

import py_trees
import pytest

from aroa_bt.app.mission import load_mission
from aroa_bt.behaviours.homing import GoHome, RecordTrack
from aroa_bt.core.battery import CRITICAL, LOW, OK, Battery
from aroa_bt.core.errors import InputError
from aroa_bt.core.home import HOME, PLAN, RETRACE, STOP, Home, extended, simplified, way_home
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.drivers.rover import Pose
from aroa_bt.testing import blackboard_get, blackboard_set
from aroa_bt.testing.kit import node, run

S = py_trees.common.Status


def test_the_track_keeps_a_point_a_step_and_drops_the_loops_it_closes():
    track = ()
    for i in range(11):  # out along y to 2.5 m
        track = extended(track, 0.0, i * 0.25, 0.2)
    assert len(track) == 11
    for x, y in [(0.25, 2.5), (0.5, 2.5), (0.5, 2.25), (0.25, 2.25), (0.05, 2.27)]:  # a loop back to (0, 2.25)
        track = extended(track, x, y, 0.2)
    assert track[-1] == (0.0, 2.25) and len(track) == 10
    assert extended(track, 0.05, 2.25, 0.2) == track  # within a step of the last point


def test_simplified_keeps_the_corners_only():
    pts = [(0.0, y / 10) for y in range(11)] + [(x / 10, 1.0) for x in range(1, 11)]
    assert simplified(pts, 0.05) == [(0.0, 0.0), (0.0, 1.0), (1.0, 1.0)]


def test_the_way_home_retraces_the_track_or_goes_straight():
    track = ((0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 2.0))
    retrace = way_home(Home(0.0, 0.0, RETRACE), track, (1.0, 2.0), 0.05, 0.1)
    assert [(w.x, w.y, w.inserted) for w in retrace] == [(1.0, 1.0, True), (0.0, 1.0, True), (0.0, 0.0, False)]
    assert retrace[-1].name == "home"
    assert way_home(Home(0.5, 0.0, PLAN), track, (1.0, 2.0), 0.05, 0.1) == (Waypoint(0.5, 0.0),)


def _go_home(kit, home: Home | None, **bb):
    kit.ctx.home = home
    b = GoHome("GoHome", kit.ctx)
    b.setup_ports({"route": "/route", "pose": "/pose", "track": "/track", "battery": "/battery",
                   "abort_reason": "/abort_reason", "unsafe_reason": "/unsafe_reason", "route_out": "/route",
                   "abort_reason_out": "/abort_reason", "homing": "/homing"})
    blackboard_set("/route", Route.patrolling((Waypoint(0.0, 3.0), Waypoint(1.0, 3.0)), laps=None))
    blackboard_set("/pose", Pose(0.0, 2.0, 0.0))
    blackboard_set("/track", ((0.0, 0.0), (0.0, 2.0)))
    for k, v in bb.items():
        blackboard_set(f"/{k}", v)
    return b


def test_a_low_battery_turns_the_route_for_home_once(kit):
    b = _go_home(kit, Home(0.0, 0.0), battery=Battery(LOW, 13.9, 13.9, "battery low: x"))
    assert run(b) == S.SUCCESS
    route = blackboard_get("/route")
    assert [(w.x, w.y) for w in route] == [(0.0, 0.0)] and not route.patrol
    assert blackboard_get("/homing") == "battery low: x" and kit.events("homing")
    blackboard_set("/route", Route())
    assert run(b) == S.SUCCESS and len(blackboard_get("/route")) == 0  # not again
    assert len(kit.events("homing")) == 1


def test_the_operator_asking_turns_the_route_for_home(kit):
    b = _go_home(kit, Home(0.0, 0.0), battery=Battery(OK, 15.0), asked=False)
    b.setup_ports({"route": "/route", "pose": "/pose", "track": "/track", "battery": "/battery",
                   "abort_reason": "/abort_reason", "unsafe_reason": "/unsafe_reason", "route_out": "/route",
                   "abort_reason_out": "/abort_reason", "homing": "/homing", "asked": "/asked"})
    assert run(b) == S.SUCCESS and blackboard_get("/homing") == ""
    blackboard_set("/asked", True)
    assert run(b) == S.SUCCESS and blackboard_get("/homing") == "the operator asked"
    assert [(w.x, w.y) for w in blackboard_get("/route")] == [(0.0, 0.0)]


def test_a_failure_goes_home_only_when_the_mission_says_so(kit):
    b = _go_home(kit, Home(0.0, 0.0, on_failure=STOP), abort_reason="no way", battery=Battery(OK, 15.0))
    assert run(b) == S.SUCCESS and blackboard_get("/abort_reason") == "no way" and blackboard_get("/homing") == ""
    b = _go_home(kit, Home(0.0, 0.0, on_failure=HOME), abort_reason="no way", battery=Battery(OK, 15.0))
    assert run(b) == S.SUCCESS and blackboard_get("/abort_reason") == "" and blackboard_get("/homing") == "no way"
    # Given up again on the way home: the reason stays, and MissionNotAborted ends the mission.
    blackboard_set("/abort_reason", "no way home")
    assert run(b) == S.SUCCESS and blackboard_get("/abort_reason") == "no way home"


@pytest.mark.parametrize("why", ["critical", "unsafe", "no home"])
def test_no_way_home_when_it_would_not_be_safe(kit, why):
    bb = {"abort_reason": "given up", "battery": Battery(CRITICAL if why == "critical" else OK, 13.0)}
    if why == "unsafe":
        bb["unsafe_reason"] = "pose not updating"
    b = _go_home(kit, None if why == "no home" else Home(0.0, 0.0, on_failure=HOME), **bb)
    assert run(b) == S.SUCCESS and blackboard_get("/abort_reason") == "given up"
    assert not blackboard_get("/homing") and len(blackboard_get("/route")) == 2


def test_record_track_follows_the_pose(kit):
    b = node(kit, RecordTrack)
    for y in (0.0, 0.1, 0.25, math.nan, 0.5):
        blackboard_set("/pose", Pose(0.0, y, 0.0))
        run(b)
    assert blackboard_get("/track") == ((0.0, 0.0), (0.0, 0.25), (0.0, 0.5))


def test_home_defaults_to_the_start(missions):
    m = load_mission(missions.write("waypoints: [[0, 1]]\nstart: {x: 1, y: 2, heading: 0}\n"))
    assert m.home == Home(1.0, 2.0, RETRACE, STOP)
    m = load_mission(missions.write("waypoints: [[0, 1]]\nhome: {x: 3, via: plan}\non_failure: home\n"))
    assert m.home == Home(3.0, 0.0, PLAN, HOME)


@pytest.mark.parametrize("body, key, words", [
    ("on_failure: land\n", "on_failure", "expected stop or home"),
    ("home: {via: fly}\n", "home.via", "expected retrace"),
    ("home: {x: .inf}\n", "home.x", "expected a number"),
    ("home: {z: 1}\n", "home.z", "unknown key"),
    ("home: [0, 0]\n", "home", "expected a mapping"),
])
def test_bad_home_names_the_file_and_the_key(missions, body, key, words):
    path = missions.write("waypoints: [[0, 1]]\n" + body)
    with pytest.raises(InputError) as e:
        load_mission(path)
    assert str(path) in str(e.value) and f"{key}:" in str(e.value) and words in str(e.value), str(e.value)


def _distance_home(run, home=(0.0, 0.0)) -> float:
    tp = run.rig.sim.true_pose
    return math.hypot(tp.x - home[0], tp.y - home[1])


@pytest.mark.slow
def test_a_battery_draining_mid_mission_sends_the_rover_home(missions):
    # 14.3 V at the start, 1 V a minute: low (14 V) some 18 s in, beyond the filter and the hold at 28 s.
    result, run = missions.run("waypoints: [[0, 3], [1, 3], [1, 0], [0, 3]]\nrepeat: forever\n",
                               world="obstacles: []\nbattery: {start: 14.3, drain: 1.0, noise: 0.05}\n")
    assert not result.arrived and result.collisions == 0 and result.last_command == "STOP"
    assert result.reason.startswith("failed safely: battery low: ") and result.reason.endswith("; back home")
    assert result.home["reached"] and result.battery["level"] == LOW
    assert _distance_home(run) < 0.3


@pytest.mark.slow
@pytest.mark.parametrize("via", [RETRACE, PLAN])
def test_a_failure_then_home(missions, via):
    # The second waypoint lies inside a box: with unreachable: fail the mission is given up there.
    result, run = missions.run(f"waypoints: [[1, 1], [0, 3]]\non_failure: home\nhome: {{via: {via}}}\n"
                               "params: {unreachable: fail}\n",
                               world="obstacles:\n  - {type: box, center: [0.0, 3.0], size: [0.6, 0.6], height: 0.3}\n")
    assert not result.arrived and result.collisions == 0 and result.last_command == "STOP"
    assert "unreachable" in result.home["why"] and result.home["reached"], result.reason
    assert result.reason.endswith("; back home") and _distance_home(run) < 0.3


@pytest.mark.slow
def test_on_failure_stop_stays_where_it_gave_up(missions):
    result, run = missions.run("waypoints: [[1, 1], [0, 3]]\nparams: {unreachable: fail}\n",
                               world="obstacles:\n  - {type: box, center: [0.0, 3.0], size: [0.6, 0.6], height: 0.3}\n")
    assert not result.arrived and result.home is None and "unreachable" in result.reason
    assert _distance_home(run) > 1.0  # it gave up by (1, 1), 1.4 m from home


@pytest.mark.slow
def test_the_operators_go_home_brings_the_rover_back(missions):
    def home_after_the_first_waypoint(run):
        if len(run.route.reached) >= 1:
            run.operator.go_home()

    result, run = missions.run("waypoints: [[0, 2], [1, 2], [1, 0]]\nrepeat: forever\n",
                               every_tick=home_after_the_first_waypoint)
    assert result.reason == "failed safely: the operator asked; back home" and result.home["reached"]
    assert _distance_home(run) < 0.3 and result.next_waypoint == 1 and result.collisions == 0
