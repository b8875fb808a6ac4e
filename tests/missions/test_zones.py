"""Zones: every bad polygon, the geometry, the planner's keepout mask, each zone node tick by
tick, and missions on the simulator past a keepout zone (never entered, the true footprint at
every tick), out of one it starts in, and through a slow zone (the true speed within its limit)."""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest

from aroa_bt.app.mission import load_mission
from aroa_bt.behaviours.zones import WAY_OUT, KeepoutClear, LeaveKeepout, SlowZoneLimit
from aroa_bt.core.errors import InputError
from aroa_bt.core.params import Params
from aroa_bt.core.route import Route
from aroa_bt.core.zones import KEEPOUT, SLOW, Zone, polygons_overlap, zones_from
from aroa_bt.drivers.rover import Pose
from aroa_bt.perception.keepout import Keepout, footprint
from aroa_bt.perception.planner import Planner, inflation_radius
from aroa_bt.testing import blackboard_get, blackboard_set
from aroa_bt.testing.kit import node, run

S = py_trees.common.Status
SQUARE = "[[1, 1], [2, 1], [2, 2], [1, 2]]"


@pytest.mark.parametrize("zone, key, words", [
    ("{type: keepout, polygon: [[0, 0], [1, 0]]}", "zones[0].polygon", "at least 3 points"),
    ("{type: keepout, polygon: [[0, 0], [1, 0], [0, 0]]}", "zones[0].polygon", "at least 3 points"),
    ("{type: keepout, polygon: [[0, 0], [1, 1], [1, 0], [0, 1]]}", "zones[0].polygon", "cross"),
    ("{type: keepout, polygon: [[0, 0], [2, 0], [1, 0], [1, 1]]}", "zones[0].polygon", "cross"),
    ("{type: keepout, polygon: [[0, 0], [1, 0], [2, 0]]}", "zones[0].polygon", "cross"),
    ("{type: keepout, polygon: [[0, 0], [1, .nan], [1, 1]]}", "zones[0].polygon[1]", "two numbers"),
    ("{type: keepout, polygon: [[0, 0], [1, .inf], [1, 1]]}", "zones[0].polygon[1]", "two numbers"),
    ("{type: keepout, polygon: [[0, 0], [1, 0, 2], [1, 1]]}", "zones[0].polygon[1]", "two numbers"),
    ("{type: nogo, polygon: " + SQUARE + "}", "zones[0].type", "expected keepout or slow, got 'nogo'"),
    ("{polygon: " + SQUARE + "}", "zones[0].type", "expected keepout or slow"),
    ("{type: slow, polygon: " + SQUARE + "}", "zones[0].speed", "missing"),
    ("{type: slow, polygon: " + SQUARE + ", speed: 0}", "zones[0].speed", ">= 0.01"),
    ("{type: keepout, polygon: " + SQUARE + ", speed: 0.1}", "zones[0].speed", "no speed"),
    ("{type: keepout, polygon: " + SQUARE + ", color: red}", "zones[0].color", "unknown key"),
    ("{type: keepout, polygon: {x: 1}}", "zones[0].polygon", "a list"),
])
def test_a_bad_zone_names_the_file_and_the_key(missions, zone, key, words):
    path = missions.write(f"waypoints: [[0, 3]]\nzones: [{zone}]\n")
    with pytest.raises(InputError) as e:
        load_mission(path)
    assert str(path) in str(e.value) and f"{key}:" in str(e.value) and words in str(e.value), str(e.value)


def test_zones_must_be_a_list(missions):
    with pytest.raises(InputError, match=r"zones: expected a list"):
        load_mission(missions.write("waypoints: [[0, 3]]\nzones: {type: keepout}\n"))


