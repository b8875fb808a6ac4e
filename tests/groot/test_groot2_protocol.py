"""The Groot2 replies and the blackboard's JSON, without sockets; the tick-side status tracking."""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import numpy as np
import py_trees
import pytest

from aroa_bt.core.clock import ManualClock
from aroa_bt.drivers.rover import Pose
from aroa_bt.app.groot import model, protocol
from aroa_bt.app.groot.blackboard import dump, jsonable
from aroa_bt.app.groot.tracker import StatusTracker
from aroa_bt.testing import ScriptedObstacles

from shapes import py_trees_tree

Status = py_trees.common.Status


def source(**over) -> protocol.Source:
    calls = []
    s = protocol.Source(tree_id=bytes(range(16)), tree_xml=b"<root/>", status=lambda: b"\x01\x00\x02",
                        blackboards=lambda names: (calls.append(names), b"\xc0")[1],
                        start_recording=lambda: 1234, stop_recording=lambda: calls.append("stop"),
                        transitions=lambda: b"")
    for k, v in over.items():
        setattr(s, k, v)
    s.calls = calls
    return s


def test_reply_header_echoes_type_and_unique_id_and_carries_the_tree_id() -> None:
    reply = protocol.answer([protocol.request_header(protocol.FULLTREE, 0xDEADBEEF, protocol=7)], source())
    assert reply[0] == b"\x02T\xef\xbe\xad\xde" + bytes(range(16)) and reply[1] == b"<root/>"


def test_blackboard_names_are_split_on_semicolons() -> None:
    src = source()
    protocol.answer([protocol.request_header(protocol.BLACKBOARD, 1), b"Main;Avoid"], src)
    assert src.calls == [["Main", "Avoid"]]


def test_recording_start_answers_the_start_time_and_stop_answers_the_header_only() -> None:
    src = source()
    assert protocol.answer([protocol.request_header(protocol.TOGGLE_RECORDING, 1), b"start"], src)[1] == b"1234"
    assert len(protocol.answer([protocol.request_header(protocol.TOGGLE_RECORDING, 1), b"stop"], src)) == 1
    assert src.calls == ["stop"]


def test_a_breakpoint_is_refused_the_tick_never_waits() -> None:
    reply = protocol.answer([protocol.request_header(protocol.HOOK_INSERT, 1), b'{"uid": 1}'], source())
    assert reply == protocol.error(protocol.NO_BREAKPOINTS)


def test_transition_layout() -> None:
    assert protocol.transition(0x010203040506, 0x0708, 2) == bytes.fromhex("060504030201" "0807" "02")


def test_tracker_reports_changes_and_shows_idle_after_a_result_as_10_plus_it(tmp_path: Path) -> None:
    root, file = py_trees_tree(tmp_path)
    tree = model.from_file(root, file)
    tracker = StatusTracker(tree)
    assert tracker.step() == []
    root.tick_once()
    changes = dict(tracker.step())
    assert changes[1] == 1 and changes[2] == 2 and changes[4] == 3 and 11 not in changes
    assert changes[5] == changes[6] == 1  # the SubTree node shows its subtree's root
    assert tracker.step() == []
    root.stop(Status.INVALID)
    assert set(dict(tracker.step()).values()) == {0}
    shown = tracker.status_buffer()
    codes = {int.from_bytes(shown[i:i + 2], "little"): shown[i + 2] for i in range(0, len(shown), 3)}
    assert codes[1] == 11 and codes[2] == 12 and codes[4] == 13 and codes[11] == 0


def test_a_tree_that_does_not_match_its_file_is_refused(tmp_path: Path) -> None:
    root, file = py_trees_tree(tmp_path)
    other = tmp_path / "other.xml"
    other.write_text(file.read_text().replace('name="a1"', 'name="zz"'))
    with pytest.raises(ValueError, match="does not match"):
        model.from_file(root, other)


def test_a_tree_built_in_code_is_numbered_depth_first() -> None:
    root = py_trees.composites.Sequence("Top", memory=False, children=[
        py_trees.behaviours.Success("a"), py_trees.decorators.Inverter("inv", py_trees.behaviours.Failure("b"))])
    tree = model.from_behaviours(root)
    assert [(uid, n.name) for uid, n in tree.nodes()] == [(1, "Top"), (2, "a"), (3, "inv"), (4, "b")]
    assert '<Sequence name="Top" _uid="1">' in tree.xml and '<Decorator ID="Success"' not in tree.xml


