"""World files: what loads, where moving obstacles are, and that every bad value names file and key."""

from __future__ import annotations

import math

import pytest

from aroa_bt.core.errors import InputError
from aroa_bt.drivers.sim.faults import Faults
from aroa_bt.drivers.sim.settings import PlatformSettings, SensorSettings
from aroa_bt.drivers.sim.world import Box, Cylinder, World, load_world

GOOD = """
description: two things
obstacles:
  - {type: box, center: [0, 1], size: [0.3, 0.2], height: 0.4, yaw: 30}
  - type: cylinder
    center: [1, 2]
    radius: 0.15
    height: 1.7
    base: 0.1
    motion: {waypoints: [[1, 0], [0, 0]], speed: 0.5, start: 2}
faults:
  encoder_glitch: {rate: 0.05}
  pose_freeze_after_turn: {turn: 2}
  telemetry_dropout: {start: 5, duration: 2}
  camera_drop: {rate: 0.1}
  camera_blind: {start: 8, duration: 3}
  link_fault: {start: 3, duration: 1, lose_commands: true}
"""


def test_a_good_world_loads(tmp_path):
    p = tmp_path / "w.yaml"
    p.write_text(GOOD)
    w = load_world(p)
    assert w.file == str(p) and w.description == "two things"
    box, cyl = w.obstacles
    assert isinstance(box, Box) and box.size == (0.3, 0.2) and box.yaw == 30 and box.base == 0
    assert isinstance(cyl, Cylinder) and cyl.radius == 0.15 and cyl.top == pytest.approx(1.8)
    f = w.faults
    assert f.encoder_glitch.rate == 0.05 and f.encoder_glitch.window.duration == math.inf
    assert f.pose_freeze_after_turn == 2
    assert f.telemetry_dropout.start == 5 and f.telemetry_dropout.duration == 2
    assert f.camera_drop.rate == 0.1
    assert f.camera_blind.active(8.0) and f.camera_blind.active(10.9) and not f.camera_blind.active(11.0)
    assert f.link_fault.lose_commands and f.link_fault.window.active(3.5)
    assert set(f.names()) == {"encoder_glitch", "pose_freeze_after_turn", "telemetry_dropout",
                              "camera_drop", "camera_blind", "link_fault"}


def test_an_empty_world_is_empty(tmp_path):
    p = tmp_path / "empty.yaml"
    p.write_text("")
    w = load_world(p)
    assert w.obstacles == () and w.faults == Faults()


def test_a_moving_obstacle_follows_its_waypoints_then_stops():
    w = World.from_mapping({"obstacles": [{"type": "cylinder", "center": [1, 2], "radius": 0.2, "height": 1.7,
                                           "motion": {"waypoints": [[1, 0], [0, 0]], "speed": 0.5, "start": 2}}]})
    ob = w.obstacles[0]
    assert ob.position(0.0) == (1, 2) and ob.position(2.0) == (1, 2)
    assert ob.position(3.0) == pytest.approx((1.0, 1.5))
    assert ob.position(6.0) == pytest.approx((1.0, 0.0))  # 2 m in 4 s: the first waypoint
    assert ob.position(7.0) == pytest.approx((0.5, 0.0))
    assert ob.position(100.0) == pytest.approx((0.0, 0.0))
    static = World.from_mapping({"obstacles": [{"type": "box", "center": [0, 1], "size": [1, 1], "height": 1}]})
    assert static.obstacles[0].position(50.0) == (0, 1) and not static.obstacles[0].moves


def test_a_world_can_be_embedded_with_a_key_prefix():
    with pytest.raises(InputError) as e:
        World.from_mapping({"obstacles": [{"type": "box", "center": [0, 1], "size": [-1, 1], "height": 1}]},
                           "mission.yaml", key_prefix="world")
    assert e.value.file == "mission.yaml" and e.value.key == "world.obstacles[0].size"


BOX = {"type": "box", "center": [0, 1], "size": [0.3, 0.2], "height": 0.4}
CYL = {"type": "cylinder", "center": [0, 1], "radius": 0.2, "height": 1.0}


def _with(template: dict, **changes) -> dict:
    d = dict(template)
    for k, v in changes.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v
    return d


