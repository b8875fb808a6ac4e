"""A scripted firmware on the far side of a pty, speaking the link protocol with the Python codec.

The driver opens ``peer.path``, a symlink to the pty's slave side, so the port can vanish (the
master is closed: the driver's reads fail) and come back as a new pty under the same name, as a
USB serial adapter does when it is unplugged and plugged in again.
"""

from __future__ import annotations

import fcntl
import os
import select
import struct
import termios
import threading
import time
import tty
from pathlib import Path

from aroa_bt.drivers import protocol as p


class RoverPeer:
    def __init__(self, directory: Path, period: float = 0.04, boot_id: int = 7) -> None:
        self.path = str(directory / "ttyAROA")
        self.period = period
        self.boot_id = boot_id
        self.lock = threading.Lock()
        self.flags = p.FLAG["no_host"]
        self.state = 1
        self.last_command_id = 0
        self.commands: list[p.CommandMsg] = []  # taken: each id once, as the firmware runs them
        self.received: list[p.CommandMsg] = []  # every COMMAND frame, resends included
        self.acks_to_drop = 0  # the next this many ACKs are lost on the way
        self.hellos = 0
        self.heartbeats = 0
        self.heartbeat_ms: list[int] = []  # the host's ms clock in each heartbeat, when it was sent
        self.rejected: list[p.Rejected] = []
        self.host_seqs: list[int] = []
        self.send_telemetry = True
        self.answer_hello = True
        self.hello_version = p.VERSION
        self.seq_skip = 0  # frames to skip in the next telemetry (makes a gap)
        self.x = 0.0
        self.loops = 0  # times round its loop: two more after a change, it has acted on it
        self.ir_mm = (150, 0, 80, 81)  # front right, front left (0: nothing in range), down right, down left
        self._seq = 0
        self._t0 = time.monotonic()
        self._uptime_offset = 0
        self._master: int | None = None
        self._slave: int | None = None
        self._reader = p.FrameReader()
        self._stop = threading.Event()
        self._open_pty()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    # --- the port ---------------------------------------------------------------------------

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        tmp = self.path + ".new"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.path)
        with self.lock:
            self._master, self._slave = master, slave
            self._reader = p.FrameReader()

    def vanish(self) -> None:
        """The adapter is unplugged: the pty closes and its name disappears."""
        with self.lock:
            master, slave, self._master, self._slave = self._master, self._slave, None, None
        os.unlink(self.path)
        for fd in (master, slave):
            if fd is not None:
                os.close(fd)

    def come_back(self) -> None:
        self._open_pty()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        with self.lock:
            fds = [fd for fd in (self._master, self._slave) if fd is not None]
            self._master = self._slave = None
        for fd in fds:
            os.close(fd)

    def unread_by_driver(self) -> int:
        """Bytes written to the driver that it has not read yet."""
        return self._unread("_slave")

    def unread_here(self) -> int:
        """Bytes the driver wrote that this peer has not read yet."""
        return self._unread("_master")

    def _unread(self, side: str) -> int:
        with self.lock:
            fd = getattr(self, side)
            return 0 if fd is None else struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0" * 4))[0]

    def write_raw(self, data: bytes) -> None:
        with self.lock:
            if self._master is not None:
                os.write(self._master, data)

    # --- the firmware's side of the protocol -------------------------------------------------

    def reboot(self, boot_id: int | None = None, no_host: bool = True) -> None:
        """A firmware reset: new boot id, uptime from 0, seq from 0, no host, stopped.

        ``no_host=False`` leaves that flag clear, so only the uptime tells of the reset."""
        with self.lock:
            if boot_id is not None:
                self.boot_id = boot_id
            self._t0 = time.monotonic()
            self._uptime_offset = 0
            self._seq = 0
            if no_host:
                self.flags |= p.FLAG["no_host"]
            self.state = 1
            self.last_command_id = 0

    def set_uptime(self, ms: int) -> None:
        with self.lock:
            self._uptime_offset = ms - int((time.monotonic() - self._t0) * 1000)

    def send(self, msg: p.Message) -> None:
        with self.lock:
            frame = p.encode(msg, self._seq)
            self._seq = (self._seq + 1) & 0xFFFF
            master = self._master
        if master is not None:
            try:
                os.write(master, frame)
            except OSError:
                pass

    def telemetry_msg(self) -> p.TelemetryMsg:
        with self.lock:
            uptime = (int((time.monotonic() - self._t0) * 1000) + self._uptime_offset) & 0xFFFFFFFF  # millis() wraps
            return p.TelemetryMsg(self.boot_id, uptime, self.x, 0.0, 0.5, self.state,
                                  self.last_command_id, 0, 0, self.ir_mm, self.flags, 0, 0, 105)

    def _on(self, frame: p.Frame, msg: p.Message) -> None:
        self.host_seqs.append(frame.seq)
        if isinstance(msg, p.Hello):
            self.hellos += 1
            if self.answer_hello:
                with self.lock:
                    self.flags &= ~p.FLAG["no_host"]
                    self.last_command_id = 0
                    self.state = 1
                self.send(p.HelloAck(self.hello_version, self.boot_id, 1, 40, 500, 300))
        elif isinstance(msg, p.CommandMsg):
            with self.lock:
                self.received.append(msg)
                duplicate = bool(self.commands) and self.commands[-1].command_id == msg.command_id
                if not duplicate:
                    self.commands.append(msg)
                handshaken = not self.flags & p.FLAG["no_host"]
                if handshaken:
                    self.last_command_id = msg.command_id
                    self.state = msg.command
                drop = self.acks_to_drop > 0
                self.acks_to_drop -= drop
            if not drop:
                self.send(p.Ack(msg.command_id, p.TAKEN if handshaken else p.NO_HANDSHAKE))
        elif isinstance(msg, p.Heartbeat):
            self.heartbeats += 1
            self.heartbeat_ms.append(msg.host_ms)

    def _run(self) -> None:
        next_tx = time.monotonic()
        while not self._stop.is_set():
            self.loops += 1
            with self.lock:
                master = self._master
            if master is None:
                time.sleep(0.01)
                continue
            try:
                ready, _, _ = select.select([master], [], [], 0.005)
                data = os.read(master, 4096) if ready else b""
            except OSError:
                data = b""  # no slave open yet
                time.sleep(0.005)
            for item in self._reader.feed(data):
                if isinstance(item, p.Rejected):
                    self.rejected.append(item)
                else:
                    self._on(*item)
            now = time.monotonic()
            if now >= next_tx:
                next_tx = now + self.period
                if self.send_telemetry:
                    if self.seq_skip:
                        with self.lock:
                            self._seq = (self._seq + self.seq_skip) & 0xFFFF
                            self.seq_skip = 0
                    self.send(self.telemetry_msg())