def test_blackboard_values_become_json_with_arrays_summarised() -> None:
    scan = ScriptedObstacles(ManualClock()).box(0.0, 0.3, 1.2)
    value = jsonable({"pose": Pose(1.0, 2.0, 30.0), "scan": scan, "big": np.arange(1000.0), "nan": math.nan,
                      "small": np.array([1, 2, 3])})
    json.dumps(value)  # JSON, all of it
    assert value["pose"] == {"__type": "Pose", "x": 1.0, "y": 2.0, "heading": 30.0}
    assert value["scan"]["__type"] == "ObstacleScan"
    assert value["big"] == {"__type": "ndarray", "shape": [1000], "dtype": "float64", "min": 0.0, "max": 999.0}
    assert value["small"] == [1, 2, 3] and value["nan"] == "nan"


def test_blackboard_dump_takes_the_keys_of_one_namespace() -> None:
    storage = {"/pose": 1, "/route": 2, "/Avoid/turn_side": "LEFT", "/Avoid/Inner/x": 3}
    assert dump(storage, "/") == {"pose": 1, "route": 2}
    assert dump(storage, "/Avoid") == {"turn_side": "LEFT"}
    assert dump(storage, "/Follow") is None


def test_the_tick_never_waits_on_a_busy_groot2(tmp_path: Path) -> None:
    """The server thread stuck in an answer: the tick's updates go on, and see the new statuses."""
    zmq = pytest.importorskip("zmq", reason="pyzmq is not installed (the groot2 extra)")
    from types import SimpleNamespace

    from aroa_bt.app.groot.publisher import Groot2View

    root, file = py_trees_tree(tmp_path)
    run = SimpleNamespace(root=root, mission=SimpleNamespace(tree=file), clock=ManualClock())
    view = Groot2View(0)
    view.start(run)
    stuck, release = threading.Event(), threading.Event()

    def busy(names: list[str]) -> bytes:
        stuck.set()
        release.wait()
        return b"\xc0"

    view._source.blackboards = busy
    ctx = zmq.Context()
    sock = ctx.socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, 5000)
    sock.connect(view.address)
    try:
        sock.send_multipart([protocol.request_header(protocol.BLACKBOARD, 1), b"Main"])
        assert stuck.wait(5)
        ticking = threading.Thread(target=lambda: [(root.tick_once(), view.update(run)) for _ in range(50)])
        ticking.start()
        ticking.join(timeout=10)
        assert not ticking.is_alive(), "the tick waited on the Groot2 server"
        release.set()
        sock.recv_multipart()
        sock.send_multipart([protocol.request_header(protocol.STATUS, 2)])
        assert sock.recv_multipart()[1][2] == 1  # the root RUNNING: what the ticks left
    finally:
        release.set()
        view.close()
        ctx.destroy(linger=0)


def test_tree_nodes_model_declares_every_node_groot2_cannot_know_with_its_kind(tmp_path: Path) -> None:
    import xml.etree.ElementTree as ET

    from aroa_bt.testing import MockRover, make_context
    from aroa_bt.app.tree import aroa_nodes, load_tree, resolve_tree

    clock = ManualClock()
    file = resolve_tree("aroa")
    root = load_tree(file, make_context(clock, MockRover(clock), ScriptedObstacles(clock)))
    doc = ET.fromstring(model.from_file(root, file).xml)
    used = {e.tag for bt in doc.findall("BehaviorTree") for e in bt.iter() if "_uid" in e.attrib} - {"SubTree"}
    declared = {e.attrib["ID"]: e.tag for e in doc.find("TreeNodesModel")}
    # BehaviorTree.CPP's own nodes need no model, but for Timeout: the project's reads its clock
    # and takes `duration` in seconds where BehaviorTree.CPP's takes `msec`.
    assert set(declared) == (used - model.BTCPP_BUILTINS) | ({"Timeout"} & used)
    assert declared["Selector"] == "Control" and declared["SuccessIsRunning"] == "Decorator"
    nodes = aroa_nodes()
    for tag, kind in declared.items():
        if tag in nodes:
            assert kind == getattr(nodes[tag], "KIND", "Action"), tag
    leaf = next(e for e in doc.find("TreeNodesModel") if e.attrib["ID"] == "SenseRover")
    assert {p.attrib["name"] for p in leaf} >= {"pose", "telemetry"}  # its ports, for Groot2's editor


def test_a_small_tree_declares_only_its_own_nodes(tmp_path: Path) -> None:
    root, file = py_trees_tree(tmp_path)
    xml = model.from_file(root, file).xml
    assert xml.split("<TreeNodesModel>")[1].split()[:3] == ['<Action', 'ID="A"/>', '<Action']
    assert "SenseRover" not in xml
