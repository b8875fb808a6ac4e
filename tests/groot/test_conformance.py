"""Our Groot2 publisher against BehaviorTree.CPP's own (behaviortreepy), request by request.

The same tree shape runs in both; each request goes to both as Groot2 sends it, and the replies
must agree in framing (frame count, header: protocol id, request type, the unique id echoed, the
16-byte tree id) and in their fields.
"""

from __future__ import annotations

import re
import socket
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import pytest

bt = pytest.importorskip("behaviortreepy", reason="behaviortreepy (BehaviorTree.CPP 4) has no wheel for this machine")
zmq = pytest.importorskip("zmq", reason="pyzmq is not installed (the groot2 extra)")
msgpack = pytest.importorskip("msgpack", reason="msgpack is not installed (the groot2 extra)")
if not bt.GROOT2_AVAILABLE:
    pytest.skip("this behaviortreepy was built without Groot2Publisher", allow_module_level=True)

from aroa_bt.core.clock import ManualClock  # noqa: E402
from aroa_bt.app.groot import model, protocol  # noqa: E402
from aroa_bt.app.groot.publisher import Groot2View  # noqa: E402
from aroa_bt.app.groot.tracker import StatusTracker  # noqa: E402
from aroa_bt.testing import MockRover, ScriptedObstacles, make_context  # noqa: E402
from aroa_bt.app.tree import load_tree, packaged_trees, resolve_tree  # noqa: E402

from shapes import NESTED, SHAPE, btcpp_tree, btcpp_tree_of, free_port_pair, py_trees_tree  # noqa: E402

TIMEOUT_MS = 3000
#: The one difference of semantics, not of protocol: BehaviorTree.CPP's Inverter resets its child
#: once it has finished (to IDLE), a py_trees child keeps its status until it is ticked again.
INVERTED_CHILD = 8


class Client:
    """A REQ socket as Groot2 opens one."""

    def __init__(self, ctx, port: int) -> None:
        self.sock = ctx.socket(zmq.REQ)
        self.sock.setsockopt(zmq.RCVTIMEO, TIMEOUT_MS)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.connect(f"tcp://127.0.0.1:{port}")

    def ask(self, frames: list[bytes]) -> list[bytes]:
        self.sock.send_multipart(frames)
        return self.sock.recv_multipart()


@pytest.fixture
def pair(tmp_path: Path, request):
    """Clients of BehaviorTree.CPP's publisher and of ours, on the same tree shape (SHAPE unless given)."""
    text = getattr(request, "param", SHAPE)
    _factory, cpp_tree = btcpp_tree(text)
    cpp_port = free_port_pair()
    cpp_pub = bt.Groot2Publisher(cpp_tree, cpp_port)
    root, file = py_trees_tree(tmp_path, text)
    ours = Groot2View(0)
    run = SimpleNamespace(root=root, mission=SimpleNamespace(tree=file), clock=ManualClock())
    ours.start(run)
    ctx = zmq.Context()
    cpp, mine = Client(ctx, cpp_port), Client(ctx, ours.port)
    yield SimpleNamespace(cpp=cpp, ours=mine, cpp_tree=cpp_tree, root=root, view=ours, run=run, cpp_pub=cpp_pub)
    ours.close()
    ctx.destroy(linger=0)
    del cpp_pub


def tick_both(p) -> None:
    p.cpp_tree.tick_exactly_once()
    p.root.tick_once()
    p.view.update(p.run)


def both(p, frames: list[bytes]) -> tuple[list[bytes], list[bytes]]:
    return p.cpp.ask(frames), p.ours.ask(frames)


def assert_same_framing(cpp: list[bytes], ours: list[bytes], kind: bytes, unique_id: int) -> None:
    assert len(ours) == len(cpp), (cpp, ours)
    assert len(ours[0]) == len(cpp[0]) == 22
    for reply in (cpp, ours):
        proto, k, uid, tree_id = protocol.parse_reply_header(reply[0])
        assert (proto, k, uid, len(tree_id)) == (2, kind, unique_id, 16)


def tree_shape(xml: bytes) -> list:
    """Each BehaviorTree (ID, _fullpath) and its nodes (tag, name, _uid) depth first; SubTree: ID, _fullpath."""
    root = ET.fromstring(xml)
    assert root.tag == "root" and root.attrib == {"BTCPP_format": "4"}
    out = []
    for tree in root.findall("BehaviorTree"):
        nodes = [(e.tag, e.attrib.get("name"), e.attrib.get("ID"), e.attrib.get("_fullpath"), int(e.attrib["_uid"]))
                 for e in tree.iter() if e is not tree]
        out.append((tree.attrib["ID"], tree.attrib["_fullpath"], nodes))
    assert root.find("TreeNodesModel") is not None
    return out


def status_pairs(payload: bytes) -> list[tuple[int, int]]:
    assert len(payload) % 3 == 0
    return [(int.from_bytes(payload[i:i + 2], "little"), payload[i + 2]) for i in range(0, len(payload), 3)]


