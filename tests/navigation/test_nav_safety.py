"""Unknown is not free, on the aroa tree: an exception, a stale pose, a silent link, a blind or
silent camera each end in STOP sent to the rover, tick by tick against the mocks."""

from __future__ import annotations

import itertools
from pathlib import Path

import py_trees
import pytest

from aroa_bt.behaviours import detours, following, sensing
from aroa_bt.drivers.rover import Command, LinkHealth, Pose
from aroa_bt.app.mission import Mission
from aroa_bt.core.params import Params
from aroa_bt.perception.depth_camera import CameraHealth
from aroa_bt.core.record import OBSTACLE_STOP, RECOVERY, SIDE_CHOSEN
from aroa_bt.app.rig import Rig
from aroa_bt.app.runner import Run
from aroa_bt.testing import ManualClock, MockRover, ScriptedObstacles, blackboard_get, make_context
from aroa_bt.app.tree import resolve_tree
from aroa_bt.core.waypoints import Waypoint
from aroa_bt.testing.kit import Kit, S, make_kit, node, run, sense, written

STOP, FWD, BACK = Command.STOP, Command.FORWARD, Command.BACKWARD


def wide_kit(params: Params | None = None) -> Kit:
    """The kit with a scripted camera whose scans carry the wide view the map is built from."""
    py_trees.blackboard.Blackboard.clear()
    params = params or Params()
    clock = ManualClock()
    rover, obstacles = MockRover(clock), ScriptedObstacles(clock, params)
    return Kit(clock, rover, obstacles, make_context(clock, rover, obstacles, params))


def driving(kit: Kit, route=((0.0, 3.0),)) -> Kit:
    kit.load("aroa", route=list(route))
    kit.tick()
    assert kit.rover.last[0] == FWD
    return kit


def test_stale_pose_stops(kit):
    driving(kit)
    for _ in range(15):  # 0.5 s without telemetry: still trusted
        kit.tick(report=False)
    assert kit.rover.last[0] == FWD
    for _ in range(2):
        kit.tick(report=False)
    assert kit.rover.last[0] == STOP
    assert any(e.startswith("stop: pose stale: no telemetry for") for e in kit.events())
    for _ in range(30):  # held: STOP again every resend period, nothing else
        kit.tick(report=False)
    after = kit.rover.commands[kit.rover.commands.index(STOP):]
    assert set(after) == {STOP} and len(after) >= 3


def test_silent_link_stops(kit):
    driving(kit)
    kit.rover.link = LinkHealth(False, "no telemetry for 0.6 s")
    kit.tick()
    assert kit.rover.last[0] == STOP and "stop: rover link: no telemetry for 0.6 s" in kit.events()
    for _ in range(40):
        kit.tick()
    after = kit.rover.commands[kit.rover.commands.index(STOP):]
    assert set(after) == {STOP} and len(after) >= 3


def test_silent_camera_stops(kit):
    driving(kit)
    for _ in range(16):
        kit.tick(clear=False)
    assert kit.rover.last[0] == STOP and any("camera silent for" in e for e in kit.events())
    for _ in range(30):
        kit.tick(clear=False)
    assert set(kit.rover.commands[kit.rover.commands.index(STOP):]) == {STOP}


def test_camera_fault_stops(kit):
    driving(kit)
    kit.obstacles.camera = CameraHealth(False, "3 frames dropped")
    kit.tick()
    assert kit.rover.last[0] == STOP and "stop: camera: 3 frames dropped" in kit.events()


def flicker(kit: Kit, seconds: float, every: int) -> None:
    """A camera with no valid depth that gives one good frame every ``every`` ticks."""
    for k in range(int(seconds * 30)):
        ok = k % every == every - 1
        kit.obstacles.camera = CameraHealth(True) if ok else CameraHealth(False, f"frame {k} has no valid depth")
        if kit.tick() != S.RUNNING:
            return


def test_a_hold_that_flickers_is_one_hold_and_ends_the_mission_safely(kit):
    """Facing a wall nearer than the camera's minimum range, a good frame now and then cleared the
    hold for a tick and started its clock again: the rover sat there until the time limit."""
    driving(kit)
    flicker(kit, Params().hold_timeout + 1.0, every=15)
    reason = blackboard_get("/abort_reason")
    assert reason.startswith("held stopped for 10 s: camera:") and kit.rover.last[0] == STOP


def test_safe_for_the_hold_clear_time_starts_the_holds_clock_again(kit):
    p = Params()
    driving(kit)
    for _ in range(3):
        flicker(kit, p.hold_timeout - 2.0, every=10 ** 6)  # held, never clear
        kit.obstacles.camera = CameraHealth(True)
        for _ in range(int((p.hold_clear_time + 0.2) * 30)):
            kit.tick()
    assert not written("/abort_reason") or not blackboard_get("/abort_reason")
    assert kit.rover.last[0] == FWD  # each hold shorter than hold_timeout: it drives on


def blind_until_done(kit, seconds=90.0):
    """Blind frames every tick until the tree ends; the mock rover backs up as it is asked to."""
    statuses = []
    for _ in range(int(seconds * 30)):
        kit.clock.advance(1 / 30)
        last = kit.rover.last
        pose = kit.rover.pose
        if last is not None and last[0] == BACK:
            pose = Pose(pose.x, pose.y - last[1] / 30, pose.heading)
        kit.rover.report(pose)
        kit.obstacles.set([], valid_fraction=0.05)
        kit.root.tick_once()
        statuses.append(kit.root.status)
        if len(statuses) == 1:
            assert kit.rover.last[0] == STOP  # the first blind tick
        if statuses[-1] != S.RUNNING:
            break
    return statuses


