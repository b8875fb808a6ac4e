"""The Python frame codec: published vectors, round trips, a fuzzed decoder, and corrupted frames
that are never taken for something that was not sent."""

from __future__ import annotations

import math
import struct

from hypothesis import given, settings, strategies as st

from aroa_bt.drivers import protocol as p

# Shared with the firmware's host tests (firmware/test/test_logic.cpp): the same bytes on both sides.
# PROTOCOL.md's vectors
VECTORS = {
    "heartbeat host_ms 1000 seq 1": (p.Heartbeat(1000), 1, "03 03 01 03 e8 03 01 05 6a 94 05 3a 00"),
    "hello version 2 host_ms 0 seq 0": (p.Hello(2, 0), 0, "02 01 01 02 02 01 01 01 05 a7 02 10 4d 00"),
    "hello version 3 host_ms 0 seq 0": (p.Hello(3, 0), 0, "02 01 01 02 03 01 01 01 05 0b 6d 01 75 00"),
    "command 1 FORWARD 0.0 issued 1234 seq 7": (p.CommandMsg(1, 2, 0.0, 1234), 7,
                                               "03 02 07 02 01 02 02 01 01 01 03 d2 04 01 05 52 4e ef 7a 00"),
    "ack 1 TAKEN seq 2": (p.Ack(1, p.TAKEN), 2, "03 82 02 02 01 01 05 ed 12 75 9c 00"),
}
SCHEMA_BYTES = {p.HELLO: 0x61, p.COMMAND: 0x42, p.HEARTBEAT: 0x9C, p.HELLO_ACK: 0x92, p.ACK: 0xD9,
                p.TELEMETRY: 0xBB}


def test_crc_check_values():
    assert p.crc16_xmodem(b"123456789") == 0x31C3
    assert p.crc16_xmodem(b"") == 0
    assert p.crc32c(b"123456789") == 0xE3069283  # the CRC-32C check value
    assert p.crc32c(b"") == 0
    assert p.crc32c(b"6789", p.crc32c(b"12345")) == 0xE3069283


def test_crc32c_against_an_independent_implementation():
    # RFC 3720 (iSCSI) B.4 vectors, and the bitwise reference below
    assert p.crc32c(bytes(32)) == 0x8A9136AA
    assert p.crc32c(b"\xff" * 32) == 0x62A8AB43
    assert p.crc32c(bytes(range(32))) == 0x46DD794E
    for data in (b"", b"\x00", b"\x00\x00\x83", bytes(range(256)), b"AROA" * 50):
        assert p.crc32c(data) == _ref_crc(data)


def test_leading_zero_bytes_change_the_crc():
    # CRC-16/XMODEM starts from 0: zeros in front do not change it. CRC-32C starts from all ones.
    payload = bytes([p.ACK, 1, 0, 5, 0, 0])
    assert p.crc16_xmodem(b"\x00\x00" + payload) == p.crc16_xmodem(payload)
    assert p.crc32c(b"\x00\x00" + payload) != p.crc32c(payload)


def test_schema_bytes_follow_the_layouts():
    assert {t: p.schema_byte(t) for t in p.LAYOUTS} == SCHEMA_BYTES
    assert p.layout_text(p.ACK) == "ACK command_id:u16 result:u8"
    # A build with another layout of a message (a field added) has another schema byte, so its
    # frames of that type are rejected even where their length happens to match.
    other = p.crc32c(b"ACK command_id:u16 result:u8 extra:u8")
    assert (other ^ other >> 8 ^ other >> 16 ^ other >> 24) & 0xFF != SCHEMA_BYTES[p.ACK]
    payload = bytes([p.ACK, 1, 0]) + bytes([5, 0, 0])
    foreign = payload + p.crc32c(bytes([0x00]) + payload).to_bytes(4, "little")  # another schema byte
    (item,) = p.FrameReader(synced=True).feed(p.cobs_encode(foreign) + b"\x00")
    assert isinstance(item, p.Rejected) and item.kind == "crc"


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
    payload += struct.pack("<I", p.frame_crc(payload))
    (item,) = p.FrameReader(synced=True).feed(p.cobs_encode(payload) + b"\x00")
    assert isinstance(item, p.Rejected) and item.kind == "framing"