BAD = [
    ({"obstacle": []}, "obstacle"),
    ({"obstacles": {"type": "box"}}, "obstacles"),
    ({"obstacles": ["box"]}, "obstacles[0]"),
    ({"obstacles": [BOX, BOX, _with(BOX, type="sphere")]}, "obstacles[2].type"),
    ({"obstacles": [_with(BOX, type=None)]}, "obstacles[0].type"),
    ({"obstacles": [_with(BOX, center=None)]}, "obstacles[0].center"),
    ({"obstacles": [_with(BOX, center=[1, 2, 3])]}, "obstacles[0].center"),
    ({"obstacles": [_with(BOX, center="here")]}, "obstacles[0].center"),
    ({"obstacles": [BOX, BOX, _with(BOX, size=[0.3, -0.2])]}, "obstacles[2].size"),
    ({"obstacles": [_with(BOX, size=0.3)]}, "obstacles[0].size"),
    ({"obstacles": [_with(BOX, size=None)]}, "obstacles[0].size"),
    ({"obstacles": [_with(BOX, height=0)]}, "obstacles[0].height"),
    ({"obstacles": [_with(BOX, height="tall")]}, "obstacles[0].height"),
    ({"obstacles": [_with(BOX, height=True)]}, "obstacles[0].height"),
    ({"obstacles": [_with(BOX, base=-0.1)]}, "obstacles[0].base"),
    ({"obstacles": [_with(BOX, yaw="north")]}, "obstacles[0].yaw"),
    ({"obstacles": [_with(BOX, radius=0.2)]}, "obstacles[0].radius"),
    ({"obstacles": [_with(BOX, colour="red")]}, "obstacles[0].colour"),
    ({"obstacles": [_with(CYL, radius=-0.2)]}, "obstacles[0].radius"),
    ({"obstacles": [_with(CYL, radius=None)]}, "obstacles[0].radius"),
    ({"obstacles": [_with(CYL, size=[1, 1])]}, "obstacles[0].size"),
    ({"obstacles": [_with(CYL, motion=[1, 2])]}, "obstacles[0].motion"),
    ({"obstacles": [_with(CYL, motion={"waypoints": [], "speed": 1})]}, "obstacles[0].motion.waypoints"),
    ({"obstacles": [_with(CYL, motion={"waypoints": [[0, 1], [2]], "speed": 1})]},
     "obstacles[0].motion.waypoints[1]"),
    ({"obstacles": [_with(CYL, motion={"waypoints": [[0, 1]], "speed": -1})]}, "obstacles[0].motion.speed"),
    ({"obstacles": [_with(CYL, motion={"waypoints": [[0, 1]]})]}, "obstacles[0].motion.speed"),
    ({"obstacles": [_with(CYL, motion={"waypoints": [[0, 1]], "speed": 1, "start": -2})]},
     "obstacles[0].motion.start"),
    ({"obstacles": [_with(CYL, motion={"waypoints": [[0, 1]], "speed": 1, "when": 2})]},
     "obstacles[0].motion.when"),
    ({"faults": {"gremlins": {}}}, "faults.gremlins"),
    ({"faults": ["camera_drop"]}, "faults"),
    ({"faults": {"camera_drop": {"rate": 1.5}}}, "faults.camera_drop.rate"),
    ({"faults": {"camera_drop": {}}}, "faults.camera_drop.rate"),
    ({"faults": {"encoder_glitch": {"rate": "often"}}}, "faults.encoder_glitch.rate"),
    ({"faults": {"encoder_glitch": {"rate": 0.1, "often": 1}}}, "faults.encoder_glitch.often"),
    ({"faults": {"pose_freeze_after_turn": {"turn": 0}}}, "faults.pose_freeze_after_turn.turn"),
    ({"faults": {"pose_freeze_after_turn": {"turn": 1.5}}}, "faults.pose_freeze_after_turn.turn"),
    ({"faults": {"telemetry_dropout": {"start": 1, "duration": -1}}}, "faults.telemetry_dropout.duration"),
    ({"faults": {"camera_blind": {"start": "soon"}}}, "faults.camera_blind.start"),
    ({"faults": {"link_fault": {"start": 1, "lose_commands": "yes"}}}, "faults.link_fault.lose_commands"),
    ({"faults": {"link_fault": 3}}, "faults.link_fault"),
    ({"description": 7}, "description"),
    # Sensors and platform.
    ({"sensors": {"ir": "yes"}}, "sensors.ir"),
    ({"sensors": {"flying_pixels": 1}}, "sensors.flying_pixels"),
    ({"sensors": {"false_positive_rate": 1.2}}, "sensors.false_positive_rate"),
    ({"sensors": {"false_positive_rate": -0.1}}, "sensors.false_positive_rate"),
    ({"sensors": {"depth_noise": -1}}, "sensors.depth_noise"),
    ({"sensors": {"lidar": True}}, "sensors.lidar"),
    ({"sensors": [1]}, "sensors"),
    ({"platform": {"contact": "bounce"}}, "platform.contact"),
    ({"platform": {"turn_slip": 0.9}}, "platform.turn_slip"),
    ({"platform": {"turn_slip": "some"}}, "platform.turn_slip"),
    ({"platform": {"wheels": 6}}, "platform.wheels"),
    # Numbers a simulation cannot use.
    ({"obstacles": [_with(BOX, center=[1e308, 1])]}, "obstacles[0].center"),
    ({"obstacles": [_with(BOX, center=[0, -2e4])]}, "obstacles[0].center"),
    ({"obstacles": [_with(BOX, size=[1e300, 1])]}, "obstacles[0].size"),
    ({"obstacles": [_with(BOX, height=1e308)]}, "obstacles[0].height"),
    ({"obstacles": [_with(BOX, base=1e9)]}, "obstacles[0].base"),
    ({"obstacles": [_with(BOX, yaw=1e308)]}, "obstacles[0].yaw"),
    ({"obstacles": [_with(CYL, radius=1e308)]}, "obstacles[0].radius"),
    ({"obstacles": [_with(CYL, motion={"waypoints": [[1e308, 0]], "speed": 1})]}, "obstacles[0].motion.waypoints[0]"),
    ({"obstacles": [_with(CYL, motion={"waypoints": [[0, 1]], "speed": 1e308})]}, "obstacles[0].motion.speed"),
    ({"obstacles": [_with(CYL, motion={"waypoints": [[0, 1]], "speed": 1, "start": 1e308})]},
     "obstacles[0].motion.start"),
    ({"faults": {"camera_blind": {"start": 1e308}}}, "faults.camera_blind.start"),
    ({"faults": {"telemetry_dropout": {"start": 1, "duration": 1e308}}}, "faults.telemetry_dropout.duration"),
]


