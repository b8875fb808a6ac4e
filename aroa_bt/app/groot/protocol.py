"""Groot2's request/reply protocol, as BehaviorTree.CPP 4's ``Groot2Publisher`` speaks it.

A request is a multipart ZeroMQ message whose first frame is the 6-byte header: protocol (uint8,
2), request type (one ASCII byte) and a unique id (uint32 little-endian) the reply echoes. A reply
starts with that header (protocol set to 2) followed by the 16-byte tree id, then the payload
frames. Errors are the two frames ``error`` and a message, without header.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Callable

PROTOCOL_ID = 2
#: The REP port Groot2 connects to unless told otherwise (BehaviorTree.CPP's Groot2Publisher's); PUB is on the next.
DEFAULT_PORT = 1667
HEADER = struct.Struct("<BBI")

FULLTREE, STATUS, BLACKBOARD = b"T", b"S", b"B"
HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_REACHED, BREAKPOINT_UNLOCK = b"I", b"R", b"N", b"U"
HOOKS_DUMP, REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS = b"D", b"A", b"X"
TOGGLE_RECORDING, GET_TRANSITIONS = b"r", b"t"

#: Breakpoints stop the tick until a person answers: the rover's tick never waits on a monitor.
NO_BREAKPOINTS = "breakpoints are not supported: the rover's tick never waits on Groot2"


def error(message: str) -> list[bytes]:
    return [b"error", message.encode()]


def request_header(kind: bytes, unique_id: int, protocol: int = PROTOCOL_ID) -> bytes:
    return HEADER.pack(protocol, kind[0], unique_id)


def parse_reply_header(frame: bytes) -> tuple[int, bytes, int, bytes]:
    """(protocol, request type, unique id, tree id) of a reply's first frame."""
    protocol, kind, unique_id = HEADER.unpack_from(frame)
    return protocol, bytes((kind,)), unique_id, frame[HEADER.size:HEADER.size + 16]


@dataclass
class Source:
    """What the replies are made of; each callable runs on the server thread."""

    tree_id: bytes
    tree_xml: bytes
    status: Callable[[], bytes]
    #: The named subtrees' blackboards, msgpack-encoded (JSON as nlohmann::json::to_msgpack writes it).
    blackboards: Callable[[list[str]], bytes]
    #: Starts recording transitions; returns the start in microseconds since the epoch.
    start_recording: Callable[[], int]
    stop_recording: Callable[[], None]
    #: The transitions recorded since the last call: 9 bytes each (see ``transition``).
    transitions: Callable[[], bytes]


def transition(t_us: int, uid: int, status: int) -> bytes:
    """One transition as BehaviorTree.CPP packs it: microseconds (6 bytes), uid (2), status (1), little-endian."""
    return (t_us & 0xFFFFFFFFFFFF).to_bytes(6, "little") + uid.to_bytes(2, "little") + bytes((status,))


def answer(frames: list[bytes], src: Source) -> list[bytes]:
    """The reply to one request, frame by frame."""
    if len(frames[0]) != HEADER.size:
        return error("wrong request header")
    _, kind, unique_id = HEADER.unpack(frames[0])
    kind = bytes((kind,))
    reply = [HEADER.pack(PROTOCOL_ID, kind[0], unique_id) + src.tree_id]
    if kind == FULLTREE:
        return reply + [src.tree_xml]
    if kind == STATUS:
        return reply + [src.status()]
    if kind == HOOKS_DUMP:
        return reply + [b"[]"]
    if kind in (REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS):
        return reply
    if kind == GET_TRANSITIONS:
        return reply + [src.transitions()]
    if kind in (BLACKBOARD, HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_UNLOCK, TOGGLE_RECORDING):
        if len(frames) != 2:
            return error("must be 2 parts message")
        if kind == BLACKBOARD:
            return reply + [src.blackboards(frames[1].decode(errors="replace").split(";"))]
        if kind == HOOK_INSERT:
            return error(NO_BREAKPOINTS)
        if kind in (HOOK_REMOVE, BREAKPOINT_UNLOCK):
            return error("Node ID not found")  # what BehaviorTree.CPP says when there is no such hook
        if frames[1] == b"start":
            return reply + [str(src.start_recording()).encode()]
        if frames[1] == b"stop":
            src.stop_recording()
        return reply
    return error("Request not recognized")
