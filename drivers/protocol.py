"""The host side of the AROA link codec: COBS frames with CRC-32C and a schema byte per message
(``firmware/PROTOCOL.md``, protocol version 3).

Decoding never raises on bytes from the line: :class:`FrameReader` turns any byte stream into
frames and counted rejects. Only :func:`decode_payload` and :func:`parse` raise
:class:`FrameError`, for callers that handle one frame at a time.
"""

from __future__ import annotations

import dataclasses
import struct
from dataclasses import dataclass
from typing import Union

VERSION = 3

CRC_SIZE = 4
MIN_PAYLOAD = 3 + CRC_SIZE  # type, seq (2), crc (4)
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
STALE = 5
SUPERSEDED = 6
RESULT_NAMES = {TAKEN: "taken", UNKNOWN_COMMAND: "unknown command", NO_HANDSHAKE: "no handshake",
                BAD_PARAMETER: "bad parameter", REFUSED_FAULT: "refused (fault)",
                STALE: "stale (older than the rover's command age limit)",
                SUPERSEDED: "superseded (a newer command was already taken)"}

#: Telemetry flag bits, in bit order (bit 0 first).
FLAG_NAMES = (
    "gyro_missing", "roboclaw_no_ack", "watchdog_stop", "encoder1_invalid", "encoder2_invalid",
    "pose_invalid", "ir_fault", "front_obstacle", "cliff", "no_host", "host_silent", "calibrating",
)
FLAG = {name: 1 << i for i, name in enumerate(FLAG_NAMES)}

_CODES = {"u8": "B", "u16": "H", "u32": "I", "i16": "h", "f32": "f"}

#: Every message's layout: its name and (field, type) in wire order (PROTOCOL.md, "Messages").
LAYOUTS: dict[int, tuple[str, tuple[tuple[str, str], ...]]] = {
    HELLO: ("HELLO", (("version", "u8"), ("host_ms", "u32"))),
    COMMAND: ("COMMAND", (("command_id", "u16"), ("command", "u8"), ("parameter", "f32"),
                          ("issued_ms", "u32"))),
    HEARTBEAT: ("HEARTBEAT", (("host_ms", "u32"),)),
    HELLO_ACK: ("HELLO_ACK", (("version", "u8"), ("boot_id", "u16"), ("reset_cause", "u8"),
                              ("telemetry_period_ms", "u8"), ("watchdog_ms", "u16"),
                              ("command_max_age_ms", "u16"))),
    ACK: ("ACK", (("command_id", "u16"), ("result", "u8"))),
    TELEMETRY: ("TELEMETRY", (("boot_id", "u16"), ("uptime_ms", "u32"), ("x", "f32"), ("y", "f32"),
                              ("heading", "f32"), ("state", "u8"), ("last_command_id", "u16"),
                              ("speed_right", "i16"), ("speed_left", "i16"), ("ir_fr", "u16"),
                              ("ir_fl", "u16"), ("ir_dr", "u16"), ("ir_dl", "u16"), ("flags", "u16"),
                              ("rx_bad", "u8"), ("rx_gaps", "u8"), ("gyro_bias_mdps", "i16"),
                              ("battery_dv", "u16"))),
}


def layout_text(msg_type: int) -> str:
    """The text a message's schema byte is computed from, e.g. ``ACK command_id:u16 result:u8``."""
    name, fields = LAYOUTS[msg_type]
    return " ".join([name] + [f"{f}:{t}" for f, t in fields])