def test_a_waypoint_or_home_inside_a_keepout_zone_is_bad_input(missions):
    with pytest.raises(InputError, match=r"waypoints\[1\]: \(1.5, 1.5\) is inside the keepout zone zones\[0\]"):
        load_mission(missions.write(f"waypoints: [[0, 3], [1.5, 1.5]]\nzones: [{{type: keepout, polygon: {SQUARE}}}]\n"))
    with pytest.raises(InputError, match=r"home: \(1.2, 1.2\) is inside the keepout zone"):
        load_mission(missions.write(f"waypoints: [[0, 3]]\nhome: {{x: 1.2, y: 1.2}}\n"
                                    f"zones: [{{type: keepout, polygon: {SQUARE}}}]\n"))
    # Inside a slow zone is fine, and so is a start in a keepout zone: the rover leaves it.
    m = load_mission(missions.write(f"waypoints: [[1.5, 1.9]]\nstart: {{x: 1.5, y: 1.2}}\nzones: ["
                                    f"{{type: slow, polygon: {SQUARE}, speed: 0.05}}, "
                                    f"{{type: keepout, polygon: [[1, 1.1], [2, 1.1], [1.5, 1.4]]}}]\n"))
    assert [z.type for z in m.zones] == [SLOW, KEEPOUT] and m.zones[0].speed == 0.05


def test_a_waypoint_too_near_a_keepout_zone_to_turn_at_is_bad_input(missions):
    """Arrived within the waypoint radius, the rover turns in place for the next leg: its turning
    circle (0.23 m) must not reach a keepout zone."""
    with pytest.raises(InputError, match=r"waypoints\[1\]: \(1.5, 0.8\) is 0.20 m from the keepout zone zones\[0\] \(keepout\): "
                                         r"the rover turning in place there would sweep into it"):
        load_mission(missions.write(f"waypoints: [[0, 3], [1.5, 0.8]]\nzones: [{{type: keepout, polygon: {SQUARE}}}]\n"))
    load_mission(missions.write(f"waypoints: [[0, 3], [1.5, 0.6]]\nzones: [{{type: keepout, polygon: {SQUARE}}}]\n"))


def test_a_closed_polygon_drops_its_repeated_point():
    (z,) = zones_from([{"type": "keepout", "polygon": [[0, 0], [1, 0], [1, 1], [0, 0]]}], "m.yaml")
    assert z.polygon == ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0))


def test_the_geometry():
    z = Zone(KEEPOUT, ((1.0, 1.0), (2.0, 1.0), (2.0, 2.0), (1.0, 2.0)))
    assert z.contains(1.5, 1.5) and z.contains(1.0, 1.5) and not z.contains(0.99, 1.5)
    assert z.boundary_distance(0.5, 1.5) == pytest.approx(0.5) and z.reaches(0.5, 1.5, 0.5)
    # The shortest way out goes off the nearest edge.
    x, y = z.way_out(1.9, 1.4, 0.3)
    assert (x, y) == pytest.approx((2.3, 1.4))
    assert polygons_overlap(((0.0, 0.0), (1.5, 0.0), (1.5, 1.5)), z.polygon)
    assert not polygons_overlap(((0.0, 0.0), (0.9, 0.0), (0.9, 0.9)), z.polygon)
    assert polygons_overlap(((1.2, 1.2), (1.3, 1.2), (1.3, 1.3)), z.polygon)  # wholly inside


def _mapped(kit, pose=Pose(0.0, 0.0, 0.0)):
    m = kit.map_at(pose)
    return m


def test_the_keepout_mask_covers_every_cell_reaching_into_the_grown_zone(kit):
    m = _mapped(kit)
    z = Zone(KEEPOUT, ((0.5, 0.5), (1.0, 0.5), (1.0, 1.2), (0.5, 1.2)))
    keepout = Keepout([z], kit.ctx.params)
    mask = keepout.mask(m, 0.0, 0.0)
    margin, h = kit.ctx.params.zone_margin, m.resolution / 2
    for iy in range(m.shape[0]):
        for ix in range(m.shape[1]):
            cx, cy = m.center_of(iy, ix)
            # A cell whose square reaches within the margin must be masked (nearest point of the square).
            d = max(z.boundary_distance(cx, cy) - h * math.sqrt(2), 0.0) if not z.contains(cx, cy) else 0.0
            if d <= margin:
                assert mask[iy, ix], (cx, cy, d)
    assert not mask[m.cell_of(0.0, 0.0)] and mask.sum() < 0.05 * mask.size
    # The zone the rover stands in does not count (it is leaving it).
    assert keepout.mask(m, 0.7, 0.7) is None