def test_blind_camera_stops_at_once_and_never_drives_forward_blind():
    kit = driving(wide_kit())
    blind_until_done(kit, seconds=10.0)
    assert FWD not in kit.rover.commands[1:]
    # STOP, then (after recovery_wait) backing up along the way it came, then STOP.
    assert [c for c, _ in itertools.groupby(kit.rover.commands[1:])][:2] == [STOP, BACK]
    first_back = next(t for t, c, _ in kit.rover.sent if c == BACK)
    assert first_back - kit.rover.sent[1][0] >= Params().recovery_wait - 0.05


def test_blind_hold_ends_in_recovery_then_a_safe_failure():
    kit = driving(wide_kit())
    statuses = blind_until_done(kit)
    assert kit.rover.pose.y < 2.0 and statuses[-1] != S.SUCCESS  # not at the waypoint: never "done"
    assert statuses[-1] == S.FAILURE and kit.rover.last[0] == STOP
    assert len(kit.events(RECOVERY)) == Params().max_recoveries
    assert blackboard_get("/abort_reason").startswith("cannot go on: still blocked after 3 recoveries")
    assert kit.clock.now() < 80.0


def test_blind_camera_that_sees_again_never_drives_forward_within_the_hysteresis():
    kit = driving(wide_kit())
    for _ in range(5):
        kit.clock.advance(1 / 30)
        kit.rover.report()
        kit.obstacles.set([], valid_fraction=0.05)
        kit.root.tick_once()
    assert kit.rover.last[0] == STOP
    for _ in range(int(Params().blind_clear_time * 30) - 1):
        kit.tick()
        assert kit.rover.last[0] != FWD


def test_a_short_blind_spell_resumes_without_backing_up():
    kit = driving(wide_kit())
    for _ in range(5):
        kit.clock.advance(1 / 30)
        kit.rover.report()
        kit.obstacles.set([], valid_fraction=0.05)
        kit.root.tick_once()
    for _ in range(int((Params().recovery_wait + Params().blind_clear_time) * 30) + 10):
        kit.tick()
    assert BACK not in kit.rover.commands and kit.rover.last[0] == FWD


def test_blind_frames_do_not_reset_an_avoidance_under_way():
    """A blind frame while watching an obstacle: the aroa tree goes on watching (one stop, one
    side chosen); the thesis's tree holds and starts the avoidance again from scratch."""
    def frames(tree):
        kit = wide_kit()
        kit.load(tree, route=[(0.0, 2.0)])
        kit.tick()
        for i in range(120):
            kit.clock.advance(1 / 30)
            kit.rover.report()
            if i in (20, 21):
                kit.obstacles.set([], valid_fraction=0.05)
            else:
                kit.obstacles.box(offset=0.0, width=0.3, forward=0.9)
            kit.root.tick_once()
        return kit

    aroa = frames("aroa")
    assert len(aroa.events(OBSTACLE_STOP)) == 1 and len(aroa.events(SIDE_CHOSEN)) == 1
    assert not any(e.startswith("stop: camera blind") for e in aroa.events())
    thesis = frames("thesis")
    assert any(e.startswith("stop: camera blind") for e in thesis.events())
    assert len(thesis.events(OBSTACLE_STOP)) == 2  # restarted after the hold


def _run_with(params=Params(), raise_in=None, at=1.0):
    clock = ManualClock()

    class Rover(MockRover):
        def telemetry(self):
            return self.report()

    rover = Rover(clock)
    obstacles = ScriptedObstacles(clock, params)
    clock.on_advance(lambda t0, t1: obstacles.clear())
    mission = Mission(file=Path("test.yaml"), name="test", tree=resolve_tree("aroa"),
                      waypoints=(Waypoint(0.0, 3.0),), start=Pose(0, 0, 0), rover={"driver": "mock"},
                      camera={"driver": "mock"}, world=None, params=params)
    return Run(mission, Rig(clock, rover, obstacles)), rover


@pytest.mark.parametrize("leaf", [following.SpeedLimit, following.ForwardClear, sensing.UpdateMap, detours.PathBlocked])
def test_exception_in_a_navigation_leaf_ends_in_stop(monkeypatch, leaf):
    original = leaf.update

    def update(self):
        if self.ctx.clock.now() >= 1.0:
            raise RuntimeError(f"{leaf.__name__} broke")
        return original(self)

    monkeypatch.setattr(leaf, "update", update)
    run_, rover = _run_with(Params(time_limit=5.0, pose_freeze_timeout=10.0))
    result = run_.execute()
    assert result.error and not result.arrived and result.reason == f"error: RuntimeError: {leaf.__name__} broke"
    assert FWD in rover.commands and rover.last[0] == STOP and result.last_command == "STOP"


# ---------------------------------------------------------------------------------- found wanting
def test_obstacle_in_a_scan_without_a_wide_view_stops_the_rover(kit):
    kit.load("aroa", route=[(0.0, 2.0)])
    kit.tick()
    for _ in range(10):
        kit.clock.advance(1 / 30)
        kit.rover.report()
        kit.obstacles.box(offset=0.0, width=0.3, forward=0.9)
        kit.root.tick_once()
    assert kit.rover.last[0] == STOP


def test_cruise_only_where_the_map_has_seen_the_way_free(kit):
    kit.rover.report()
    sense(kit)
    kit.map_at()  # nothing seen yet: every cell unknown
    from aroa_bt.testing import blackboard_set
    from aroa_bt.core.route import Route

    blackboard_set("/route", Route.of([(0.0, 3.0)]))
    b = node(kit, following.SpeedLimit)
    assert run(b) == S.SUCCESS and blackboard_get("/speed") == Params().forward_speed