def crc32c(data: bytes, crc: int = 0) -> int:
    """CRC-32C (Castagnoli): reflected poly 0x82F63B78, init and final xor 0xFFFFFFFF.

    ``crc`` continues an earlier result (``crc32c(b, crc32c(a)) == crc32c(a + b)``)."""
    crc ^= 0xFFFFFFFF
    for byte in data:
        crc = _CRC32C_TABLE[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def _crc32c_table() -> list[int]:
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


_CRC32C_TABLE = _crc32c_table()


def schema_byte(msg_type: int) -> int:
    """The message's schema byte (as MAVLink's CRC_EXTRA): the four bytes of CRC-32C of its
    layout text xor-ed together. It goes into the frame CRC first, so two builds that lay a
    message out differently reject each other's frames of that type."""
    h = crc32c(layout_text(msg_type).encode("ascii"))
    return (h ^ (h >> 8) ^ (h >> 16) ^ (h >> 24)) & 0xFF


_BODY = {t: struct.Struct("<" + "".join(_CODES[c] for _, c in fields)) for t, (_, fields) in LAYOUTS.items()}
_SCHEMA = {t: schema_byte(t) for t in LAYOUTS}
_HEADER = struct.Struct("<BH")


def frame_crc(payload_without_crc: bytes) -> int:
    """The CRC of a payload (type, seq, body): CRC-32C over the type's schema byte, then the payload."""
    return crc32c(bytes([_SCHEMA[payload_without_crc[0]]]) + payload_without_crc)


class FrameError(ValueError):
    """A frame that must be dropped; ``kind`` is 'crc' or 'framing'."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def crc16_xmodem(data: bytes, crc: int = 0) -> int:
    """CRC-16/XMODEM: poly 0x1021, init 0, no reflection, no final xor (the RoboClaw's CRC, and
    protocol version 1's, which the driver still recognises to name an old firmware)."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def is_version1_frame(block: bytes) -> bool:
    """Is this COBS block (delimiter stripped) a sound frame of protocol version 1 (CRC-16)?"""
    try:
        payload = cobs_decode(block)
    except FrameError:
        return False
    return 5 <= len(payload) <= MAX_PAYLOAD and crc16_xmodem(payload[:-2]) == int.from_bytes(payload[-2:], "little")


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
    """The wire bytes of one frame of a known type, delimiter included."""
    if msg_type not in _SCHEMA:
        raise ValueError(f"unknown message type 0x{msg_type:02x}")
    payload = _HEADER.pack(msg_type, seq & 0xFFFF) + body
    payload += struct.pack("<I", frame_crc(payload))
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    return cobs_encode(payload) + b"\x00"


@dataclass(frozen=True)
class Frame:
    type: int
    seq: int
    body: bytes


def decode_payload(block: bytes) -> Frame:
    """One COBS block (delimiter stripped) -> Frame; FrameError if it must be dropped.

    The checks, in this order (the firmware's FrameReader makes the same): length of the block,
    COBS, payload length, a known type, the CRC with that type's schema byte, the type's body
    length."""
    if len(block) > MAX_WIRE - 1:
        raise FrameError("framing", f"frame of {len(block)} bytes is longer than {MAX_WIRE - 1}")
    payload = cobs_decode(block)
    if len(payload) < MIN_PAYLOAD:
        raise FrameError("framing", f"payload of {len(payload)} bytes is shorter than {MIN_PAYLOAD}")
    if len(payload) > MAX_PAYLOAD:
        raise FrameError("framing", f"payload of {len(payload)} bytes is longer than {MAX_PAYLOAD}")
    if payload[0] not in _SCHEMA:
        raise FrameError("framing", f"unknown message type 0x{payload[0]:02x}")
    (crc,) = struct.unpack_from("<I", payload, len(payload) - CRC_SIZE)
    if frame_crc(payload[:-CRC_SIZE]) != crc:
        raise FrameError("crc", "CRC mismatch")
    msg_type, seq = _HEADER.unpack_from(payload)
    body = payload[3:-CRC_SIZE]
    if len(body) != _BODY[msg_type].size:
        raise FrameError("framing", f"type 0x{msg_type:02x} needs a {_BODY[msg_type].size}-byte body, "
                                    f"got {len(body)}")
    return Frame(msg_type, seq, body)


# --- messages -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Hello:
    version: int = VERSION
    host_ms: int = 0


@dataclass(frozen=True)
class CommandMsg:
    command_id: int
    command: int
    parameter: float = 0.0
    issued_ms: int = 0  # the host's ms clock when the executive issued it (kept by resends)


@dataclass(frozen=True)
class Heartbeat:
    host_ms: int = 0


@dataclass(frozen=True)
class HelloAck:
    version: int
    boot_id: int
    reset_cause: int
    telemetry_period_ms: int
    watchdog_ms: int
    command_max_age_ms: int = 0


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
    gyro_bias_mdps: int = 0  # the learnt gyro bias, millidegrees/s
    battery_dv: int = 0  # the RoboClaw's main battery voltage, tenths of a volt; 0: not read

    def flag_names(self) -> frozenset[str]:
        return frozenset(n for n, bit in FLAG.items() if self.flags & bit)


Message = Union[Hello, CommandMsg, Heartbeat, HelloAck, Ack, TelemetryMsg]
_CLASSES = {HELLO: Hello, COMMAND: CommandMsg, HEARTBEAT: Heartbeat, HELLO_ACK: HelloAck, ACK: Ack,
            TELEMETRY: TelemetryMsg}
_TYPES = {cls: t for t, cls in _CLASSES.items()}


def body_of(msg: Message) -> tuple[int, bytes]:
    """(type, body bytes) of a message."""
    msg_type = _TYPES.get(type(msg))
    if msg_type is None:
        raise TypeError(f"not a link message: {msg!r}")
    values = dataclasses.astuple(msg)
    if isinstance(msg, TelemetryMsg):
        values = values[:9] + tuple(msg.ir_mm) + values[10:]
    return msg_type, _BODY[msg_type].pack(*values)


def encode(msg: Message, seq: int) -> bytes:
    """Wire bytes of ``msg`` sent with frame counter ``seq``."""
    msg_type, body = body_of(msg)
    return encode_frame(msg_type, seq, body)


def parse(frame: Frame) -> Message:
    """The message in a decoded frame (its type and body length are already checked)."""
    v = _BODY[frame.type].unpack(frame.body)
    if frame.type == TELEMETRY:
        return TelemetryMsg(*v[:9], tuple(v[9:13]), *v[13:])
    return _CLASSES[frame.type](*v)


@dataclass(frozen=True)
class Rejected:
    """A dropped frame: kind 'crc', 'framing' or 'partial' (joined mid-frame) and why.

    ``block`` is the COBS block as received (delimiter stripped), for diagnosis.
    """

    kind: str
    reason: str
    block: bytes = b""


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
                out.append(Rejected(exc.kind if synced else "partial", str(exc), block))
                continue
            out.append((frame, parse(frame)))
        return out