def test_the_planner_never_plans_into_the_keepout_mask(kit):
    m = _mapped(kit)
    z = Zone(KEEPOUT, ((-0.4, 0.8), (0.4, 0.8), (0.4, 1.4), (-0.4, 1.4)))
    mask = Keepout([z], kit.ctx.params).mask(m, 0.0, 0.0)
    assert Planner(m, kit.ctx.params).plan((0.0, 0.0), (0.0, 2.0)).points == ((0.0, 2.0),)  # straight through
    plan = Planner(m, kit.ctx.params, mask).plan((0.0, 0.0), (0.0, 2.0))
    legs = list(zip(((0.0, 0.0),) + plan.points, plan.points))
    r = inflation_radius(kit.ctx.params)
    for a, b in legs:
        for t in np.linspace(0.0, 1.0, 200):
            x, y = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
            assert not z.reaches(x, y, r + kit.ctx.params.zone_margin - m.resolution), (x, y)
    # No way at all once the zone closes the room off: None, not a way through it.
    wall = Zone(KEEPOUT, ((-3.0, 0.8), (3.0, 0.8), (3.0, 1.4), (-3.0, 1.4)))
    assert Planner(m, kit.ctx.params, Keepout([wall], kit.ctx.params).mask(m, 0.0, 0.0)).plan((0.0, 0.0), (0.0, 2.0)) is None


def _zone_kit(kit, zones):
    kit.ctx.zones = tuple(zones)
    kit.ctx.keepout = Keepout(zones, kit.ctx.params)


def test_leave_keepout_puts_the_shortest_way_out_first_once(kit):
    z = Zone(KEEPOUT, ((-0.5, -0.3), (0.8, -0.3), (0.8, 0.4), (-0.5, 0.4)))
    _zone_kit(kit, [z])
    b = LeaveKeepout("LeaveKeepout", kit.ctx)
    b.setup_ports({"pose": "/pose", "route": "/route", "route_out": "/route"})
    blackboard_set("/pose", Pose(0.0, 0.0, 0.0))
    blackboard_set("/route", Route.of([(0.0, 2.0)]))
    assert run(b) == S.SUCCESS
    front = blackboard_get("/route").front
    assert front.name == WAY_OUT and front.inserted and front.x == pytest.approx(0.0)
    assert front.y < -0.3 - kit.ctx.keepout.near() - kit.ctx.params.waypoint_radius  # down: 0.3 m to the edge
    assert run(b) == S.FAILURE and len(blackboard_get("/route")) == 2  # once
    blackboard_set("/pose", Pose(0.0, -1.0, 0.0))
    blackboard_set("/route", Route.of([(0.0, 2.0)]))
    assert run(b) == S.FAILURE  # outside: nothing to do


def test_keepout_clear_stops_the_footprint_short_of_a_zone(kit):
    z = Zone(KEEPOUT, ((-0.5, 0.8), (0.5, 0.8), (0.5, 1.2), (-0.5, 1.2)))
    _zone_kit(kit, [z])
    b = node(kit, KeepoutClear)
    blackboard_set("/route", Route.of([(0.0, 3.0)]))
    # The front at y + 0.15 and the stop distance of 0.45 ahead: clear until the edge is nearer.
    blackboard_set("/pose", Pose(0.0, 0.1, 0.0))
    assert run(b) == S.SUCCESS
    blackboard_set("/pose", Pose(0.0, 0.25, 0.0))
    assert run(b) == S.FAILURE and "zones[0]" in b.feedback_message
    blackboard_set("/pose", Pose(0.0, 0.25, 90.0))  # facing away along x: clear
    assert run(b) == S.SUCCESS


