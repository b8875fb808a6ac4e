"""The commands on their way to the rover: numbering, the queue the link thread writes, the
acknowledgements, and the link-level resends (``firmware/PROTOCOL.md``, "Commands and
acknowledgements").

The newest command is written again every ``resend_period`` until its ACK comes, while it is
younger than ``max_age`` (the rover's command age limit, from its HELLO_ACK): past that the rover
would refuse it as stale, so it counts as a missing ACK instead. An older command still waiting is
superseded by a newer one and no longer resent (the rover refuses an older id anyway), but its ACK
is still waited for: unanswered by ``max_age`` it counts as missing too. Resends keep
the command's id and its ``issued_ms``, so the rover runs each command once and never late.

Not thread-safe: the driver calls it under its lock. Times are the wall clock (monotonic, s).
"""

from __future__ import annotations

from collections import OrderedDict, deque
from dataclasses import dataclass

from . import protocol as p
from .rover import Command

_QUEUE_MAX = 32  # commands queued for the link thread; beyond, the oldest is dropped (counted)
_KEEP = 256  # results and pending entries kept


def unwrap_command_id(wire_id: int, sent: int) -> int:
    """The host's command number for a 16-bit wire id (1..65535), given ``sent`` commands so far."""
    if wire_id == 0 or sent < wire_id:
        return wire_id
    return wire_id + ((sent - wire_id) // 65535) * 65535


def wire_command_id(n: int) -> int:
    return ((n - 1) % 65535) + 1


def host_ms(wall: float) -> int:
    """The host's ms clock on the wire (u32, wraps), from the monotonic wall clock."""
    return int(wall * 1000.0) & 0xFFFFFFFF


@dataclass
class _Pending:
    msg: p.CommandMsg
    issued: float  # wall time the executive sent it
    written: float | None = None  # wall time of the last write, None before the first
    superseded: bool = False  # a newer command came: not resent, still waited for


class Outbox:
    """Commands numbered 1, 2, ...; ``counters`` is the driver's, updated in place."""

    def __init__(self, counters: dict[str, float], resend_period: float, max_age: float,
                 missing_ack_limit: int) -> None:
        self.counters = counters
        self.resend_period = resend_period
        self.max_age = max_age
        self.missing_ack_limit = missing_ack_limit
        self.sent = 0  # commands numbered so far
        self.last_written = 0  # number of the last command written or dropped
        self.missing_in_a_row = 0
        self._queue: deque[int] = deque()  # numbers to write (new ones and resends), in order
        self._pending: OrderedDict[int, _Pending] = OrderedDict()  # awaiting their ACK
        self.results: OrderedDict[int, int] = OrderedDict()  # number -> ACK result
        self._rtt_sum = 0.0
        self._rtt_n = 0
        for name in ("commands_sent", "commands_written", "resends", "acks", "duplicate_acks",
                     "commands_rejected", "commands_stale", "acks_missing", "commands_superseded",
                     "send_dropped", "rtt_last_s", "rtt_max_s", "rtt_mean_s", "ack_ratio"):
            counters.setdefault(name, 0.0)

    def add(self, command: Command, parameter: float, now: float, port_open: bool) -> int:
        """Number a command and queue it; returns its number."""
        self.sent += 1
        n = self.sent
        self.counters["commands_sent"] += 1
        if not port_open:
            self.counters["send_dropped"] += 1
            self.last_written = n
            return n
        for entry in self._pending.values():  # a newer command: the older ones are not resent
            if entry.written is not None and not entry.superseded:
                entry.superseded = True
                self.counters["commands_superseded"] += 1
        if len(self._queue) >= _QUEUE_MAX:  # the line is stuck; the newest command matters most
            self._forget(self._queue.popleft())
        msg = p.CommandMsg(wire_command_id(n), int(command), parameter, host_ms(now))
        self._pending[n] = _Pending(msg, now)
        while len(self._pending) > _KEEP:
            self._pending.popitem(last=False)
        self._queue.append(n)
        return n

    def _forget(self, n: int) -> None:
        if self._pending.pop(n, None) is not None and n not in self.results:
            self.counters["send_dropped"] += 1
        self.last_written = max(self.last_written, n)

    def next_to_write(self) -> tuple[int, p.CommandMsg] | None:
        """The next command for the line, taken off the queue (``written`` or ``put_back`` follow)."""
        while self._queue:
            n = self._queue.popleft()
            entry = self._pending.get(n)
            if entry is not None:
                return n, entry.msg
        return None

    def written(self, n: int, now: float) -> None:
        entry = self._pending.get(n)
        if entry is not None:
            if entry.written is None:
                self.counters["commands_written"] += 1
            else:
                self.counters["resends"] += 1
            entry.written = now
        self.last_written = max(self.last_written, n)

    def put_back(self, n: int) -> None:
        """The write timed out: first in line again."""
        self._queue.appendleft(n)

    def drop_all(self) -> None:
        """The port is gone: nothing queued or waiting goes out."""
        while self._queue:
            self._forget(self._queue.popleft())
        self._pending.clear()

    def due(self, now: float) -> None:
        """Resend what is due; count as missing what has aged past ``max_age`` unacknowledged."""
        for n, entry in list(self._pending.items()):
            if entry.written is None:
                continue  # not on the line yet
            if now - entry.issued > self.max_age:
                del self._pending[n]
                self.counters["acks_missing"] += 1
                self.missing_in_a_row += 1
                self._ratio()
            elif not entry.superseded and now - entry.written >= self.resend_period and n not in self._queue:
                self._queue.append(n)

    def on_ack(self, msg: p.Ack, now: float) -> None:
        n = unwrap_command_id(msg.command_id, self.sent)
        if n in self.results:
            self.counters["duplicate_acks"] += 1  # a resend crossed its first ACK
            return
        self.results[n] = msg.result
        while len(self.results) > _KEEP:
            self.results.popitem(last=False)
        self.counters["acks"] += 1
        self.missing_in_a_row = 0
        if msg.result == p.STALE:
            self.counters["commands_stale"] += 1
        if msg.result != p.TAKEN:
            self.counters["commands_rejected"] += 1
        entry = self._pending.pop(n, None)
        if entry is not None and entry.written is not None:
            rtt = now - entry.written
            self._rtt_sum += rtt
            self._rtt_n += 1
            self.counters["rtt_last_s"] = rtt
            self.counters["rtt_max_s"] = max(self.counters["rtt_max_s"], rtt)
            self.counters["rtt_mean_s"] = self._rtt_sum / self._rtt_n
        self._ratio()

    def _ratio(self) -> None:
        """Acknowledged commands per command that got its answer or ran out of time."""
        done = self.counters["acks"] + self.counters["acks_missing"]
        self.counters["ack_ratio"] = self.counters["acks"] / done if done else 0.0

    def problem(self) -> str:
        if self.missing_in_a_row >= self.missing_ack_limit:
            return (f"{self.missing_in_a_row} commands in a row were not acknowledged within "
                    f"{self.max_age:g} s (resent every {self.resend_period:g} s)")
        return ""