@pytest.mark.parametrize("pair", [SHAPE, NESTED], indirect=True, ids=["shape", "nested"])
def test_fulltree_has_the_same_trees_uids_and_subtree_paths(pair) -> None:
    frames = [protocol.request_header(protocol.FULLTREE, 0xA1B2C3D4)]
    cpp, ours = both(pair, frames)
    assert_same_framing(cpp, ours, protocol.FULLTREE, 0xA1B2C3D4)
    assert tree_shape(ours[1]) == tree_shape(cpp[1])
    # The same text too (no XML declaration, 4-space indentation, attribute order), but for the
    # memory attribute of py_trees' dialect.
    text = re.sub(r' memory="(true|false)"', "", ours[1].decode())
    assert text.split("<TreeNodesModel>")[0] == cpp[1].decode().split("<TreeNodesModel>")[0]


def test_status_before_and_after_ticks_and_after_halt_is_byte_identical(pair) -> None:
    frames = [protocol.request_header(protocol.STATUS, 7)]
    cpp, ours = both(pair, frames)
    assert_same_framing(cpp, ours, protocol.STATUS, 7)
    assert ours[1] == cpp[1]  # all idle, in BehaviorTree.CPP's order: subtree by subtree
    assert [uid for uid, _ in status_pairs(ours[1])] == [1, 2, 3, 4, 5, 11, 6, 7, 8, 9, 10, 12, 13, 14, 15, 16]
    tick_both(pair)
    cpp, ours = both(pair, frames)
    assert [uid for uid, _ in status_pairs(ours[1])] == [uid for uid, _ in status_pairs(cpp[1])]
    theirs, mine = dict(status_pairs(cpp[1])), dict(status_pairs(ours[1]))
    assert (theirs.pop(INVERTED_CHILD), mine.pop(INVERTED_CHILD)) == (13, 3)  # IDLE after FAILURE / FAILURE
    assert mine == theirs
    assert mine[10] == 1 and mine[4] == 3 and mine[11] == 0  # running, failed, never ticked
    pair.cpp_tree.halt_tree()
    pair.root.stop(__import__("py_trees").common.Status.INVALID)
    pair.view.update(pair.run)
    cpp, ours = both(pair, frames)
    # Halted nodes show 10 + the status they had: Groot2 fades the last result.
    assert ours[1] == cpp[1], (status_pairs(cpp[1]), status_pairs(ours[1]))
    assert dict(status_pairs(ours[1]))[10] == 11


@pytest.mark.parametrize("names", [b"Main", b"", b"Main;Job", b"Job;nothing", b"nothing"])
def test_blackboard_answers_the_named_subtrees_in_msgpack(pair, names: bytes) -> None:
    frames = [protocol.request_header(protocol.BLACKBOARD, 99), names]
    cpp, ours = both(pair, frames)
    assert_same_framing(cpp, ours, protocol.BLACKBOARD, 99)
    a, b = msgpack.unpackb(cpp[1]), msgpack.unpackb(ours[1])
    assert (a is None) == (b is None)
    if a is not None:
        assert sorted(a) == sorted(b)  # the same subtrees answered (their keys are each tree's own)


@pytest.mark.parametrize("pair", [NESTED], indirect=True, ids=["nested"])
def test_nested_subtrees_are_in_the_same_status_order_and_answer_by_the_same_names(pair) -> None:
    cpp, ours = both(pair, [protocol.request_header(protocol.STATUS, 1)])
    assert_same_framing(cpp, ours, protocol.STATUS, 1)
    assert ours[1] == cpp[1]
    tick_both(pair)
    cpp, ours = both(pair, [protocol.request_header(protocol.STATUS, 1)])
    assert [uid for uid, _ in status_pairs(ours[1])] == [uid for uid, _ in status_pairs(cpp[1])]
    names = b"Main;Outer;X;Outer::2;Outer::14;Outer/Inner;Outer/Inner::3;Outer/Y;X/Inner;Outer::14/Inner::17;nothing"
    cpp, ours = both(pair, [protocol.request_header(protocol.BLACKBOARD, 2), names])
    assert sorted(msgpack.unpackb(ours[1])) == sorted(msgpack.unpackb(cpp[1]))


@pytest.mark.parametrize("kind,extra", [
    (protocol.HOOKS_DUMP, []), (protocol.REMOVE_ALL_HOOKS, []), (protocol.DISABLE_ALL_HOOKS, []),
    (protocol.GET_TRANSITIONS, []), (protocol.TOGGLE_RECORDING, [b"stop"]),
])
def test_requests_with_nothing_to_give_are_answered_as_btcpp_does(pair, kind: bytes, extra: list[bytes]) -> None:
    cpp, ours = both(pair, [protocol.request_header(kind, 5), *extra])
    assert_same_framing(cpp, ours, kind, 5)
    assert ours[1:] == cpp[1:]