def test_slow_zone_limit_holds_the_speed_in_and_just_before_the_zone(kit):
    z = Zone(SLOW, ((-1.0, 1.0), (1.0, 1.0), (1.0, 2.0), (-1.0, 2.0)), speed=0.05)
    _zone_kit(kit, [z])
    b = SlowZoneLimit("SlowZone", kit.ctx)
    b.setup_ports({"pose": "/pose", "speed": "/speed", "speed_out": "/speed"})
    for y, want in ((0.0, 0.15), (0.6, 0.05), (1.5, 0.05), (2.5, 0.15)):
        blackboard_set("/speed", 0.15)
        blackboard_set("/pose", Pose(0.0, y, 0.0))
        assert run(b) == S.SUCCESS and blackboard_get("/speed") == want, y
    blackboard_set("/speed", 0.03)
    blackboard_set("/pose", Pose(0.0, 1.5, 0.0))
    assert run(b) == S.SUCCESS and blackboard_get("/speed") == 0.03  # slower already: kept


def _watch_footprint(zone: Zone, params: Params):
    """every_tick: the true footprint's overlap with ``zone`` at every tick."""
    hits = []

    def check(run):
        tp = run.rig.sim.true_pose
        if polygons_overlap(footprint(tp, params), zone.polygon):
            hits.append((run.clock.now(), tp))
    return hits, check


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_a_route_past_a_keepout_zone_never_enters_it(missions, seed):
    poly = [[-0.4, 1.1], [0.4, 1.1], [0.4, 1.9], [-0.4, 1.9]]
    zone = Zone(KEEPOUT, tuple(map(tuple, poly)))
    hits, check = _watch_footprint(zone, Params())
    result, run = missions.run(f"waypoints: [[0, 3], [0, 0]]\nzones: [{{type: keepout, polygon: {poly}}}]\n",
                               seed=seed, every_tick=check)
    assert result.arrived and result.collisions == 0, result.reason
    assert hits == []
    assert result.inserted_waypoints  # it went round


@pytest.mark.slow
def test_a_start_inside_a_keepout_zone_leaves_by_the_shortest_way(missions):
    poly = [[-0.5, -0.3], [0.8, -0.3], [0.8, 0.4], [-0.5, 0.4]]
    zone = Zone(KEEPOUT, tuple(map(tuple, poly)))
    out_at = []

    def check(run):
        tp = run.rig.sim.true_pose
        if not out_at and not polygons_overlap(footprint(tp, Params()), zone.polygon):
            out_at.append((run.clock.now(), tp))
        elif out_at and polygons_overlap(footprint(tp, Params()), zone.polygon):
            out_at.append(("back in", tp))

    result, run = missions.run(f"waypoints: [[0, 2]]\nzones: [{{type: keepout, polygon: {poly}}}]\n",
                               every_tick=check)
    assert result.arrived and result.collisions == 0, result.reason
    assert len(out_at) == 1, out_at  # out once, never back in
    t, tp = out_at[0]
    # Out across the nearest edge (y = -0.3, 0.3 m away), not the far ones.
    assert tp.y < -0.3 and abs(tp.x) < 0.1
    leave = next(e.text for e in run.record.events if e.kind == "zone")
    assert leave.startswith("in keepout zones[0] (keepout): out by (0.00, -0.")


