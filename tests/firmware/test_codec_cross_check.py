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
    out = []
    for item in p.FrameReader().feed(data):
        frame = item.frame if isinstance(item, p.Rejected) else item[0]
        if frame is not None:
            out.append((frame.type, frame.seq, frame.body))
    return out


frames = st.builds(lambda t, s, b: p.encode_frame(t, s, b), st.integers(0, 255),
                   st.integers(0, 65535), st.binary(max_size=55))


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
    # The comparison is not vacuous: good frames are found by both.
    good = b"\x00" + p.encode(p.Heartbeat(), 5) + p.encode(p.CommandMsg(3, 2, 1.5), 6)
    assert firmware_accepts(decoder, good) == python_accepts(good)
    assert [f[:2] for f in python_accepts(good)] == [(p.HEARTBEAT, 5), (p.COMMAND, 6)]
