"""The two codecs agree: the firmware's FrameReader (C++, run on the host) and drivers/protocol.py
accept exactly the same frames from the same byte streams, valid, mutated or random."""

from __future__ import annotations

import subprocess

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from aroa_bt.drivers import protocol as p

from firmware_tools import BUILD, make, need

pytestmark = pytest.mark.firmware


@pytest.fixture(scope="module")
def decoder():
    need("g++", "g++")
    r = make("host-test")
    assert r.returncode == 0, r.stdout + r.stderr
    proc = subprocess.Popen([str(BUILD / "host" / "decode_stdin")], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, bufsize=1)
    yield proc
    proc.stdin.close()
    proc.wait(5)


def firmware_accepts(proc, data: bytes) -> list[tuple[int, int, bytes]]:
    proc.stdin.write(data.hex() + "\n")
    proc.stdin.flush()
    line = proc.stdout.readline().strip()
    out = []
    for item in filter(None, line.split(";")):
        t, seq, *body = item.split(" ")
        out.append((int(t, 16), int(seq), bytes.fromhex(body[0] if body else "")))
    return out


def python_accepts(data: bytes) -> list[tuple[int, int, bytes]]:
    return [(item[0].type, item[0].seq, item[0].body) for item in p.FrameReader().feed(data)
            if not isinstance(item, p.Rejected)]


def _raw_frame(payload: bytes, schema: int) -> bytes:
    """A frame of any type with the CRC made with ``schema`` (right or wrong)."""
    return p.cobs_encode(payload + p.crc32c(bytes([schema]) + payload).to_bytes(4, "little")) + b"\x00"


types = st.sampled_from(sorted(p.LAYOUTS))
frames = st.one_of(
    # known types with bodies of the right or a wrong length
    st.builds(lambda t, s, b: p.encode_frame(t, s, b), types, st.integers(0, 65535), st.binary(max_size=53)),
    st.builds(lambda t, s, n, fill: p.encode_frame(t, s, bytes([fill]) * p._BODY[t].size), types,
              st.integers(0, 65535), st.integers(0, 1), st.integers(0, 255)),
    # any type, any schema byte: only the right pairs may pass
    st.builds(lambda t, s, b, schema: _raw_frame(bytes([t]) + s.to_bytes(2, "little") + b, schema),
              st.integers(0, 255), st.integers(0, 65535), st.binary(max_size=53), st.integers(0, 255)),
)


@st.composite
def streams(draw):
    parts = draw(st.lists(st.one_of(frames, st.binary(max_size=80)), max_size=6))
    data = bytearray(b"".join(parts))
    for _ in range(draw(st.integers(0, 4))):
        if data:
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(draw(st.sampled_from([b"", b"\x00"])) + data)


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(streams())
def test_both_decoders_accept_the_same_frames(decoder, data):
    assert firmware_accepts(decoder, data) == python_accepts(data)


def test_cross_check_sees_real_frames(decoder):
    # The comparison is not vacuous: good frames of every type are found by both.
    msgs = [p.Heartbeat(7), p.CommandMsg(3, 2, 1.5, 99), p.Hello(), p.HelloAck(2, 1, 1, 40, 500, 300),
            p.Ack(3, 0), p.TelemetryMsg(1, 2, 0.5, 0.25, 1.0, 1, 3, 4, -5, (1, 2, 3, 4), 6, 7, 8, -9)]
    good = b"\x00" + b"".join(p.encode(m, 5 + i) for i, m in enumerate(msgs))
    assert firmware_accepts(decoder, good) == python_accepts(good)
    assert [f[:2] for f in python_accepts(good)] == [(p.body_of(m)[0], 5 + i) for i, m in enumerate(msgs)]


def test_both_reject_a_frame_with_another_schema_byte(decoder):
    # The schema bytes of the firmware are those of drivers/protocol.py: a frame made with the
    # right one passes both, one made with any other passes neither.
    for msg_type in p.LAYOUTS:
        payload = bytes([msg_type, 1, 0]) + bytes(p._BODY[msg_type].size)
        for schema in range(256):
            wire = b"\x00" + _raw_frame(payload, schema)
            accepted = firmware_accepts(decoder, wire)
            assert accepted == python_accepts(wire)
            assert bool(accepted) == (schema == p.schema_byte(msg_type)), (msg_type, schema)