@pytest.mark.slow
def test_the_true_speed_in_a_slow_zone_is_within_its_limit(missions):
    poly = [[-1, 1.0], [1, 1.0], [1, 2.0], [-1, 2.0]]
    zone = Zone(SLOW, tuple(map(tuple, poly)), speed=0.05)
    samples, last = [], []

    def check(run):
        t, tp = run.clock.now(), run.rig.sim.true_pose
        if last:
            t0, p0 = last[0]
            v = math.hypot(tp.x - p0.x, tp.y - p0.y) / (t - t0)
            samples.append((zone.contains(tp.x, tp.y), v))
        last[:] = [(t, tp)]

    result, run = missions.run(f"waypoints: [[0, 3]]\nzones: [{{type: slow, polygon: {poly}, speed: 0.05}}]\n",
                               every_tick=check)
    assert result.arrived, result.reason
    inside = [v for within, v in samples if within]
    outside = [v for within, v in samples if not within]
    assert len(inside) > 300  # 1 m at 0.05 m/s: some 20 s of ticks
    assert max(inside) <= 0.05 * 1.05, max(inside)  # the simulator's wheel noise: a few per cent
    assert max(outside) > 0.12  # it cruised outside


def test_the_terminal_map_and_the_plot_draw_the_zones(missions, tmp_path):
    from aroa_bt.app.plot import plot_run
    from aroa_bt.app.view import map_lines

    poly = [[-0.4, 1.1], [0.4, 1.1], [0.4, 1.9], [-0.4, 1.9]]
    slow = [[-1, 2.2], [1, 2.2], [1, 2.6], [-1, 2.6]]
    result, run = missions.run(f"waypoints: [[0, 3]]\nzones: [{{type: keepout, polygon: {poly}}}, "
                               f"{{type: slow, polygon: {slow}, speed: 0.1}}]\nparams: {{time_limit: 2}}\n")
    snap = run.take_snapshot()
    text = "\n".join(line.plain for line in map_lines(snap, run.params, 40, 20, 0.1, run.mission.zones))
    assert text.count("x") >= 20 and text.count("~") >= 20
    assert "x" not in "\n".join(line.plain for line in map_lines(snap, run.params, 40, 20, 0.1))
    plot_run(run, result, tmp_path / "p.png")
    import cv2

    img = cv2.imread(str(tmp_path / "p.png"))
    keepout = np.all(np.abs(img.astype(int) - (60, 60, 220)) < 20, axis=2)
    assert keepout.sum() > 200  # its outline, in the keepout colour


@pytest.mark.slow
def test_the_recording_holds_the_zones_and_home(missions, tmp_path):
    import json as _json

    from mcap.reader import make_reader

    from aroa_bt.cli import main

    poly = [[-0.4, 1.1], [0.4, 1.1], [0.4, 1.9]]
    path = missions.write(f"waypoints: [[1, 1]]\nhome: {{x: 0.5, y: 0}}\nzones: [{{type: keepout, polygon: {poly}}}, "
                          "{type: slow, polygon: [[2, 2], [3, 2], [3, 3]], speed: 0.1}]\nparams: {time_limit: 3}\n")
    rec = tmp_path / "run.mcap"
    main(["run", str(path), "--fast", "--view", "quiet", "--record", str(rec)])
    with rec.open("rb") as f:
        (_, _, message), = make_reader(f).iter_messages(topics=["/mission"])
    mission = _json.loads(message.data)
    assert mission["zones"] == [{"type": "keepout", "polygon": poly, "speed": None},
                                {"type": "slow", "polygon": [[2, 2], [3, 2], [3, 3]], "speed": 0.1}]
    assert mission["home"] == {"x": 0.5, "y": 0.0, "via": "retrace", "on_failure": "stop"}


@pytest.mark.parametrize("body, key", [
    ("zones: [{type: keepout, polygon: [[1, 1], [2, 1], [2, 2]]}]\n", r"zones\[0\]: .*no node for keepout zones"),
    ("zones: [{type: slow, polygon: [[1, 1], [2, 1], [2, 2]], speed: 0.1}]\n", r"zones\[0\]: .*no node for slow zones"),
    ("on_failure: home\n", r"on_failure: .*no node for going home"),
])
def test_zones_or_home_on_a_tree_without_their_nodes_are_bad_input(missions, body, key):
    # The thesis's tree keeps its own logic: it would ignore them, and drive into a keepout zone.
    with pytest.raises(InputError, match=key):
        load_mission(missions.write("tree: thesis\nwaypoints: [[0, 3]]\n" + body))
