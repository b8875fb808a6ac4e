"""The host side of the AROA link codec: COBS frames with CRC-16/XMODEM (``firmware/PROTOCOL.md``).

Decoding never raises on bytes from the line: :class:`FrameReader` turns any byte stream into
frames and counted rejects. Only :func:`decode_payload` and :func:`parse` raise
:class:`FrameError`, for callers that handle one frame at a time.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Union

VERSION = 1

MIN_PAYLOAD = 5  # type, seq (2), crc (2)
MAX_PAYLOAD = 60
MAX_WIRE = MAX_PAYLOAD + 2  # COBS overhead byte and the delimiter

# Message types
HELLO = 0x01
COMMAND = 0x02
HEARTBEAT = 0x03
HELLO_ACK = 0x81
ACK = 0x82
TELEMETRY = 0x83

# ACK results
TAKEN = 0
UNKNOWN_COMMAND = 1
NO_HANDSHAKE = 2
BAD_PARAMETER = 3
REFUSED_FAULT = 4
RESULT_NAMES = {TAKEN: "taken", UNKNOWN_COMMAND: "unknown command", NO_HANDSHAKE: "no handshake",
                BAD_PARAMETER: "bad parameter", REFUSED_FAULT: "refused (fault)"}

#: Telemetry flag bits, in bit order (bit 0 first).
FLAG_NAMES = (
    "gyro_missing", "roboclaw_no_ack", "watchdog_stop", "encoder1_invalid", "encoder2_invalid",
    "pose_invalid", "ir_fault", "front_obstacle", "cliff", "no_host", "host_silent", "calibrating",
)
FLAG = {name: 1 << i for i, name in enumerate(FLAG_NAMES)}

_BODY = {
    HELLO: struct.Struct("<B"),
    COMMAND: struct.Struct("<HBf"),
    HEARTBEAT: struct.Struct("<"),
    HELLO_ACK: struct.Struct("<BHBBH"),
    ACK: struct.Struct("<HB"),
    TELEMETRY: struct.Struct("<HIfffBHhh4HHBB"),
}
_HEADER = struct.Struct("<BH")


class FrameError(ValueError):
    """A frame that must be dropped; ``kind`` is 'crc' or 'framing'."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def crc16_xmodem(data: bytes, crc: int = 0) -> int:
    """CRC-16/XMODEM: poly 0x1021, init 0, no reflection, no final xor (the RoboClaw's CRC)."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def cobs_encode(data: bytes) -> bytes:
    """COBS-encode ``data`` (no delimiter added)."""
    out = bytearray(b"\x00")
    code_at, code = 0, 1
    for byte in data:
        if byte == 0:
            out[code_at] = code
            code_at, code = len(out), 1
            out.append(0)
        else:
            out.append(byte)
            code += 1
            if code == 0xFF:
                out[code_at] = code
                code_at, code = len(out), 1
                out.append(0)
    out[code_at] = code
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Decode one COBS block (without its delimiter); raises FrameError('framing') if malformed."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        if code == 0:
            raise FrameError("framing", "0x00 inside a COBS block")
        end = i + code
        if end > n:
            raise FrameError("framing", "COBS block runs past the end of the frame")
        block = data[i + 1:end]
        if 0 in block:
            raise FrameError("framing", "0x00 inside a COBS block")
        out += block
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)


def encode_frame(msg_type: int, seq: int, body: bytes = b"") -> bytes:
    """The wire bytes of one frame, delimiter included."""
    payload = _HEADER.pack(msg_type, seq & 0xFFFF) + body
    payload += struct.pack("<H", crc16_xmodem(payload))
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    return cobs_encode(payload) + b"\x00"


@dataclass(frozen=True)
class Frame:
    type: int
    seq: int
    body: bytes


def decode_payload(block: bytes) -> Frame:
    """One COBS block (delimiter stripped) -> Frame; FrameError if it must be dropped."""
    if len(block) > MAX_WIRE - 1:
        raise FrameError("framing", f"frame of {len(block)} bytes is longer than {MAX_WIRE - 1}")
    payload = cobs_decode(block)
    if len(payload) < MIN_PAYLOAD:
        raise FrameError("framing", f"payload of {len(payload)} bytes is shorter than {MIN_PAYLOAD}")
    if len(payload) > MAX_PAYLOAD:
        raise FrameError("framing", f"payload of {len(payload)} bytes is longer than {MAX_PAYLOAD}")
    (crc,) = struct.unpack_from("<H", payload, len(payload) - 2)
    if crc16_xmodem(payload[:-2]) != crc:
        raise FrameError("crc", "CRC mismatch")
    msg_type, seq = _HEADER.unpack_from(payload)
    return Frame(msg_type, seq, payload[3:-2])


# --- messages -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Hello:
    version: int = VERSION


@dataclass(frozen=True)
class CommandMsg:
    command_id: int
    command: int
    parameter: float = 0.0


@dataclass(frozen=True)
class Heartbeat:
    pass


@dataclass(frozen=True)
class HelloAck:
    version: int
    boot_id: int
    reset_cause: int
    telemetry_period_ms: int
    watchdog_ms: int


@dataclass(frozen=True)
class Ack:
    command_id: int
    result: int


@dataclass(frozen=True)
class TelemetryMsg:
    boot_id: int
    uptime_ms: int
    x: float
    y: float
    heading: float  # radians
    state: int
    last_command_id: int
    speed_right: int
    speed_left: int
    ir_mm: tuple[int, int, int, int]
    flags: int
    rx_bad: int
    rx_gaps: int

    def flag_names(self) -> frozenset[str]:
        return frozenset(n for n, bit in FLAG.items() if self.flags & bit)


Message = Union[Hello, CommandMsg, Heartbeat, HelloAck, Ack, TelemetryMsg]


def body_of(msg: Message) -> tuple[int, bytes]:
    """(type, body bytes) of a message."""
    if isinstance(msg, Hello):
        return HELLO, _BODY[HELLO].pack(msg.version)
    if isinstance(msg, CommandMsg):
        return COMMAND, _BODY[COMMAND].pack(msg.command_id, msg.command, msg.parameter)
    if isinstance(msg, Heartbeat):
        return HEARTBEAT, b""
    if isinstance(msg, HelloAck):
        return HELLO_ACK, _BODY[HELLO_ACK].pack(msg.version, msg.boot_id, msg.reset_cause,
                                                msg.telemetry_period_ms, msg.watchdog_ms)
    if isinstance(msg, Ack):
        return ACK, _BODY[ACK].pack(msg.command_id, msg.result)
    if isinstance(msg, TelemetryMsg):
        return TELEMETRY, _BODY[TELEMETRY].pack(
            msg.boot_id, msg.uptime_ms, msg.x, msg.y, msg.heading, msg.state, msg.last_command_id,
            msg.speed_right, msg.speed_left, *msg.ir_mm, msg.flags, msg.rx_bad, msg.rx_gaps)
    raise TypeError(f"not a link message: {msg!r}")


def encode(msg: Message, seq: int) -> bytes:
    """Wire bytes of ``msg`` sent with frame counter ``seq``."""
    msg_type, body = body_of(msg)
    return encode_frame(msg_type, seq, body)


def parse(frame: Frame) -> Message:
    """The message in a frame whose CRC was good; FrameError('framing') for a bad type or length."""
    layout = _BODY.get(frame.type)
    if layout is None:
        raise FrameError("framing", f"unknown message type 0x{frame.type:02x}")
    if len(frame.body) != layout.size:
        raise FrameError("framing", f"type 0x{frame.type:02x} needs a {layout.size}-byte body, "
                                    f"got {len(frame.body)}")
    v = layout.unpack(frame.body)
    if frame.type == HELLO:
        return Hello(*v)
    if frame.type == COMMAND:
        return CommandMsg(*v)
    if frame.type == HEARTBEAT:
        return Heartbeat()
    if frame.type == HELLO_ACK:
        return HelloAck(*v)
    if frame.type == ACK:
        return Ack(*v)
    return TelemetryMsg(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], tuple(v[9:13]),
                        v[13], v[14], v[15])


@dataclass(frozen=True)
class Rejected:
    """A dropped frame: kind 'crc', 'framing' or 'partial' (joined mid-frame) and why.

    ``frame`` is set when the frame itself was sound (CRC good) but its type or length is not
    one this side knows.
    """

    kind: str
    reason: str
    frame: Frame | None = None


class FrameReader:
    """Splits a byte stream at 0x00 into frames; never raises on any input.

    The bytes before the first delimiter may be the tail of a frame sent before we listened: if
    they do not decode they are dropped as 'partial', not counted as an error (a good frame there
    is kept: its CRC vouches for it). An over-long run without a delimiter is dropped.
    """

    def __init__(self, synced: bool = False) -> None:
        self._buf = bytearray()
        self._synced = synced
        self._overflow = False

    def feed(self, data: bytes) -> list[tuple[Frame, Message] | Rejected]:
        out: list[tuple[Frame, Message] | Rejected] = []
        for byte in data:
            if byte != 0:
                if len(self._buf) < MAX_WIRE:
                    self._buf.append(byte)
                else:
                    self._overflow = True
                continue
            block, overflow, synced = bytes(self._buf), self._overflow, self._synced
            self._buf.clear()
            self._overflow = False
            self._synced = True
            if not block:
                continue  # back-to-back delimiters: idle line, not an error
            if overflow:
                out.append(Rejected("framing" if synced else "partial",
                                    f"no delimiter within {MAX_WIRE} bytes"))
                continue
            try:
                frame = decode_payload(block)
            except FrameError as exc:
                out.append(Rejected(exc.kind if synced else "partial", str(exc)))
                continue
            try:
                out.append((frame, parse(frame)))
            except FrameError as exc:
                out.append(Rejected(exc.kind, str(exc), frame))
        return out