def test_version1_frames_are_recognised():
    payload = bytes([p.ACK, 1, 0, 5, 0, 0])
    block = p.cobs_encode(payload + p.crc16_xmodem(payload).to_bytes(2, "little"))
    assert p.is_version1_frame(block)
    assert not p.is_version1_frame(p.encode(p.Ack(5, 0), 1)[:-1])
    (item,) = p.FrameReader(synced=True).feed(block + b"\x00")
    assert isinstance(item, p.Rejected)


u32 = st.integers(0, 2**32 - 1)
messages = st.one_of(
    st.builds(p.Hello, st.integers(0, 255), u32),
    st.builds(p.CommandMsg, st.integers(0, 65535), st.integers(0, 255),
              st.floats(width=32, allow_nan=False), u32),
    st.builds(p.Heartbeat, u32),
    st.builds(p.HelloAck, st.integers(0, 255), st.integers(0, 65535), st.integers(0, 255),
              st.integers(0, 255), st.integers(0, 65535), st.integers(0, 65535)),
    st.builds(p.Ack, st.integers(0, 65535), st.integers(0, 255)),
    st.builds(p.TelemetryMsg, st.integers(0, 65535), st.integers(0, 2**32 - 1),
              st.floats(width=32, allow_nan=False), st.floats(width=32, allow_nan=False),
              st.floats(width=32, allow_nan=False), st.integers(0, 255), st.integers(0, 65535),
              st.integers(-32768, 32767), st.integers(-32768, 32767),
              st.tuples(*[st.integers(0, 65535)] * 4), st.integers(0, 65535),
              st.integers(0, 255), st.integers(0, 255), st.integers(-32768, 32767)),
)


def _ref_crc(data: bytes) -> int:
    """An independent, bitwise CRC-32C to check the decoder's verdicts against."""
    crc = 0xFFFFFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0x82F63B78 if crc & 1 else crc >> 1
    return crc ^ 0xFFFFFFFF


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
        if (len(payload) >= 7 and payload[0] in SCHEMA_BYTES and
                _ref_crc(bytes([SCHEMA_BYTES[payload[0]]]) + payload[:-4]) == int.from_bytes(payload[-4:], "little")):
            good.add(payload[:-4])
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


def _corrupt(wire: bytearray, data, n: int) -> bytearray:
    for _ in range(n):
        i = data.draw(st.integers(0, len(wire) - 1))
        op = data.draw(st.sampled_from(["set", "flip", "drop", "insert", "burst"]))
        if op == "set":
            wire[i] = data.draw(st.integers(0, 255))
        elif op == "flip":
            wire[i] ^= 1 << data.draw(st.integers(0, 7))
        elif op == "drop":
            del wire[i]
        elif op == "insert":
            wire.insert(i, data.draw(st.integers(0, 255)))
        else:  # a burst of up to 32 bits
            for k in range(data.draw(st.integers(1, 32))):
                j = i + k // 8
                if j < len(wire):
                    wire[j] ^= 1 << (k % 8) if data.draw(st.booleans()) else 0
        if not wire:
            wire.append(0)
    return wire


@settings(max_examples=1500, deadline=None)
@given(st.lists(st.tuples(messages, st.integers(0, 65535)), min_size=1, max_size=4), st.data())
def test_corrupted_frames_never_yield_a_frame_that_was_not_sent(msgs, data):
    # What comes out of a corrupted stream is either rejected or exactly a message that went in.
    sent = {(p.body_of(m)[0], s, p.body_of(m)[1]) for m, s in msgs}
    wire = bytearray(b"\x00" + b"".join(p.encode(m, s) for m, s in msgs))
    wire = _corrupt(wire, data, data.draw(st.integers(1, 8)))
    for item in p.FrameReader().feed(bytes(wire)):
        if not isinstance(item, p.Rejected):
            frame, msg = item
            assert (frame.type, frame.seq, frame.body) in sent
            assert msg in {m for m, _ in msgs}


def test_protocol_md_tables_match_the_codec():
    # The layout texts and schema bytes in PROTOCOL.md are the ones both codecs use.
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "firmware" / "PROTOCOL.md").read_text()
    rows = re.findall(r"^\| 0x([0-9a-f]{2}) \| `([A-Z_]+ [^`]*)` \| 0x([0-9a-f]{2}) \|$", text, re.M)
    assert {int(t, 16): (layout, int(b, 16)) for t, layout, b in rows} == {
        t: (p.layout_text(t), p.schema_byte(t)) for t in p.LAYOUTS}
    for name, (msg, seq, wire) in VECTORS.items():
        assert f"`{wire}`" in text, name
