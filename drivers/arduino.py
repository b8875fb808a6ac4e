"""The rover's Arduino over its serial link (``firmware/PROTOCOL.md``), as a :class:`RoverDriver`.

A background thread owns the port: it reads and decodes frames, writes every frame (``send`` only
queues its command), sends the handshake and the heartbeats, resends unacknowledged commands, and
reopens the port when it disappears. ``send``, ``telemetry`` and ``health`` only take a lock and
never wait for the line, so a behaviour-tree tick is never blocked. Three small state machines do
the bookkeeping: the session (``arduino_session``), the outbox with its acks and resends
(``arduino_outbox``) and the telemetry with its reset detection (``arduino_telemetry``).

The port must open within ``connect_timeout`` when the driver starts, or it raises
:class:`DeviceError` naming the port: a mission does not wait for its time limit on a port that is
not there. A port lost later is reopened every ``reconnect_period`` while the executive, seeing the
link not ok, holds STOP.

Heartbeats go out only while the executive is alive: once it has made no ``send``, ``health`` or
``telemetry`` call for ``executive_timeout`` (0.3 s) they stop, so the firmware's 0.5 s watchdog
stops the motors when the executive hangs, even though this thread runs on.

Two time lines are used on purpose: telemetry stamps and ages are on the executive's ``clock``
(what the safety guard compares), while the link's own timers (heartbeat, handshake retry,
reconnect, resends, round-trip time, the host ms stamps) are on the monotonic wall clock, because
the firmware's watchdog runs in real time whatever the executive's clock does.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any, Callable, Iterable

import serial

from aroa_bt.core.clock import Clock, WallClock
from aroa_bt.core.errors import DeviceError
from aroa_bt.core.params import Params

from . import protocol as p
from .arduino_outbox import Outbox, host_ms, unwrap_command_id, wire_command_id
from .arduino_session import Session
from .arduino_telemetry import TelemetryTracker
from .rover import Command, LinkHealth, Telemetry

__all__ = ["ArduinoRover", "DEFAULT_BAUD", "FATAL_FAULTS", "unwrap_command_id", "wire_command_id"]

#: Rover flags that make the link not ok: the rover cannot be trusted to move as commanded.
FATAL_FAULTS = frozenset({"gyro_missing", "roboclaw_no_ack", "watchdog_stop", "ir_fault"})

DEFAULT_BAUD = 57600  # firmware/PROTOCOL.md
_DEFAULTS = Params()


class ArduinoRover:
    """The rover's Arduino on ``port`` (a device path or a pyserial URL such as ``loop://``).

    Health is ok only while the port is open, the handshake is done with a firmware of this
    protocol version, writes go through, telemetry is fresher than ``telemetry_timeout`` (on
    ``clock``), fewer than ``missing_ack_limit`` commands in a row went unacknowledged, and the
    rover reports none of ``fatal_faults``. Heartbeats are sent only while the executive has called
    ``send``, ``health`` or ``telemetry`` within ``executive_timeout`` (wall clock). After a
    HELLO_ACK of another version, HELLO is retried every ``version_retry_period``; reopening the
    port starts afresh. ``command_max_age`` is used until the rover's HELLO_ACK gives its own.
    """

    def __init__(self, port: str, baud: int = DEFAULT_BAUD, clock: Clock | None = None, *,
                 telemetry_timeout: float = 0.25, heartbeat_period: float = 0.1,
                 hello_period: float = 0.5, reconnect_period: float = 0.5,
                 connect_timeout: float = _DEFAULTS.connect_timeout,
                 resend_period: float = _DEFAULTS.command_resend_period,
                 command_max_age: float = 0.3,
                 missing_ack_limit: int = int(_DEFAULTS.missing_ack_limit),
                 executive_timeout: float = 0.3, version_retry_period: float = 2.0,
                 close_timeout: float = 0.5, fatal_faults: Iterable[str] = FATAL_FAULTS,
                 serial_factory: Callable[..., Any] | None = None) -> None:
        self.port = port
        self.baud = baud
        self.clock: Clock = clock or WallClock()
        self.telemetry_timeout = telemetry_timeout
        self.heartbeat_period = heartbeat_period
        self.reconnect_period = reconnect_period
        self.executive_timeout = executive_timeout
        self.close_timeout = close_timeout
        self.fatal_faults = frozenset(fatal_faults)
        self._factory = serial_factory or self._open_port

        self._lock = threading.Lock()  # the state below
        self.counters: dict[str, float] = {k: 0.0 for k in (
            "crc_errors", "framing_errors", "heartbeats_sent", "reconnects", "port_errors",
            "write_timeouts", "version1_frames")}
        self._session = Session(port, self.counters, hello_period, version_retry_period)
        self._outbox = Outbox(self.counters, resend_period, command_max_age, missing_ack_limit)
        self._telemetry = TelemetryTracker(self.counters)
        self._ser: Any = None
        self._port_error = "not opened yet"
        self._next_open = 0.0
        self._reader = p.FrameReader()
        self._tx_seq = 0  # link thread only: it is the one writer, so frames go out in seq order
        self._write_error = ""
        self._resync = False  # a write was cut short: the next one starts with a delimiter
        self._last_call = time.monotonic()  # the executive's last send/health/telemetry (wall)
        self._last_heartbeat = -math.inf
        self._ever_opened = False

        self._first_open(connect_timeout)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"arduino-link {port}", daemon=True)
        self._thread.start()

    def _first_open(self, timeout: float) -> None:
        """Open the port, retrying every ``reconnect_period``, or raise DeviceError after ``timeout``."""
        end = time.monotonic() + timeout
        while True:
            if self._try_open():
                return
            left = end - time.monotonic()
            if left <= 0:
                raise DeviceError(f"serial port {self.port}",
                                  f"did not open within {timeout:g} s ({self._port_error}); is the rover's "
                                  f"USB cable plugged in, and is this the port it appears as?")
            time.sleep(min(self.reconnect_period, left))

    # --- RoverDriver ------------------------------------------------------------------------

    def send(self, command: Command, parameter: float = 0.0) -> int:
        """Queue a command for the link thread (no wait for the line or its ACK); returns its number 1, 2, ..."""
        command = Command(command)
        value = float(parameter)
        if math.isfinite(value) and abs(value) > 3.0e38:
            value = math.copysign(math.inf, value)  # beyond float32: the rover answers BAD_PARAMETER
        with self._lock:
            now = time.monotonic()
            self._last_call = now
            return self._outbox.add(command, value, now, self._ser is not None)

    def telemetry(self) -> Telemetry | None:
        with self._lock:
            self._last_call = time.monotonic()
            return self._telemetry.latest

    def health(self) -> LinkHealth:
        with self._lock:
            self._last_call = time.monotonic()
            counters = dict(self.counters)
            age = self._age()
            counters["telemetry_age_s"] = age if age is not None else math.inf
            reason = self._problem(age)
            return LinkHealth(ok=not reason, reason=reason, counters=counters)

    def close(self) -> None:
        """Send STOP if the port is open (waiting at most ``close_timeout`` for the link thread to
        write it), then stop the link thread and close the port."""
        if self._ser is not None and self._thread.is_alive():
            n = self.send(Command.STOP)
            end = time.monotonic() + self.close_timeout
            while time.monotonic() < end and self._outbox.last_written < n:
                time.sleep(0.005)
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._drop_port("closed")

    # --- extras for the guard and the tests ------------------------------------------------

    def telemetry_age(self) -> float | None:
        """Seconds (executive clock) since the latest telemetry, None before the first."""
        with self._lock:
            return self._age()

    def result(self, seq: int) -> int | None:
        """The ACK result of command ``seq`` (``protocol.TAKEN``...), None if not acknowledged."""
        with self._lock:
            return self._outbox.results.get(seq)

    @property
    def hello_ack(self) -> p.HelloAck | None:
        with self._lock:
            return self._session.hello_ack

    @property
    def connected(self) -> bool:
        return self._ser is not None

    # --- health -----------------------------------------------------------------------------

    def _age(self) -> float | None:
        latest = self._telemetry.latest
        if latest is None:
            return None
        return max(0.0, self.clock.now() - latest.stamp)

    def _problem(self, age: float | None) -> str:
        if self._ser is None:
            return f"port {self.port} is not open ({self._port_error}); retrying every {self.reconnect_period:g} s"
        if self._write_error:
            return self._write_error
        bad = self.counters["crc_errors"] + self.counters["framing_errors"]
        reason = self._session.problem(bad, self.baud, DEFAULT_BAUD)
        if reason:
            return reason
        if age is None:
            return f"no telemetry yet since the handshake on {self.port}"
        if age > self.telemetry_timeout:
            return f"no telemetry for {age:.2f} s on {self.port} (timeout {self.telemetry_timeout:g} s)"
        reason = self._outbox.problem()
        if reason:
            return f"{reason} on {self.port}"
        faults = sorted(self._telemetry.flags & self.fatal_faults)
        if faults:
            return "rover reports " + ", ".join(faults)
        return ""

    # --- the link thread --------------------------------------------------------------------

    def _open_port(self) -> Any:
        # A short read timeout: queued commands wait at most that long for the thread to write them.
        return serial.serial_for_url(self.port, baudrate=self.baud, timeout=0.01, write_timeout=0.2)

    def _run(self) -> None:
        while not self._stop.is_set():
            ser = self._ser
            if ser is None:
                now = time.monotonic()
                if now < self._next_open:
                    self._stop.wait(min(0.05, self._next_open - now))
                elif not self._try_open():
                    self._stop.wait(0.02)
                continue
            try:
                data = ser.read(max(1, min(ser.in_waiting, 4096)))
            except Exception as exc:  # noqa: BLE001 - any failure of the port means it is gone
                self._drop_port(f"read failed: {exc}")
                continue
            if data:
                self._receive(data)
            self._periodic()
            self._flush_outbox()

    def _try_open(self) -> bool:
        self._next_open = time.monotonic() + self.reconnect_period
        try:
            ser = self._factory()
        except Exception as exc:  # noqa: BLE001 - reported in health, retried
            with self._lock:
                self._port_error = f"open failed: {exc}"
            return False
        try:
            ser.reset_input_buffer()  # bytes queued before we opened are old news, not telemetry
        except Exception:  # noqa: BLE001 - not every URL handler supports it
            pass
        with self._lock:
            if self._ever_opened:
                self.counters["reconnects"] += 1
            self._ever_opened = True
            self._ser = ser
            self._reader = p.FrameReader()
            self._session.reopened()
            self._telemetry.new_session()
            self._write_error = ""
        self._resync = False
        self._write(b"\x00")  # ends whatever partial frame the rover's receiver holds
        return True

    def _drop_port(self, reason: str) -> None:
        with self._lock:
            ser, self._ser = self._ser, None
            self._outbox.drop_all()  # not written: dropped, as a send() while the port is gone
        if ser is not None:
            try:
                ser.close()
            except Exception:  # noqa: BLE001 - it is already gone
                pass
        with self._lock:
            if reason != "closed" and ser is not None:
                self.counters["port_errors"] += 1
            self._port_error = reason
            self._session.lost()
            self._next_open = time.monotonic() + self.reconnect_period

    def _periodic(self) -> None:
        now = time.monotonic()
        with self._lock:
            self._outbox.due(now)
            hello = self._session.hello_due(now)
            handshaken = self._session.handshaken
            executive_alive = now - self._last_call <= self.executive_timeout
        if hello:
            self._write_msg(p.Hello(p.VERSION, host_ms(now)))
        # No heartbeat for a hung executive: the rover's watchdog must see the silence.
        if handshaken and executive_alive and now - self._last_heartbeat >= self.heartbeat_period:
            self._last_heartbeat = now
            if self._write_msg(p.Heartbeat(host_ms(now))):
                with self._lock:
                    self.counters["heartbeats_sent"] += 1

    def _flush_outbox(self) -> None:
        """Write the queued commands and resends, oldest first. One that timed out is tried again on
        the next pass (it may be the STOP); the port vanishing drops them all."""
        while True:
            with self._lock:
                item = self._outbox.next_to_write()
            if item is None:
                return
            n, msg = item
            ok = self._write_msg(msg)
            with self._lock:
                if ok:
                    self._outbox.written(n, time.monotonic())
                elif self._ser is not None:
                    self._outbox.put_back(n)
                    return
                else:
                    return  # _drop_port has dropped the rest

    def _write_msg(self, msg: p.Message) -> bool:
        seq = self._tx_seq
        self._tx_seq = (seq + 1) & 0xFFFF
        return self._write(p.encode(msg, seq))

    def _write(self, data: bytes) -> bool:
        ser = self._ser
        if ser is None:
            return False
        if self._resync:
            data = b"\x00" + data
        try:
            ser.write(data)
        except serial.SerialTimeoutException:
            # The line does not drain: not ok, but the port is still there. Closing it would reset
            # a real Arduino (DTR) for nothing.
            self._resync = True
            with self._lock:
                self.counters["write_timeouts"] += 1
                self._write_error = f"writes to {self.port} time out (the line does not drain)"
            return False
        except Exception as exc:  # noqa: BLE001 - any other failure of the port means it is gone
            self._drop_port(f"write failed: {exc}")
            return False
        self._resync = False
        if self._write_error:
            with self._lock:
                self._write_error = ""
        return True

    # --- reception --------------------------------------------------------------------------

    def _receive(self, data: bytes) -> None:
        stamp = self.clock.now()
        now = time.monotonic()
        items = self._reader.feed(data)
        with self._lock:
            for item in items:
                if isinstance(item, p.Rejected):
                    if item.kind in ("crc", "partial") and p.is_version1_frame(item.block):
                        self.counters["version1_frames"] += 1
                        self._session.on_version1_frame()
                    elif item.kind == "crc":
                        self.counters["crc_errors"] += 1
                    elif item.kind == "framing":
                        self.counters["framing_errors"] += 1
                    continue
                frame, msg = item
                if isinstance(msg, p.TelemetryMsg):
                    self._on_telemetry(frame, msg, stamp)
                elif isinstance(msg, p.Ack):
                    self._telemetry.track_seq(frame.seq)
                    self._outbox.on_ack(msg, now)
                elif isinstance(msg, p.HelloAck):
                    self._telemetry.new_session()
                    self._telemetry.track_seq(frame.seq)
                    if self._session.on_hello_ack(msg):
                        self._outbox.max_age = msg.command_max_age_ms / 1000.0 or self._outbox.max_age
                        self._last_heartbeat = -math.inf
                # Host-to-rover types (e.g. our own frames on loop://) are not for us: ignored.

    def _on_telemetry(self, frame: p.Frame, msg: p.TelemetryMsg, stamp: float) -> None:
        session = self._session
        if session.handshaken:
            why = self._telemetry.reset_seen(msg, session.boot_id)
            if why:
                session.on_reset(why)
                self._telemetry.new_session()
        if self._telemetry.on_telemetry(frame, msg, stamp, self._outbox.sent):
            if session.handshaken and "no_host" not in msg.flag_names():
                session.fresh = True
