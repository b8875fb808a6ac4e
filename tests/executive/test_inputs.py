"""Bad input names the file, the key (or line or node) and what was expected; exit 2; nothing runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from aroa_bt.cli import main
from aroa_bt.core.errors import InputError
from aroa_bt.app.mission import load_mission
from aroa_bt.testing import ManualClock, MockRover, ScriptedObstacles, make_context
from aroa_bt.app.tree import load_tree

ROOT = Path(__file__).resolve().parents[2]


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def check(path: Path, match: str) -> None:
    with pytest.raises(InputError, match=match):
        load_mission(path)
    assert main(["run", str(path), "--fast", "--view", "quiet"]) == 2


@pytest.mark.parametrize("text, match", [
    ("tree: aroa\nwaypoints: [[0, 1]\n", r"m.yaml: line 3, column 1: not valid YAML"),
    ("tree: aroa\nwaypoint: [[0, 1]]\n", r"m.yaml: waypoint: unknown key; expected one of: name, description, tree"),
    ("waypoints: [[0, 'a']]\n", r"m.yaml: waypoints\[0\]: expected two numbers \[x, y\] in m"),
    ("waypoints: []\n", r"m.yaml: waypoints: expected a non-empty list"),
    ("waypoints: [[0, 1]]\nstart: {x: 0, heading: 400}\n", r"m.yaml: start.heading: expected a number <= 180"),
    ("waypoints: [[0, 1]]\nrover: {driver: roboclaw}\n", r"m.yaml: rover.driver: expected one of sim, arduino, got 'roboclaw'"),
    ("waypoints: [[0, 1]]\nrover: {driver: arduino}\ncamera: {driver: kinect2}\n", r"m.yaml: rover.port: missing"),
    ("waypoints: [[0, 1]]\nrover: {driver: [sim]}\n", r"m.yaml: rover.driver: expected one of sim, arduino, got \['sim'\]"),
    ("waypoints: [[0, 1]]\nrover: {driver: arduino, port: 5}\n", r"m.yaml: rover.port: expected text, got 5"),
    ("waypoints: [[0, 1]]\nrover: {driver: arduino, port: /dev/ttyUSB0}\ncamera: {driver: replay, source: f, loop: 'no'}\n",
     r"m.yaml: camera.loop: expected true or false, got 'no'"),
    ("waypoints: [[0, 1]]\nrover: {driver: arduino, port: /dev/ttyUSB0}\ncamera: {driver: replay, source: f, depth_scale: abc}\n",
     r"m.yaml: camera.depth_scale: expected a number in m per unit, got 'abc'"),
    ("waypoints: [[0, 1]]\nparams: {near_threshold: -1}\n", r"m.yaml: params.near_threshold: expected >= 0 m, got -1"),
    ("waypoints: [[0, 1]]\ntree: nosuch\n", r"m.yaml: tree: no tree 'nosuch' .*expected a packaged tree \(aroa, gauss"),
    ("waypoints: [[0, 1]]\nrover: {driver: arduino, port: /dev/ttyUSB0}\ncamera: {driver: replay}\n",
     r"m.yaml: camera.source: missing; expected the folder or file of recorded depth frames"),
    ("waypoints: [[0, 1]]\nworld: missing.yaml\n", r"m.yaml: world: world file not found"),
])
def test_bad_mission(tmp_path, text, match):
    check(write(tmp_path, "m.yaml", text), match)


def test_waypoints_file_with_a_bad_line(tmp_path):
    write(tmp_path, "route.txt", "0 2\n1 two\n")
    check(write(tmp_path, "m.yaml", "waypoints_file: route.txt\n"),
          r"route.txt: line 2: expected two numbers `x y` in metres, got '1 two'")


def test_bad_world(tmp_path):
    write(tmp_path, "w.yaml", "obstacles:\n  - {type: box, center: [0, 1], size: [0.3, -0.2], height: 0.3}\n")
    check(write(tmp_path, "m.yaml", "waypoints: [[0, 1]]\nworld: w.yaml\n"),
          r"w.yaml: obstacles\[0\].size: expected (two )?(a )?positive number")


def test_unknown_behaviour_in_a_tree(tmp_path):
    write(tmp_path, "t.xml", """<root BTCPP_format="4" main_tree_to_execute="T">
  <BehaviorTree ID="T"><Sequence><SenseRover pose="{pose}"/><FlyAway name="Up"/></Sequence></BehaviorTree>
