"""The session with the rover's firmware: the handshake (HELLO until a HELLO_ACK of this protocol
version), the version check, and the restarts that end a session (``firmware/PROTOCOL.md``,
"Handshake" and "Bad frames, gaps, timeouts, resets").

Not thread-safe: the driver calls it under its lock. Times are the wall clock (monotonic, s).
"""

from __future__ import annotations

import math

from . import protocol as p


class Session:
    def __init__(self, port: str, counters: dict[str, float], hello_period: float,
                 version_retry_period: float) -> None:
        self.port = port
        self.counters = counters
        self.hello_period = hello_period
        self.version_retry_period = version_retry_period
        self.handshaken = False
        self.fresh = False  # telemetry without no_host has come since the handshake
        self.version_error = ""
        self.reset_reason = ""
        self.hello_ack: p.HelloAck | None = None
        self.boot_id: int | None = None
        self.old_firmware = False  # frames of protocol version 1 were seen
        self._last_hello = -math.inf
        for name in ("hellos_sent", "handshakes", "firmware_resets"):
            counters.setdefault(name, 0.0)

    def reopened(self) -> None:
        """A new port: handshake again, and ask afresh (the firmware may have been flashed)."""
        self.handshaken = False
        self.version_error = ""
        self._last_hello = -math.inf

    def lost(self) -> None:
        self.handshaken = False

    def hello_due(self, now: float) -> bool:
        """Is a HELLO to be sent now? (Then it counts as sent.)"""
        period = self.version_retry_period if self.version_error else self.hello_period
        if self.handshaken or now - self._last_hello < period:
            return False
        self._last_hello = now
        self.counters["hellos_sent"] += 1
        return True

    def on_hello_ack(self, msg: p.HelloAck) -> bool:
        """A HELLO_ACK; True if it starts a session."""
        self.hello_ack = msg
        if msg.version != p.VERSION:
            self.version_error = (f"rover on {self.port} speaks protocol version {msg.version}, "
                                  f"this driver version {p.VERSION}: update the firmware or the driver")
            self.handshaken = False
            return False
        self.version_error = ""
        if not self.reset_reason and self.boot_id is not None and msg.boot_id != self.boot_id:
            # It restarted while we were away (a USB replug resets the Arduino): its pose
            # started again from zero, which the executive learns from this counter.
            self.counters["firmware_resets"] += 1
        self.handshaken = True
        self.fresh = False  # telemetry sent before the rover took our HELLO is old
        self.reset_reason = ""
        self.boot_id = msg.boot_id
        self.counters["handshakes"] += 1
        return True

    def on_reset(self, why: str) -> None:
        """The telemetry shows the firmware restarted: not ok until a new handshake."""
        self.counters["firmware_resets"] += 1
        self.reset_reason = f"firmware reset detected on {self.port} ({why}); handshaking again"
        self.handshaken = False
        self._last_hello = -math.inf

    def on_version1_frame(self) -> None:
        self.old_firmware = True

    def problem(self, bad_frames: float, baud: int, default_baud: int) -> str:
        if self.version_error:
            return self.version_error
        if self.reset_reason:
            return self.reset_reason
        if not self.handshaken:
            reason = f"no handshake yet with the rover on {self.port} (HELLO not answered)"
            if self.old_firmware:
                reason += (f"; it sends frames of protocol version 1 (CRC-16): flash the firmware "
                           f"of protocol version {p.VERSION}")
            elif bad_frames >= 5:
                reason += (f"; {bad_frames:g} bad frames received: does the baud rate {baud} match "
                           f"the firmware's ({default_baud})?")
            return reason
        if not self.fresh:
            return f"no telemetry yet since the handshake on {self.port}"
        return ""
