"""ArduinoRover against a scripted firmware on a real pty: handshake, commands, faults, failures."""

from __future__ import annotations

import math
import os
import threading
import time
import tty

import pytest
import serial

from aroa_bt.core.clock import ManualClock, WallClock
from aroa_bt.drivers import protocol as p
from aroa_bt.core.errors import DeviceError
from aroa_bt.drivers.arduino import ArduinoRover, unwrap_command_id, wire_command_id
from aroa_bt.drivers.rover import Command
from aroa_bt.testing.waiting import wait_until

from rover_peer import RoverPeer


@pytest.fixture
def peer(tmp_path):
    r = RoverPeer(tmp_path)
    yield r
    r.close()


@pytest.fixture
def rover(peer):
    d = ArduinoRover(peer.path, 57600, WallClock(), reconnect_period=0.1)
    yield d
    d.close()


def full_pty() -> tuple[int, int, str, int]:
    """A pty whose output buffer is full and that nobody reads: (master, slave, path, filler fd)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    filler = os.open(path, os.O_WRONLY | os.O_NONBLOCK | os.O_NOCTTY)
    quiet = 0
    while quiet < 3:  # the kernel moves data on between its buffers: fill until nothing more fits
        written = 0
        try:
            while True:
                written += os.write(filler, b"\x55" * 256)
        except BlockingIOError:
            pass
        quiet = quiet + 1 if written == 0 else 0
        time.sleep(0.05)
    return master, slave, path, filler


def healthy(d):
    return d.health().ok


def test_handshake_telemetry_and_ack(peer, rover):
    assert wait_until(lambda: healthy(rover)), rover.health()
    t = rover.telemetry()
    assert t is not None and t.state == Command.STOP and t.pose_valid
    assert t.pose.heading == pytest.approx(math.degrees(0.5), abs=1e-4)
    assert t.ir_ranges[0] == pytest.approx(0.150) and math.isnan(t.ir_ranges[1])
    assert t.faults == frozenset()
    seq = rover.send(Command.TURN_RIGHT, 90.0)
    assert seq == 1
    assert wait_until(lambda: rover.result(seq) == p.TAKEN)
    assert wait_until(lambda: rover.telemetry().command_seq == 1 and rover.telemetry().state == Command.TURN_RIGHT)
    cmd = peer.commands[-1]
    assert (cmd.command_id, cmd.command, cmd.parameter) == (1, 3, 90.0)
    # Stamped with the host's ms clock when the executive sent it
    assert (int(time.monotonic() * 1000) - cmd.issued_ms) & 0xFFFFFFFF < 3000
    h = rover.health()
    assert h.counters["acks"] == 1 and 0 < h.counters["rtt_last_s"] < 0.5
    assert h.counters["handshakes"] == 1
    assert rover.send(Command.FORWARD) == 2


def keep_calling(rover, seconds, until=None, timeout=10.0):
    """The executive ticking: a telemetry() call every 30 ms for ``seconds``, and then on until
    ``until()`` (if given) is true or ``timeout`` is over; the wall time of the last call."""
    start = time.monotonic()
    while True:
        rover.telemetry()
        last = time.monotonic()
        if last - start >= seconds and (until is None or until() or last - start >= timeout):
            return last
        time.sleep(0.03)


def test_heartbeats_keep_coming(peer, rover):
    assert wait_until(lambda: healthy(rover))
    n = peer.heartbeats
    keep_calling(rover, 0.5)
    assert peer.heartbeats - n >= 4  # every 0.1 s, the firmware's watchdog is 0.5 s
    seqs = peer.host_seqs
    assert all((b - a) & 0xFFFF == 1 for a, b in zip(seqs, seqs[1:]))


def test_heartbeats_stop_when_the_executive_stops_calling(peer, rover):
    # A hung executive must not be kept alive by the link thread: the firmware watchdog stops it.
    assert wait_until(lambda: healthy(rover))
    last_call = keep_calling(rover, 0.2)
    time.sleep(0.95)  # no call for longer than executive_timeout (0.3 s), then the firmware's watchdog
    loops = peer.loops
    assert wait_until(lambda: peer.unread_here() == 0 and peer.loops >= loops + 2)  # what was sent has arrived
    # Each heartbeat carries the host's clock when it was sent: none later than executive_timeout
    # after the last call, however late the machine delivered it.
    late = [ms for ms in peer.heartbeat_ms if 302 < (ms - int(last_call * 1000)) & 0xFFFFFFFF < 2**31]  # 2 ms: rounding
    assert not late, late
    n = peer.heartbeats
    keep_calling(rover, 0.3, until=lambda: peer.heartbeats - n >= 2)  # it ticks again: heartbeats again
    assert peer.heartbeats - n >= 2


def test_frames_from_several_threads_go_out_in_seq_order(peer, rover):
    assert wait_until(lambda: healthy(rover))
    first = len(peer.host_seqs)

    def burst():
        for _ in range(20):
            rover.send(Command.STOP)
            time.sleep(0.003)

    threads = [threading.Thread(target=burst) for _ in range(3)]
    for t in threads:
        t.start()
    keep_calling(rover, 0.3)
    for t in threads:
        t.join()
    assert wait_until(lambda: len(peer.commands) == 60)
    seqs = peer.host_seqs[first:]
    assert all((b - a) & 0xFFFF == 1 for a, b in zip(seqs, seqs[1:]))
    assert [c.command_id for c in peer.commands] == list(range(1, 61))


def test_send_never_blocks_on_a_line_that_does_not_drain(tmp_path):
    # A pty nobody reads, its buffer full: writes time out in the link thread, never in send().
    master, slave, path, filler = full_pty()
    d = ArduinoRover(path, 57600)
    try:
        assert wait_until(lambda: d.connected)
        took = []
        for _ in range(20):
            t0 = time.monotonic()
            d.send(Command.FORWARD)
            took.append(time.monotonic() - t0)
            time.sleep(0.01)
        # A blocking write would take the 0.2 s write timeout, every time; a loaded machine may
        # delay a call now and then, so the bound is on the median, and no call takes that long.
        assert sorted(took)[10] < 0.05 and max(took) < 0.2, took
        assert wait_until(lambda: "time out" in d.health().reason), d.health()
        h = d.health()
        assert not h.ok and "time out" in h.reason and h.counters["write_timeouts"] >= 1, h
        assert d.connected and h.counters["port_errors"] == 0  # not taken for a vanished port
        t0 = time.monotonic()
        d.close()
        assert time.monotonic() - t0 < 3.0  # the STOP is waited for at most close_timeout
    finally:
        d.close()
        for fd in (filler, slave, master):
            os.close(fd)


def test_a_command_that_timed_out_goes_out_once_the_line_drains(tmp_path):
    master, slave, path, filler = full_pty()
    os.set_blocking(master, False)
    d = ArduinoRover(path, 57600)
    try:
        assert wait_until(lambda: d.connected)
        d.send(Command.FORWARD)
        stop = d.send(Command.STOP)
        # Opening delimiter, FORWARD, HELLO, then FORWARD again or STOP: all timed out
        assert wait_until(lambda: d.health().counters["write_timeouts"] >= 4), d.health()
        reader, commands = p.FrameReader(), []
        end = time.monotonic() + 3.0
        while time.monotonic() < end and not any(c.command_id == stop for c in commands):
            d.health()  # the executive is alive
            try:
                data = os.read(master, 65536)  # the line drains at last
            except BlockingIOError:
                data = b""
            commands += [m for item in reader.feed(data) if not isinstance(item, p.Rejected)
                         for m in [item[1]] if isinstance(m, p.CommandMsg)]
            time.sleep(0.01)
        ids = [c.command_id for c in commands]
        once = [c for i, c in enumerate(commands) if i == 0 or ids[i - 1] != c.command_id]  # resends
        assert [c.command for c in once] == [Command.FORWARD, Command.STOP]
        assert wait_until(lambda: "time out" not in d.health().reason), d.health()
    finally:
        d.close()
        for fd in (filler, slave, master):
            os.close(fd)


def test_command_before_handshake_is_refused(peer, tmp_path):
    peer.answer_hello = False
    d = ArduinoRover(peer.path, 57600)
    try:
        assert wait_until(lambda: d.connected and peer.hellos >= 1)
        h = d.health()
        assert not h.ok and "handshake" in h.reason
        seq = d.send(Command.FORWARD)
        assert wait_until(lambda: d.result(seq) == p.NO_HANDSHAKE)
        assert not d.health().ok
    finally:
        d.close()


def test_version_mismatch_is_reported(peer):
    peer.hello_version = 9
    d = ArduinoRover(peer.path, 57600)
    try:
        assert wait_until(lambda: "version 9" in d.health().reason), d.health()
        assert not d.health().ok
    finally:
        d.close()


def test_version_mismatch_is_retried_slowly(peer):
    peer.hello_version = 9
    d = ArduinoRover(peer.path, 57600, version_retry_period=0.2)
    try:
        assert wait_until(lambda: "version 9" in d.health().reason), d.health()
        n = peer.hellos
        peer.hello_version = p.VERSION  # the firmware has been updated
        assert wait_until(lambda: d.health().ok), d.health()
        assert peer.hellos > n
    finally:
        d.close()


def test_version_mismatch_is_forgotten_when_the_port_reopens(peer):
    peer.hello_version = 9
    d = ArduinoRover(peer.path, 57600, reconnect_period=0.1, version_retry_period=60.0)
    try:
        assert wait_until(lambda: "version 9" in d.health().reason), d.health()
        peer.vanish()
        assert wait_until(lambda: "not open" in d.health().reason), d.health()
        peer.hello_version = p.VERSION  # reflashed while unplugged
        peer.come_back()
        assert wait_until(lambda: d.health().ok), d.health()
    finally:
        d.close()


def test_stale_telemetry_on_the_executive_clock(peer):
    clock = ManualClock(100.0)
    d = ArduinoRover(peer.path, 57600, clock)
    try:
        assert wait_until(lambda: d.health().ok)
        peer.send_telemetry = False
        loops = peer.loops
        assert wait_until(lambda: peer.loops >= loops + 2)  # round its loop since: it sends no more
        frames = lambda: d.health().counters["telemetry_frames"]  # noqa: E731
        assert wait_until(lambda: peer.unread_by_driver() == 0)  # what was in flight has been read
        n = frames()
        while wait_until(lambda: frames() != n, 0.15):  # and taken in
            n = frames()
        clock.advance(0.3)
        h = d.health()
        assert not h.ok and "no telemetry for 0.3" in h.reason, h
        assert d.telemetry_age() == pytest.approx(0.3, abs=0.01)
        peer.send_telemetry = True
        assert wait_until(lambda: d.health().ok)
    finally:
        d.close()


def test_silent_rover_wall_clock(peer, rover):
    assert wait_until(lambda: healthy(rover))
    peer.send_telemetry = False
    assert wait_until(lambda: "no telemetry" in rover.health().reason, )
    assert not rover.health().ok


def test_rover_faults_make_link_not_ok(peer, rover):
    assert wait_until(lambda: healthy(rover))
    peer.flags |= p.FLAG["watchdog_stop"] | p.FLAG["gyro_missing"]
    assert wait_until(lambda: not rover.health().ok)
    h = rover.health()
    assert h.reason == "rover reports gyro_missing, watchdog_stop"
    assert {"gyro_missing", "watchdog_stop"} <= rover.telemetry().faults
    peer.flags = 0
    assert wait_until(lambda: healthy(rover))
    peer.flags = p.FLAG["pose_invalid"] | p.FLAG["encoder1_invalid"] | p.FLAG["encoder2_invalid"]
    assert wait_until(lambda: not rover.telemetry().pose_valid)
    assert healthy(rover)  # the guard judges the pose; the link itself is fine


def test_sequence_gaps_are_counted_as_drops(peer, rover):
    assert wait_until(lambda: healthy(rover))
    peer.seq_skip = 3
    assert wait_until(lambda: rover.health().counters["drops"] == 3)
    peer.seq_skip = 5
    assert wait_until(lambda: rover.health().counters["drops"] == 8)
    assert healthy(rover)
    # PROTOCOL.md: a jump of more than 1000 is a restart of the rover, up to 1000 lost frames
    peer.seq_skip = 1000
    assert wait_until(lambda: rover.health().counters["drops"] == 1008)
    peer.seq_skip = 1001
    assert wait_until(lambda: rover.health().counters["seq_jumps"] == 1)
    assert rover.health().counters["drops"] == 1008


def test_partial_frames_and_garbage_are_rejected_then_recovered(peer, rover):
    assert wait_until(lambda: healthy(rover))
    good = p.encode(peer.telemetry_msg(), 999)
    msg_type, body = p.body_of(peer.telemetry_msg())
    payload = bytes([msg_type, 0xE8, 0x03]) + body
    crc = p.frame_crc(payload) ^ 0x0100  # a corrupted CRC on a well-framed frame
    # One write, so the peer's own telemetry cannot land in the middle of the injected bytes.
    peer.write_raw(good[: len(good) // 2] + b"\x00"  # a frame cut in the middle, then the next one
                   + p.cobs_encode(payload + crc.to_bytes(4, "little")) + b"\x00"
                   + b"\xde\xad\xbe\xef" * 20 + b"\x00")
    counters = lambda: rover.health().counters  # noqa: E731
    assert wait_until(lambda: counters()["framing_errors"] + counters()["crc_errors"] >= 3)
    assert counters()["crc_errors"] >= 1
    n = rover.health().counters["telemetry_frames"]
    assert wait_until(lambda: rover.health().counters["telemetry_frames"] > n + 3)
    assert healthy(rover)


def test_firmware_reset_is_noticed_and_recovered(peer, rover):
    assert wait_until(lambda: healthy(rover))
    rover.send(Command.FORWARD)
    assert wait_until(lambda: rover.telemetry().state == Command.FORWARD)
    peer.answer_hello = False
    peer.reboot(boot_id=8)
    assert wait_until(lambda: "firmware reset" in rover.health().reason), rover.health()
    assert not rover.health().ok and rover.health().counters["firmware_resets"] == 1
    time.sleep(0.3)
    assert not rover.health().ok  # stays not ok until a new handshake
    peer.answer_hello = True
    assert wait_until(lambda: healthy(rover))
    assert rover.hello_ack.boot_id == 8


def test_reset_with_same_boot_id_noticed_by_uptime(peer, rover):
    assert wait_until(lambda: healthy(rover))
    assert wait_until(lambda: rover.health().counters["rover_uptime_ms"] > 300)
    peer.answer_hello = False
    peer.reboot(no_host=False)  # same boot id, no_host clear: only the uptime tells
    assert wait_until(lambda: "uptime went back" in rover.health().reason), rover.health()
    assert "firmware reset" in rover.health().reason


def test_uptime_wrap_after_49_days_is_not_a_reset(peer, rover):
    assert wait_until(lambda: healthy(rover))
    uptime = lambda: rover.health().counters["rover_uptime_ms"]  # noqa: E731
    peer.set_uptime(2**31)  # two steps forward of less than half the range each
    assert wait_until(lambda: uptime() >= 2**31)
    peer.set_uptime(2**32 - 1500)  # 1.5 s before the wrap: time for a loaded machine to see it
    assert wait_until(lambda: uptime() >= 2**32 - 1500)
    assert wait_until(lambda: uptime() < 2**31)  # millis() wrapped
    keep_calling(rover, 0.2)
    h = rover.health()
    assert h.ok and h.counters["firmware_resets"] == 0, h


def test_port_vanishes_and_returns(peer, rover):
    assert wait_until(lambda: healthy(rover))
    peer.vanish()
    assert wait_until(lambda: "not open" in rover.health().reason), rover.health()
    h = rover.health()
    assert not h.ok and peer.path in h.reason
    assert rover.send(Command.STOP) > 0  # never raises; the command is dropped and counted
    assert rover.health().counters["send_dropped"] >= 1
    time.sleep(0.3)
    peer.reboot(boot_id=9)  # unplugging the USB serial resets the Arduino
    peer.come_back()
    assert wait_until(lambda: healthy(rover)), rover.health()
    h = rover.health()
    assert h.counters["reconnects"] >= 1 and h.counters["handshakes"] == 2
    assert h.counters["firmware_resets"] == 1  # a new boot id after the reconnection


def test_port_missing_at_start_fails_within_the_connect_timeout(tmp_path):
    port = str(tmp_path / "ttyUSB9")
    t0 = time.monotonic()
    with pytest.raises(DeviceError) as err:
        ArduinoRover(port, 57600, reconnect_period=0.1, connect_timeout=0.5)
    assert 0.45 < time.monotonic() - t0 < 1.5
    assert port in str(err.value) and "within 0.5 s" in str(err.value) and "open failed" in str(err.value)
    assert err.value.device == f"serial port {port}"


def test_port_appearing_within_the_connect_timeout_is_used(tmp_path):
    def late_peer():
        time.sleep(0.4)
        box.append(RoverPeer(tmp_path))

    box: list[RoverPeer] = []
    threading.Thread(target=late_peer).start()
    d = ArduinoRover(str(tmp_path / "ttyAROA"), 57600, reconnect_period=0.1, connect_timeout=3.0)
    try:
        assert wait_until(lambda: d.health().ok), d.health()
    finally:
        d.close()
        box[0].close()


def test_close_sends_stop(peer):
    d = ArduinoRover(peer.path, 57600)
    assert wait_until(lambda: d.health().ok)
    d.send(Command.FORWARD)
    d.close()
    assert wait_until(lambda: peer.commands and peer.commands[-1].command == Command.STOP)
    assert not d.connected


def test_loop_url_does_not_break():
    d = ArduinoRover("loop://", 57600)
    try:
        assert wait_until(lambda: d.connected and d.health().counters["hellos_sent"] >= 1)
        h = d.health()
        assert not h.ok and "handshake" in h.reason  # our own frames echo back; not a rover
        assert d.send(Command.STOP) == 1
        assert wait_until(lambda: d.health().counters["commands_sent"] == 1)
        keep_calling(d, 0.1)  # the echoes have come back by now
        h = d.health()
        assert h.counters["crc_errors"] == 0 and h.counters["framing_errors"] == 0
    finally:
        d.close()


def test_spy_url_on_a_pty(peer, tmp_path):
    log = tmp_path / "spy.txt"
    d = ArduinoRover(f"spy://{peer.path}?file={log}", 57600)
    try:
        assert wait_until(lambda: d.health().ok), d.health()
    finally:
        d.close()
    text = log.read_text()
    assert "TX" in text and "RX" in text


def test_command_id_wraps_without_zero():
    assert wire_command_id(1) == 1 and wire_command_id(65535) == 65535 and wire_command_id(65536) == 1
    assert unwrap_command_id(1, 65536) == 65536
    assert unwrap_command_id(65535, 65536) == 65535
    assert unwrap_command_id(0, 10) == 0


def test_serial_exception_in_factory_is_reported(tmp_path):
    def broken():
        raise serial.SerialException("could not open port /dev/ttyUSB9: permission denied")
    with pytest.raises(DeviceError, match="permission denied"):
        ArduinoRover("/dev/ttyUSB9", 57600, serial_factory=broken, connect_timeout=0.2)


def test_garbage_only_names_the_baud_rate(peer):
    # At the wrong baud rate every byte is garbage: the reason says what to check.
    peer.answer_hello = False
    peer.send_telemetry = False
    d = ArduinoRover(peer.path, 115200)
    try:
        assert wait_until(lambda: d.connected)
        for _ in range(8):
            peer.write_raw(b"\x00\x91\x12\xf0\x66\x00")
        assert wait_until(lambda: "baud rate 115200" in d.health().reason), d.health()
        assert "57600" in d.health().reason and not d.health().ok
    finally:
        d.close()


def test_unrepresentable_parameter_does_not_raise(peer, rover):
    assert wait_until(lambda: healthy(rover))
    seq = rover.send(Command.TURN_LEFT, 1e300)
    assert wait_until(lambda: len(peer.commands) >= 1)
    assert peer.commands[-1].command_id == seq and math.isinf(peer.commands[-1].parameter)


def test_lost_acks_are_resent_and_the_command_runs_once(peer, rover):
    assert wait_until(lambda: healthy(rover))
    peer.acks_to_drop = 2
    seq = rover.send(Command.FORWARD, 0.2)
    assert wait_until(lambda: rover.result(seq) == p.TAKEN)
    sent = [c for c in peer.received if c.command_id == seq]
    assert len(sent) == 3 and len({c.issued_ms for c in sent}) == 1  # the same command, its first stamp
    assert [c.command_id for c in peer.commands].count(seq) == 1
    gaps = [(b.issued_ms - a.issued_ms) for a, b in zip(sent, sent[1:])]
    assert gaps == [0, 0]
    c = rover.health().counters
    assert c["resends"] == 2 and c["acks"] == 1 and c["acks_missing"] == 0 and c["ack_ratio"] == 1.0
    assert rover.health().ok


def test_missing_acks_are_counted_and_make_the_link_not_ok(peer, rover):
    assert wait_until(lambda: healthy(rover))
    peer.acks_to_drop = 10**6
    for _ in range(3):
        seq = rover.send(Command.STOP)
        keep_calling(rover, 0.45)  # longer than the rover's command age limit (0.3 s)
        assert rover.result(seq) is None
    h = rover.health()
    assert not h.ok and "3 commands in a row were not acknowledged within 0.3 s" in h.reason, h
    assert h.counters["acks_missing"] == 3 and h.counters["ack_ratio"] == 0.0
    # Each was written once and resent while younger than 0.3 s: every 0.08 s, 3 or 4 writes
    per_command = [sum(1 for c in peer.received if c.command_id == i) for i in (1, 2, 3)]
    assert all(3 <= n <= 5 for n in per_command), per_command
    peer.acks_to_drop = 0
    seq = rover.send(Command.STOP)
    assert wait_until(lambda: rover.result(seq) == p.TAKEN and rover.health().ok), rover.health()


def test_a_newer_command_supersedes_the_resends_of_an_older_one(peer, rover):
    assert wait_until(lambda: healthy(rover))
    peer.acks_to_drop = 10**6
    first = rover.send(Command.FORWARD)
    keep_calling(rover, 0.1)
    second = rover.send(Command.STOP)
    n_first = sum(1 for c in peer.received if c.command_id == first)
    keep_calling(rover, 0.4)
    assert sum(1 for c in peer.received if c.command_id == first) == n_first  # no more resends
    assert sum(1 for c in peer.received if c.command_id == second) >= 3
    c = rover.health().counters
    assert c["commands_superseded"] == 1 and c["acks_missing"] == 2  # both went unanswered


def test_commands_faster_than_the_age_limit_still_count_their_missing_acks(peer, rover):
    # A new command every 0.1 s supersedes the last before its age runs out: unanswered, each is
    # still a missing ACK, and the link is not ok.
    assert wait_until(lambda: healthy(rover))
    peer.acks_to_drop = 10**6
    for _ in range(6):
        rover.send(Command.FORWARD)
        keep_calling(rover, 0.1)
    keep_calling(rover, 0.4)
    h = rover.health()
    assert h.counters["acks_missing"] == 6 and not h.ok and "not acknowledged" in h.reason, h


def test_an_old_firmware_is_named(peer):
    # A rover of protocol version 1 (CRC-16): its frames are not taken, and the reason says why.
    peer.answer_hello = False
    peer.send_telemetry = False
    d = ArduinoRover(peer.path, 57600)
    try:
        body = bytes(37)
        payload = bytes([p.TELEMETRY, 1, 0]) + body
        v1 = p.cobs_encode(payload + p.crc16_xmodem(payload).to_bytes(2, "little")) + b"\x00"
        for _ in range(3):
            peer.write_raw(b"\x00" + v1)
            time.sleep(0.05)
        assert wait_until(lambda: "protocol version 1" in d.health().reason), d.health()
        assert d.health().counters["version1_frames"] >= 3 and d.health().counters["crc_errors"] == 0
    finally:
        d.close()