</root>""")
    check(write(tmp_path, "m.yaml", "waypoints: [[0, 1]]\ntree: t.xml\n"),
          r't.xml: <FlyAway name="Up">: unknown node \(AROA nodes: .*ChooseSide')


@pytest.mark.parametrize("xml, match", [
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><Sequence></BehaviorTree></root>', r"t.xml: line 1, column \d+: malformed XML"),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><HeadingAligned pose="{pose}" goal="{goal}" tolerance="3"/></BehaviorTree></root>',
     r't.xml: <HeadingAligned> tolerance=: no such port \(ports of HeadingAligned: abreast, goal, .*pose'),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><HeadingAligned pose="{pose" goal="{goal}"/></BehaviorTree></root>',
     r't.xml: <HeadingAligned> pose="{pose": expected a blackboard reference such as {pose}'),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><HeadingAligned pose="north" goal="{goal}"/></BehaviorTree></root>',
     r't.xml: <HeadingAligned> pose="north": expected a Pose value or a blackboard reference such as {pose}'),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><NextWaypoint name="N" goal="3"/></BehaviorTree></root>',
     r't.xml: <NextWaypoint name="N"> goal="3": an output port takes a blackboard reference'),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><Sequence memory="maybe"><StopRover/></Sequence></BehaviorTree></root>',
     r't.xml: <Sequence> memory="maybe": expected true or false'),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><Sequence memroy="false"><StopRover/></Sequence></BehaviorTree></root>',
     r't.xml: <Sequence> memroy=: no such attribute \(expected: memory, name\)'),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><StopRover name="S"><HoldStop/></StopRover></BehaviorTree></root>',
     r't.xml: <StopRover name="S">: StopRover is a leaf: it takes no children, found 1'),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><Inverter><StopRover/><HoldStop/></Inverter></BehaviorTree></root>',
     r't.xml: <Inverter>: a decorator takes exactly one child, found 2'),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><Sequence><SubTree ID="U"/></Sequence></BehaviorTree>'
     '<BehaviorTree ID="U"><SubTree ID="T"/></BehaviorTree></root>',
     r't.xml: <SubTree ID="T">: a subtree that contains itself: T -> U -> T'),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><SubTree ID="Nope"/></BehaviorTree></root>',
     r't.xml: <SubTree ID="Nope">: no BehaviorTree with that ID \(defined: T\)'),
    ('<root main_tree_to_execute="X"><BehaviorTree ID="T"><StopRover/></BehaviorTree></root>',
     r't.xml: main_tree_to_execute="X": no BehaviorTree with that ID'),
    ('<root main_tree_to_execute="T"><BehaviorTree ID="T"><Timeout duration="-1"><StopRover/></Timeout></BehaviorTree></root>',
     r"t.xml: cannot build the tree: .*duration must be > 0 s"),
])
def test_bad_tree(tmp_path, xml, match):
    tree = write(tmp_path, "t.xml", xml)
    clock = ManualClock()
    ctx = make_context(clock, MockRover(clock), ScriptedObstacles(clock))
    with pytest.raises(InputError, match=match):
        load_tree(tree, ctx)
    assert main(["tree", "show", str(tree)]) == 2


def test_every_packaged_mission_loads():
    missions = sorted((ROOT / "missions").glob("*.yaml"))
    assert len(missions) >= 9
    for m in missions:
        load_mission(m)