@pytest.mark.parametrize("data,key", BAD, ids=[k for _, k in BAD])
def test_every_bad_value_names_the_file_and_the_key(data, key):
    with pytest.raises(InputError) as e:
        World.from_mapping(data, "worlds/bad.yaml")
    err = e.value
    assert err.file == "worlds/bad.yaml"
    assert err.key == key
    assert "expected" in err.detail
    assert str(err).startswith(f"worlds/bad.yaml: {key}: ")


def test_the_message_says_what_was_expected():
    with pytest.raises(InputError) as e:
        World.from_mapping({"obstacles": [BOX, BOX, _with(BOX, size=[0.3, -0.2])]}, "w.yaml")
    assert "two positive numbers in m" in str(e.value) and "-0.2" in str(e.value)
    with pytest.raises(InputError) as e:
        World.from_mapping({"obstacles": [_with(BOX, type="sphere")]}, "w.yaml")
    assert "box or cylinder" in str(e.value) and "sphere" in str(e.value)


def test_unreadable_and_invalid_files_name_the_file(tmp_path):
    missing = tmp_path / "nope.yaml"
    with pytest.raises(InputError) as e:
        load_world(missing)
    assert e.value.file == str(missing) and "cannot read" in str(e.value)
    bad = tmp_path / "bad.yaml"
    bad.write_text("obstacles: [ {type: box\n")
    with pytest.raises(InputError) as e:
        load_world(bad)
    assert e.value.file == str(bad) and "YAML" in str(e.value)
    top = tmp_path / "list.yaml"
    top.write_text("- 1\n- 2\n")
    with pytest.raises(InputError) as e:
        load_world(top)
    assert e.value.file == str(top) and e.value.key is None and "mapping" in str(e.value)


def test_sensors_and_platform_default_to_the_real_rover_and_a_world_sets_each(tmp_path):
    w = World.from_mapping({})
    assert w.sensors == SensorSettings() and w.platform == PlatformSettings()
    assert w.sensors.false_positive_rate >= 0.012 and w.sensors.flying_pixels and w.sensors.ir
    assert w.sensors.depth_noise == 1.0 and w.platform.contact == "stop" and w.platform.turn_slip > 0
    p = tmp_path / "w.yaml"
    p.write_text("sensors: {false_positive_rate: 0.05, flying_pixels: false, depth_noise: 0.5, ir: false}\n"
                 "platform: {turn_slip: 0, contact: pass}\n")
    w = load_world(p)
    assert w.sensors == SensorSettings(0.05, False, 0.5, False)
    assert w.platform == PlatformSettings(0.0, "pass")


def test_a_number_that_cannot_be_simulated_is_an_error_at_load(tmp_path):
    p = tmp_path / "far.yaml"
    p.write_text("obstacles:\n  - {type: box, center: [1.0e+308, 1], size: [0.3, 0.2], height: 0.4}\n")
    with pytest.raises(InputError) as e:
        load_world(p)
    assert e.value.file == str(p) and e.value.key == "obstacles[0].center"
    assert "10000" in str(e.value) and "1e+308" in str(e.value)
    # The limits themselves are fine.
    w = World.from_mapping({"obstacles": [_with(BOX, center=[-1e4, 1e4], size=[1e4, 1e4])]})
    assert w.obstacles[0].center == (-1e4, 1e4)
