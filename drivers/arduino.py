"""The rover's Arduino over its serial link (``firmware/PROTOCOL.md``), as a :class:`RoverDriver`.

A background thread owns the port: it reads and decodes frames, writes every frame (``send`` only
queues its command), sends the handshake and the heartbeats, and reopens the port when it
disappears. ``send``, ``telemetry`` and ``health`` only take a lock and never wait for the line, so
a behaviour-tree tick is never blocked.

Heartbeats go out only while the executive is alive: once it has made no ``send``, ``health`` or
``telemetry`` call for ``executive_timeout`` (0.3 s) they stop, so the firmware's 0.5 s watchdog
stops the motors when the executive hangs, even though this thread runs on.

Two time lines are used on purpose: telemetry stamps and ages are on the executive's ``clock``
(what the safety guard compares), while the link's own timers (heartbeat, handshake retry,
reconnect, round-trip time) are on the monotonic wall clock, because the firmware's watchdog runs
in real time whatever the executive's clock does.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict, deque
from typing import Any, Callable, Iterable

import serial

from aroa_bt.clock import Clock, WallClock
from aroa_bt.frames import wrap_deg

from . import protocol as p
from .rover import Command, LinkHealth, Pose, Telemetry

#: Rover flags that make the link not ok: the rover cannot be trusted to move as commanded.
FATAL_FAULTS = frozenset({"gyro_missing", "roboclaw_no_ack", "watchdog_stop", "ir_fault"})

DEFAULT_BAUD = 57600  # firmware/PROTOCOL.md
_SEQ_JUMP = 1000  # a seq step larger than this is a restart of the sender, not lost frames
_OUTBOX_MAX = 32  # commands queued for the link thread; beyond, the oldest is dropped (counted)


def unwrap_command_id(wire_id: int, sent: int) -> int:
    """The host's command number for a 16-bit wire id (1..65535), given ``sent`` commands so far."""
    if wire_id == 0 or sent < wire_id:
        return wire_id
    return wire_id + ((sent - wire_id) // 65535) * 65535


def wire_command_id(n: int) -> int:
    return ((n - 1) % 65535) + 1


class ArduinoRover:
    """The rover's Arduino on ``port`` (a device path or a pyserial URL such as ``loop://``).

    Health is ok only while the port is open, the handshake is done with a firmware of this
    protocol version, writes go through, telemetry is fresher than ``telemetry_timeout`` (on
    ``clock``) and the rover reports none of ``fatal_faults``. Heartbeats are sent only while the
    executive has called ``send``, ``health`` or ``telemetry`` within ``executive_timeout``
    (wall clock). After a HELLO_ACK of another version, HELLO is retried every
    ``version_retry_period``; reopening the port starts afresh.
    """

    def __init__(self, port: str, baud: int = DEFAULT_BAUD, clock: Clock | None = None, *,
                 telemetry_timeout: float = 0.25, heartbeat_period: float = 0.1,
                 hello_period: float = 0.5, reconnect_period: float = 0.5, ack_timeout: float = 0.5,
                 executive_timeout: float = 0.3, version_retry_period: float = 2.0,
                 close_timeout: float = 0.5, fatal_faults: Iterable[str] = FATAL_FAULTS,
                 serial_factory: Callable[..., Any] | None = None) -> None:
        self.port = port
        self.baud = baud
        self.clock: Clock = clock or WallClock()
        self.telemetry_timeout = telemetry_timeout
        self.heartbeat_period = heartbeat_period
        self.hello_period = hello_period
        self.reconnect_period = reconnect_period
        self.ack_timeout = ack_timeout
        self.executive_timeout = executive_timeout
        self.version_retry_period = version_retry_period
        self.close_timeout = close_timeout
        self.fatal_faults = frozenset(fatal_faults)
        self._factory = serial_factory or self._open_port

        self._lock = threading.Lock()  # the state below
        self._ser: Any = None
        self._port_error = "not opened yet"
        self._next_open = 0.0
        self._reader = p.FrameReader()
        self._tx_seq = 0  # link thread only: it is the one writer, so frames go out in seq order
        self._outbox: deque[tuple[int, p.CommandMsg]] = deque()  # (command number, message)
        self._last_written = 0  # number of the last command written or dropped by the link thread
        self._write_error = ""
        self._resync = False  # a write was cut short: the next one starts with a delimiter
        self._last_call = time.monotonic()  # the executive's last send/health/telemetry (wall)
        self._handshaken = False
        self._fresh_session = False
        self._version_error = ""
        self._reset_reason = ""
        self._boot_id: int | None = None
        self._last_uptime: int | None = None
        self._hello_ack: p.HelloAck | None = None
        self._last_hello = -math.inf
        self._last_heartbeat = -math.inf
        self._rx_seq: int | None = None
        self._telemetry: Telemetry | None = None
        self._last_flags: frozenset[str] = frozenset()
        self._commands_sent = 0
        self._pending: OrderedDict[int, float] = OrderedDict()  # command number -> wall time sent
        self._results: OrderedDict[int, int] = OrderedDict()  # command number -> ACK result
        self._rtt_sum = 0.0
        self._rtt_n = 0
        self._ever_opened = False
        self.counters: dict[str, float] = {k: 0.0 for k in (
            "crc_errors", "framing_errors", "drops", "seq_jumps", "telemetry_frames", "acks",
            "commands_rejected", "ack_timeouts", "rtt_last_s", "rtt_max_s", "rtt_mean_s",
            "commands_sent", "heartbeats_sent", "hellos_sent", "handshakes", "firmware_resets",
            "reconnects", "port_errors", "send_dropped", "write_timeouts", "rover_rx_bad",
            "rover_rx_gaps", "rover_uptime_ms")}

        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"arduino-link {port}", daemon=True)
        self._thread.start()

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
            self._commands_sent += 1
            n = self._commands_sent
            self.counters["commands_sent"] += 1
            if self._ser is None:
                self.counters["send_dropped"] += 1
                self._last_written = n
                return n
            if len(self._outbox) >= _OUTBOX_MAX:  # the line is stuck; the newest command matters most
                old, _ = self._outbox.popleft()
                self._pending.pop(old, None)
                self.counters["send_dropped"] += 1
            self._outbox.append((n, p.CommandMsg(wire_command_id(n), int(command), value)))
            self._pending[n] = now
            while len(self._pending) > 256:
                self._pending.popitem(last=False)
        return n

    def telemetry(self) -> Telemetry | None:
        with self._lock:
            self._last_call = time.monotonic()
            return self._telemetry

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
            while time.monotonic() < end and self._last_written < n:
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
            return self._results.get(seq)

    @property
    def hello_ack(self) -> p.HelloAck | None:
        with self._lock:
            return self._hello_ack

    @property
    def connected(self) -> bool:
        return self._ser is not None

    # --- health -----------------------------------------------------------------------------

    def _age(self) -> float | None:
        if self._telemetry is None:
            return None
        return max(0.0, self.clock.now() - self._telemetry.stamp)

    def _problem(self, age: float | None) -> str:
        if self._ser is None:
            return f"port {self.port} is not open ({self._port_error}); retrying every {self.reconnect_period:g} s"
        if self._write_error:
            return self._write_error
        if self._version_error:
            return self._version_error
        if self._reset_reason:
            return self._reset_reason
        if not self._handshaken:
            reason = f"no handshake yet with the rover on {self.port} (HELLO not answered)"
            bad = self.counters["crc_errors"] + self.counters["framing_errors"]
            if bad >= 5:
                reason += (f"; {bad:g} bad frames received: does the baud rate {self.baud} match "
                           f"the firmware's ({DEFAULT_BAUD})?")
            return reason
        if age is None or not self._fresh_session:
            return f"no telemetry yet since the handshake on {self.port}"
        if age > self.telemetry_timeout:
            return f"no telemetry for {age:.2f} s on {self.port} (timeout {self.telemetry_timeout:g} s)"
        bad = sorted(self._last_flags & self.fatal_faults)
        if bad:
            return "rover reports " + ", ".join(bad)
        return ""

    # --- the link thread --------------------------------------------------------------------

    def _open_port(self) -> Any:
        # A short read timeout: queued commands wait at most that long for the thread to write them.
        return serial.serial_for_url(self.port, baudrate=self.baud, timeout=0.01, write_timeout=0.2)

    def _run(self) -> None:
        while not self._stop.is_set():
            ser = self._ser
            if ser is None:
                self._try_open()
                continue
            try:
                data = ser.read(max(1, min(ser.in_waiting, 4096)))
            except Exception as exc:  # noqa: BLE001 - any failure of the port means it is gone
                self._drop_port(f"read failed: {exc}")
                continue
            if data:
                self._receive(data)
            self._flush_outbox()
            self._periodic()

    def _try_open(self) -> None:
        now = time.monotonic()
        if now < self._next_open:
            self._stop.wait(min(0.05, self._next_open - now))
            return
        self._next_open = now + self.reconnect_period
        try:
            ser = self._factory()
        except Exception as exc:  # noqa: BLE001 - reported in health, retried
            with self._lock:
                self._port_error = f"open failed: {exc}"
            self._stop.wait(0.02)
            return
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
            self._handshaken = False
            self._version_error = ""  # the firmware may have been flashed meanwhile: ask again
            self._write_error = ""
            self._rx_seq = None
            self._last_hello = -math.inf
        self._resync = False
        self._write(b"\x00")  # ends whatever partial frame the rover's receiver holds

    def _drop_port(self, reason: str) -> None:
        with self._lock:
            ser, self._ser = self._ser, None
            while self._outbox:  # not written: dropped, as a send() while the port is gone
                n, _ = self._outbox.popleft()
                self._pending.pop(n, None)
                self.counters["send_dropped"] += 1
                self._last_written = n
        if ser is not None:
            try:
                ser.close()
            except Exception:  # noqa: BLE001 - it is already gone
                pass
        with self._lock:
            if reason != "closed" and ser is not None:
                self.counters["port_errors"] += 1
            self._port_error = reason
            self._handshaken = False
            self._next_open = time.monotonic() + self.reconnect_period

    def _periodic(self) -> None:
        now = time.monotonic()
        with self._lock:
            for n, sent in list(self._pending.items()):
                if now - sent <= self.ack_timeout:
                    break
                del self._pending[n]
                self.counters["ack_timeouts"] += 1
            handshaken, version_error = self._handshaken, self._version_error
            executive_alive = now - self._last_call <= self.executive_timeout
        hello_period = self.version_retry_period if version_error else self.hello_period
        if not handshaken and now - self._last_hello >= hello_period:
            self._last_hello = now
            if self._write_msg(p.Hello()):
                with self._lock:
                    self.counters["hellos_sent"] += 1
        # No heartbeat for a hung executive: the rover's watchdog must see the silence.
        if handshaken and executive_alive and now - self._last_heartbeat >= self.heartbeat_period:
            self._last_heartbeat = now
            if self._write_msg(p.Heartbeat()):
                with self._lock:
                    self.counters["heartbeats_sent"] += 1

    def _flush_outbox(self) -> None:
        """Write the queued commands, oldest first. One that timed out is tried again on the next
        pass (it may be the STOP); one the port vanished under is dropped with the rest."""
        while True:
            with self._lock:
                if not self._outbox:
                    return
                n, msg = self._outbox.popleft()
            ok = self._write_msg(msg)
            with self._lock:
                if ok:
                    self._last_written = n
                elif self._ser is not None:
                    self._outbox.appendleft((n, msg))
                    return
                else:
                    self.counters["send_dropped"] += 1
                    self._pending.pop(n, None)
                    self._last_written = n
                    return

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
        for item in self._reader.feed(data):
            if isinstance(item, p.Rejected):
                if item.kind == "crc":
                    self._count("crc_errors")
                elif item.kind == "framing":
                    self._count("framing_errors")
                continue
            frame, msg = item
            if isinstance(msg, p.TelemetryMsg):
                self._on_telemetry(frame, msg, stamp)
            elif isinstance(msg, p.Ack):
                self._track_seq(frame.seq)
                self._on_ack(msg)
            elif isinstance(msg, p.HelloAck):
                self._rx_seq = None  # a fresh session: the gap count starts again
                self._track_seq(frame.seq)
                self._on_hello_ack(msg)
            # Host-to-rover types (e.g. our own frames on loop://) are not for us: ignored.

    def _count(self, name: str, by: float = 1.0) -> None:
        with self._lock:
            self.counters[name] += by

    def _track_seq(self, seq: int) -> None:
        with self._lock:
            if self._rx_seq is not None:
                gap = (seq - self._rx_seq - 1) & 0xFFFF
                if 0 < gap <= _SEQ_JUMP:
                    self.counters["drops"] += gap
                elif gap > _SEQ_JUMP:
                    self.counters["seq_jumps"] += 1
            self._rx_seq = seq

    def _on_hello_ack(self, msg: p.HelloAck) -> None:
        with self._lock:
            self._hello_ack = msg
            if msg.version != p.VERSION:
                self._version_error = (f"rover on {self.port} speaks protocol version {msg.version}, "
                                       f"this driver version {p.VERSION}: update the firmware or the driver")
                self._handshaken = False
                return
            self._version_error = ""
            if not self._reset_reason and self._boot_id is not None and msg.boot_id != self._boot_id:
                # It restarted while we were away (a USB replug resets the Arduino): its pose
                # started again from zero, which the executive learns from this counter.
                self.counters["firmware_resets"] += 1
            self._handshaken = True
            self._fresh_session = False  # telemetry sent before the rover took our HELLO is old
            self._reset_reason = ""
            self._boot_id = msg.boot_id
            self._last_uptime = None
            self.counters["handshakes"] += 1
            self._last_heartbeat = -math.inf

    def _on_ack(self, msg: p.Ack) -> None:
        now = time.monotonic()
        with self._lock:
            n = unwrap_command_id(msg.command_id, self._commands_sent)
            self._results[n] = msg.result
            while len(self._results) > 256:
                self._results.popitem(last=False)
            self.counters["acks"] += 1
            if msg.result != p.TAKEN:
                self.counters["commands_rejected"] += 1
            sent = self._pending.pop(n, None)
            if sent is not None:
                rtt = now - sent
                self._rtt_sum += rtt
                self.counters["rtt_last_s"] = rtt
                self.counters["rtt_max_s"] = max(self.counters["rtt_max_s"], rtt)
                self._rtt_n += 1
                self.counters["rtt_mean_s"] = self._rtt_sum / self._rtt_n

    def _on_telemetry(self, frame: p.Frame, msg: p.TelemetryMsg, stamp: float) -> None:
        try:
            state = Command(msg.state)
        except ValueError:
            self._count("framing_errors")
            return
        flags = msg.flag_names()
        with self._lock:
            reset = self._detect_reset(msg, flags)
            if reset:
                self.counters["firmware_resets"] += 1
                self._reset_reason = f"firmware reset detected on {self.port} ({reset}); handshaking again"
                self._handshaken = False
                self._last_hello = -math.inf
                self._rx_seq = None
        self._track_seq(frame.seq)
        with self._lock:
            self._last_uptime = msg.uptime_ms
            self._last_flags = flags
            if self._handshaken and "no_host" not in flags:
                self._fresh_session = True
            self.counters["telemetry_frames"] += 1
            self.counters["rover_rx_bad"] = msg.rx_bad
            self.counters["rover_rx_gaps"] = msg.rx_gaps
            self.counters["rover_uptime_ms"] = msg.uptime_ms
            self._telemetry = Telemetry(
                pose=Pose(msg.x, msg.y, wrap_deg(math.degrees(msg.heading))),
                state=state,
                stamp=stamp,
                seq=int(self.counters["telemetry_frames"]),
                command_seq=unwrap_command_id(msg.last_command_id, self._commands_sent),
                pose_valid="pose_invalid" not in flags,
                faults=flags,
                ir_ranges=tuple(mm / 1000.0 if mm else math.nan for mm in msg.ir_mm),
            )

    def _detect_reset(self, msg: p.TelemetryMsg, flags: frozenset[str]) -> str:
        """Why this telemetry shows the firmware restarted since our handshake ('' if not)."""
        if not self._handshaken:
            return ""
        if self._boot_id is not None and msg.boot_id != self._boot_id:
            return f"boot id {self._boot_id} -> {msg.boot_id}"
        # Back by less than half the u32 range: a restart; more is millis() wrapping after 49.7 days.
        if self._last_uptime is not None and 0 < (self._last_uptime - msg.uptime_ms) & 0xFFFFFFFF < 2**31:
            return f"uptime went back from {self._last_uptime} to {msg.uptime_ms} ms"
        if "no_host" in flags:
            return "the rover reports no host since its boot"
        return ""
