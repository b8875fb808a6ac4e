"""The Python frame codec: published vectors, round trips, and a fuzzed decoder."""

from __future__ import annotations

import math
import struct

from hypothesis import given, settings, strategies as st

from aroa_bt.drivers import protocol as p

# Shared with the firmware's host tests (firmware/test/test_logic.cpp): the same bytes on both sides.
VECTORS = {
    "heartbeat seq 1": (p.Heartbeat(), 1, "03 03 01 03 61 6a 00"),
    "hello seq 0": (p.Hello(), 0, "02 01 01 04 01 95 66 00"),
    "command 1 FORWARD seq 7": (p.CommandMsg(1, 2, 0.0), 7, "03 02 07 02 01 02 02 01 01 01 03 c3 93 00"),
}


def test_crc16_xmodem_check_value():
    assert p.crc16_xmodem(b"123456789") == 0x31C3
    assert p.crc16_xmodem(b"") == 0


def test_crc_matches_roboclaw_vectors():
    # The RoboClaw's packets end with the same CRC, high byte first.
    assert p.crc16_xmodem(bytes.fromhex("8023000003e8")) == 0x1B33
    assert p.crc16_xmodem(bytes.fromhex("8014")) == 0x492D


def test_frame_vectors():
    for name, (msg, seq, wire) in VECTORS.items():
        assert p.encode(msg, seq).hex(" ") == wire, name
        items = p.FrameReader(synced=True).feed(bytes.fromhex(wire))
        assert len(items) == 1 and items[0][1] == msg, name


def test_cobs_known_blocks():
    assert p.cobs_encode(b"") == b"\x01"
    assert p.cobs_encode(b"\x00") == b"\x01\x01"
    assert p.cobs_encode(b"\x11\x22\x00\x33") == b"\x03\x11\x22\x02\x33"
    long = bytes(range(1, 255))  # 254 non-zero bytes: one full block
    assert p.cobs_encode(long) == b"\xff" + long + b"\x01"
    assert p.cobs_decode(p.cobs_encode(long)) == long


def test_telemetry_round_trip_and_flags():
    msg = p.TelemetryMsg(3, 123456, 1.5, -2.25, 1.25, 2, 42, 3000, -3000, (100, 200, 0, 800),
                         p.FLAG["gyro_missing"] | p.FLAG["calibrating"], 5, 6)
    (frame, back), = p.FrameReader(synced=True).feed(p.encode(msg, 9))
    assert frame.seq == 9 and back == msg
    assert back.flag_names() == {"gyro_missing", "calibrating"}
    assert len(p.encode(msg, 9)) <= p.MAX_WIRE


def test_resynchronises_after_garbage_and_drops_leading_partial():
    good = p.encode(p.Ack(5, p.TAKEN), 1)
    reader = p.FrameReader()
    items = reader.feed(good[3:] + b"\x13\x37garbage" + b"\x00" + good + good)
    kinds = [i.kind if isinstance(i, p.Rejected) else "ok" for i in items]
    assert kinds[0] == "partial" and kinds[-2:] == ["ok", "ok"]
    assert set(kinds[1:-2]) <= {"framing", "crc"}
    assert [i[1] for i in items if not isinstance(i, p.Rejected)] == [p.Ack(5, p.TAKEN)] * 2


def test_a_good_first_frame_is_kept():
    # Listening from the very start of a frame: nothing is lost (the CRC vouches for it).
    good = p.encode(p.Ack(6, p.TAKEN), 2)
    items = p.FrameReader().feed(good)
    assert len(items) == 1 and items[0][1] == p.Ack(6, p.TAKEN)


def test_overlong_run_is_rejected_and_next_frame_accepted():
    good = p.encode(p.Heartbeat(), 2)
    items = p.FrameReader(synced=True).feed(b"\x05" * 500 + b"\x00" + good)
    assert isinstance(items[0], p.Rejected) and items[0].kind == "framing"
    assert items[1][1] == p.Heartbeat()


def test_single_bit_flips_never_accepted():
    wire = p.encode(p.CommandMsg(77, 3, 91.5), 300)
    for i in range(len(wire) - 1):
        for bit in range(8):
            bad = bytearray(wire)
            bad[i] ^= 1 << bit
            for item in p.FrameReader(synced=True).feed(bytes(bad)):
                assert isinstance(item, p.Rejected), (i, bit)


