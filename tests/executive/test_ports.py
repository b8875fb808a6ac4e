"""The behaviours' port reads and writes give py_trees' own answers: values, defaults, no data,
wrong types, remapped keys and XML constants (they take a faster path than py_trees does)."""

from __future__ import annotations

import py_trees
import pytest
from py_trees.blackboard import Blackboard
from py_trees.ports import BehaviourWithPorts, NoDataAvailable

from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.testing import ManualClock, MockRover, ScriptedObstacles, make_context


class Probe(AroaBehaviour):
    INPUT_PORTS = {"distance": port(float, "a number"),
                   "either": port(int | str, "a union", required=False),
                   "items": port(list[int], "a generic", required=False),
                   "declared": port(float, "with a declared default", required=False, default=2.5)}
    OUTPUT_PORTS = {"out": port(float, "a number out", required=False),
                    "listed": port(list[int], "a generic out", required=False)}

    def update(self) -> Status:
        return Status.SUCCESS


def probe(remap: dict[str, str] | None = None) -> Probe:
    clock = ManualClock()
    node = Probe("probe", make_context(clock, MockRover(clock), ScriptedObstacles(clock)))
    node.setup_ports(port_remappings=remap or {})
    return node


def both(node: Probe, port_name: str, default=None):
    """What this node's get_input answers, and what py_trees' own answers (value or exception type)."""
    out = []
    for read in (node.get_input, lambda n, d: BehaviourWithPorts.get_input(node, n, d)):
        try:
            out.append(("value", read(port_name, default)))
        except Exception as e:  # the kind of error is what must agree
            out.append(("raised", type(e)))
    return out


@pytest.fixture(autouse=True)
def clean_blackboard():
    Blackboard.clear()
    yield
    Blackboard.clear()


@pytest.mark.parametrize("value", [1.5, "text", 3, [1, 2], None])
@pytest.mark.parametrize("port_name", ["distance", "either", "items", "declared"])
def test_reads_agree_with_py_trees(port_name, value):
    node = probe({"distance": "/d", "either": "e", "items": "/i"})
    key = node._get_blackboard_key(port_name)
    if value is not None:
        Blackboard.set(key, value)
    a, b = both(node, port_name)
    assert a == b
    a, b = both(node, port_name, default=9.0)
    assert a == b


def test_a_wrong_type_is_refused_as_py_trees_refuses_it():
    node = probe({"distance": "/d"})
    Blackboard.set("/d", "far")
    with pytest.raises(TypeError):
        node.get_input("distance")
    with pytest.raises(TypeError):
        node._set_output("out", "far")
    with pytest.raises(TypeError):
        node._set_output("listed", ["a"])
    with pytest.raises(KeyError):
        node.get_input("nothing")


def test_no_data_reads_as_none_and_raises_through_get_input():
    node = probe()
    assert node.read("distance") is None
    with pytest.raises(NoDataAvailable):
        node.get_input("distance")
    assert node.read("declared") == 2.5
    assert node.get_input("declared", default=4.0) == 4.0  # the caller's default first


def test_constants_and_writes_land_where_py_trees_puts_them():
    node = probe({"distance": "__const_0__DOT__75", "out": "/o"})  # how the XML parser passes 0.75
    assert node.get_input("distance") == 0.75
    node._set_output("out", 1.25)
    assert Blackboard.get("/o") == 1.25
    node._set_output("listed", [1, 2])
    assert BehaviourWithPorts.get_last_output(node, "listed") == [1, 2]


def test_with_the_activity_stream_on_reads_and_writes_are_recorded():
    node = probe({"distance": "/d", "out": "/o"})
    Blackboard.enable_activity_stream(100)
    try:
        Blackboard.set("/d", 1.0)
        assert node.get_input("distance") == 1.0
        node._set_output("out", 2.0)
        node._set_output("out", 3.0)
        kinds = {(item.key, item.activity_type) for item in Blackboard.activity_stream.data}
        assert ("/d", py_trees.blackboard.ActivityType.READ.value) in kinds
        assert ("/o", py_trees.blackboard.ActivityType.INITIALISED.value) in kinds
        assert ("/o", py_trees.blackboard.ActivityType.WRITE.value) in kinds
    finally:
        Blackboard.disable_activity_stream()