def test_recording_returns_a_start_time_and_transitions_in_9_byte_records(pair) -> None:
    cpp, ours = both(pair, [protocol.request_header(protocol.TOGGLE_RECORDING, 3), b"start"])
    assert_same_framing(cpp, ours, protocol.TOGGLE_RECORDING, 3)
    assert ours[1].isdigit() and cpp[1].isdigit()
    assert abs(int(ours[1]) - int(cpp[1])) < 60e6  # both microseconds since the epoch
    tick_both(pair)
    cpp, ours = both(pair, [protocol.request_header(protocol.GET_TRANSITIONS, 4)])
    assert_same_framing(cpp, ours, protocol.GET_TRANSITIONS, 4)
    assert len(cpp[1]) % 9 == 0 and len(ours[1]) % 9 == 0 and ours[1]

    def last(payload: bytes) -> dict[int, int]:
        out = {}
        for i in range(0, len(payload), 9):
            out[int.from_bytes(payload[i + 6:i + 8], "little")] = payload[i + 8]
        return out

    # BehaviorTree.CPP records every step within the tick; we see its end: the final statuses agree.
    mine, theirs = last(ours[1]), last(cpp[1])
    assert (theirs.pop(INVERTED_CHILD), mine.pop(INVERTED_CHILD)) == (0, 3)
    assert mine == {uid: s for uid, s in theirs.items() if uid in mine}
    assert {uid for uid, s in theirs.items() if s != 0} <= set(mine)


@pytest.mark.parametrize("frames", [
    [b"abc"],                                                          # wrong header size
    [protocol.request_header(protocol.BREAKPOINT_REACHED, 1)],         # not a request
    [protocol.request_header(b"Z", 1)],                                # unknown
    [protocol.request_header(protocol.BLACKBOARD, 1)],                 # missing the names frame
    [protocol.request_header(protocol.TOGGLE_RECORDING, 1)],
    [protocol.request_header(protocol.HOOK_INSERT, 1)],
    [protocol.request_header(protocol.HOOK_REMOVE, 1), b'{"uid": 2, "position": 0}'],  # no such hook
])
def test_errors_are_framed_as_btcpp_frames_them(pair, frames: list[bytes]) -> None:
    cpp, ours = both(pair, frames)
    assert len(ours) == len(cpp) == 2
    assert ours == cpp


def test_the_protocol_byte_is_not_checked_and_the_reply_says_2(pair) -> None:
    cpp, ours = both(pair, [protocol.request_header(protocol.STATUS, 11, protocol=1)])
    assert_same_framing(cpp, ours, protocol.STATUS, 11)


@pytest.mark.parametrize("tree", packaged_trees())
def test_the_packaged_trees_are_numbered_and_ordered_as_btcpp_does(tree: str) -> None:
    """The project's own trees, subtrees and includes expanded: the same uids, paths and STATUS order."""
    clock = ManualClock()
    ctx = make_context(clock, MockRover(clock), ScriptedObstacles(clock))
    file = resolve_tree(tree)
    root = load_tree(file, ctx)
    ours = model.from_file(root, file)
    _factory, cpp_tree = btcpp_tree_of(file)
    cpp_port = free_port_pair()
    cpp_pub = bt.Groot2Publisher(cpp_tree, cpp_port)
    ctx_zmq = zmq.Context()
    try:
        client = Client(ctx_zmq, cpp_port)
        cpp_xml = client.ask([protocol.request_header(protocol.FULLTREE, 1)])[1]
        cpp_status = client.ask([protocol.request_header(protocol.STATUS, 2)])[1]
    finally:
        ctx_zmq.destroy(linger=0)
        del cpp_pub
    as_cpp = ours.xml.replace("<Selector ", "<Fallback ").replace("</Selector>", "</Fallback>").encode()
    assert tree_shape(as_cpp) == tree_shape(cpp_xml)
    assert StatusTracker(ours).status_buffer() == cpp_status


def test_the_publisher_socket_is_on_port_plus_one_and_silent_without_breakpoints_in_both(pair) -> None:
    cpp_port = int(pair.cpp.sock.getsockopt(zmq.LAST_ENDPOINT).decode().rsplit(":", 1)[1])
    ctx = zmq.Context()
    subs = []
    try:
        for port in (cpp_port + 1, pair.view.port + 1):
            sub = ctx.socket(zmq.SUB)
            sub.setsockopt(zmq.SUBSCRIBE, b"")
            sub.setsockopt(zmq.RCVTIMEO, 300)
            sub.connect(f"tcp://127.0.0.1:{port}")
            subs.append(sub)
        for _ in range(3):
            tick_both(pair)
            both(pair, [protocol.request_header(protocol.STATUS, 1)])
        for sub in subs:
            with pytest.raises(zmq.Again):
                sub.recv_multipart()
    finally:
        ctx.destroy(linger=0)
    for port in (cpp_port + 1, pair.view.port + 1):  # someone listens there: the PUB socket
        with socket.socket() as probe, pytest.raises(OSError):
            probe.bind(("127.0.0.1", port))
