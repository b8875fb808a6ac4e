"""What the rover's frames tell: the sequence gaps, the latest telemetry as a :class:`Telemetry`,
and the signs of a firmware restart (``firmware/PROTOCOL.md``, "Bad frames, gaps, timeouts,
resets").

Not thread-safe: the driver calls it under its lock.
"""

from __future__ import annotations

import math

from aroa_bt.core.frames import wrap_deg

from . import protocol as p
from .arduino_outbox import unwrap_command_id
from .rover import Command, Pose, Telemetry

SEQ_JUMP = 1000  # a seq step larger than this is a restart of the sender, not lost frames


class TelemetryTracker:
    def __init__(self, counters: dict[str, float]) -> None:
        self.counters = counters
        self.latest: Telemetry | None = None
        self.flags: frozenset[str] = frozenset()
        self._rx_seq: int | None = None
        self._last_uptime: int | None = None
        for name in ("drops", "seq_jumps", "telemetry_frames", "rover_rx_bad", "rover_rx_gaps",
                     "rover_uptime_ms", "gyro_bias_dps"):
            counters.setdefault(name, 0.0)

    def new_session(self) -> None:
        """A HELLO_ACK or a reopened port: gaps and uptimes are counted afresh."""
        self._rx_seq = None
        self._last_uptime = None

    def track_seq(self, seq: int) -> None:
        if self._rx_seq is not None:
            gap = (seq - self._rx_seq - 1) & 0xFFFF
            if 0 < gap <= SEQ_JUMP:
                self.counters["drops"] += gap
            elif gap > SEQ_JUMP:
                self.counters["seq_jumps"] += 1
        self._rx_seq = seq

    def reset_seen(self, msg: p.TelemetryMsg, boot_id: int | None) -> str:
        """Why this telemetry shows the firmware restarted since the handshake ('' if not)."""
        if boot_id is not None and msg.boot_id != boot_id:
            return f"boot id {boot_id} -> {msg.boot_id}"
        # Back by less than half the u32 range: a restart; more is millis() wrapping after 49.7 days.
        if self._last_uptime is not None and 0 < (self._last_uptime - msg.uptime_ms) & 0xFFFFFFFF < 2**31:
            return f"uptime went back from {self._last_uptime} to {msg.uptime_ms} ms"
        if "no_host" in msg.flag_names():
            return "the rover reports no host since its boot"
        return ""

    def on_telemetry(self, frame: p.Frame, msg: p.TelemetryMsg, stamp: float, commands_sent: int) -> bool:
        """Take one telemetry frame (stamped on the executive's clock); False if its state is unknown."""
        try:
            state = Command(msg.state)
        except ValueError:
            self.counters["framing_errors"] = self.counters.get("framing_errors", 0.0) + 1
            return False
        self.track_seq(frame.seq)
        flags = msg.flag_names()
        self._last_uptime = msg.uptime_ms
        self.flags = flags
        c = self.counters
        c["telemetry_frames"] += 1
        c["rover_rx_bad"] = msg.rx_bad
        c["rover_rx_gaps"] = msg.rx_gaps
        c["rover_uptime_ms"] = msg.uptime_ms
        c["gyro_bias_dps"] = msg.gyro_bias_mdps / 1000.0
        self.latest = Telemetry(
            pose=Pose(msg.x, msg.y, wrap_deg(math.degrees(msg.heading))),
            state=state,
            stamp=stamp,
            seq=int(c["telemetry_frames"]),
            command_seq=unwrap_command_id(msg.last_command_id, commands_sent),
            pose_valid="pose_invalid" not in flags,
            faults=flags,
            ir_ranges=tuple(mm / 1000.0 if mm else math.nan for mm in msg.ir_mm),
            battery_voltage=msg.battery_dv / 10.0 if msg.battery_dv else math.nan,
        )
        return True