def test_wrong_body_length_is_framing_error():
    payload = struct.pack("<BH", p.ACK, 1) + b"\x01"  # ACK needs 3 body bytes
    payload += struct.pack("<H", p.crc16_xmodem(payload))
    (item,) = p.FrameReader(synced=True).feed(p.cobs_encode(payload) + b"\x00")
    assert isinstance(item, p.Rejected) and item.kind == "framing"


messages = st.one_of(
    st.builds(p.Hello, st.integers(0, 255)),
    st.builds(p.CommandMsg, st.integers(0, 65535), st.integers(0, 255),
              st.floats(width=32, allow_nan=False)),
    st.just(p.Heartbeat()),
    st.builds(p.Ack, st.integers(0, 65535), st.integers(0, 255)),
    st.builds(p.TelemetryMsg, st.integers(0, 65535), st.integers(0, 2**32 - 1),
              st.floats(width=32, allow_nan=False), st.floats(width=32, allow_nan=False),
              st.floats(width=32, allow_nan=False), st.integers(0, 255), st.integers(0, 65535),
              st.integers(-32768, 32767), st.integers(-32768, 32767),
              st.tuples(*[st.integers(0, 65535)] * 4), st.integers(0, 65535),
              st.integers(0, 255), st.integers(0, 255)),
)


def _ref_crc(data: bytes) -> int:
    """An independent, table-driven CRC-16/XMODEM to check the decoder's verdicts against."""
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) & 0xFFFF if c & 0x8000 else (c << 1) & 0xFFFF
        table.append(c)
    crc = 0
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
    return crc


def _check_accepted_have_good_crc(wire: bytes, synced: bool) -> None:
    items = p.FrameReader(synced=synced).feed(wire)  # must not raise
    accepted = [i for i in items if not isinstance(i, p.Rejected)]
    blocks = [b for b in wire.split(b"\x00")[:-1] if b]
    good = set()
    for block in blocks:
        try:
            payload = p.cobs_decode(block)
        except p.FrameError:
            continue
        if len(payload) >= 5 and _ref_crc(payload[:-2]) == int.from_bytes(payload[-2:], "little"):
            good.add(payload[:-2])
    for frame, _ in accepted:
        assert struct.pack("<BH", frame.type, frame.seq) + frame.body in good


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=300), st.booleans())
def test_fuzz_random_bytes_never_raise(data, synced):
    _check_accepted_have_good_crc(data, synced)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(min_size=3, max_size=70), max_size=6))
def test_fuzz_random_payloads_with_delimiters(blocks):
    # Random payloads COBS-encoded: well framed, so they reach the CRC and type checks.
    wire = b"\x00" + b"".join(p.cobs_encode(b) + b"\x00" for b in blocks)
    _check_accepted_have_good_crc(wire, False)


@settings(max_examples=400, deadline=None)
@given(messages, st.integers(0, 65535))
def test_round_trip_any_message(msg, seq):
    (frame, back), = p.FrameReader(synced=True).feed(p.encode(msg, seq))
    assert frame.seq == seq and back == msg


@settings(max_examples=600, deadline=None)
@given(st.lists(st.tuples(messages, st.integers(0, 65535)), min_size=1, max_size=4), st.data())
def test_mutated_frames_never_accepted_with_bad_crc(msgs, data):
    wire = bytearray(b"".join(p.encode(m, s) for m, s in msgs))
    for _ in range(data.draw(st.integers(1, 6))):
        i = data.draw(st.integers(0, len(wire) - 1))
        op = data.draw(st.sampled_from(["set", "flip", "drop", "insert"]))
        if op == "set":
            wire[i] = data.draw(st.integers(0, 255))
        elif op == "flip":
            wire[i] ^= 1 << data.draw(st.integers(0, 7))
        elif op == "drop":
            del wire[i]
        else:
            wire.insert(i, data.draw(st.integers(0, 255)))
        if not wire:
            wire.append(0)
    _check_accepted_have_good_crc(bytes(wire), True)
