"""The executive's side of the rover link: the one place commands are sent from.

Actions only *request* a command (``CommandRequest`` on the blackboard); once a tick the
``Actuate`` decorator hands the request to :meth:`RoverLink.flush`, which sends it when it differs
from what was sent last and resends it on one period. A tick in which no action asks for
anything sends STOP: the rover moves only while something keeps asking it to.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

from aroa_bt.drivers.rover import Command, LinkHealth, RoverDriver, Telemetry

from aroa_bt.core.clock import Clock

TURNS = (Command.TURN_LEFT, Command.TURN_RIGHT)


@dataclass(frozen=True)
class CommandRequest:
    """What an action wants the rover to do this tick, and why (shown in the views)."""

    command: Command
    parameter: float = 0.0
    why: str = ""


STOP_REQUEST = CommandRequest(Command.STOP, 0.0, "nothing asks to move")


@dataclass(frozen=True)
class SentCommand:
    """The last command sent: ``seq`` is its sequence number, 0 before any; ``at`` the clock time."""

    command: Command | None = None
    parameter: float = 0.0
    seq: int = 0
    at: float = -math.inf

    def taken_by(self, tel: Telemetry | None) -> bool:
        """The rover has taken this command (its telemetry says so)."""
        return tel is not None and self.seq > 0 and tel.command_seq >= self.seq


class RoverLink:
    def __init__(self, driver: RoverDriver, clock: Clock, resend_period: float = 0.5) -> None:
        self.driver = driver
        self.clock = clock
        self.resend_period = float(resend_period)
        self.sent = SentCommand()
        self.counts: Counter[str] = Counter()

    @property
    def last_command(self) -> Command | None:
        return self.sent.command

    def send(self, command: Command, parameter: float = 0.0) -> int:
        if not math.isfinite(parameter):
            # A heading computed from a broken pose: never hand it to the rover.
            raise ValueError(f"{command.name} with a non-finite parameter {parameter!r}")
        seq = self.driver.send(command, float(parameter))
        self.sent = SentCommand(command, float(parameter), seq, self.clock.now())
        self.counts[command.name] += 1
        return seq

    def stop(self) -> int:
        return self.send(Command.STOP)

    def flush(self, request: CommandRequest | None) -> None:
        """Send this tick's request (STOP without one) if it is new, or again once a resend
        period has passed. A turn is resent only while the rover has not taken it: taken again
        after it ended, it would start another turn."""
        want = request or STOP_REQUEST
        s = self.sent
        if want.command != s.command or want.parameter != s.parameter:
            self.send(want.command, want.parameter)
            return
        if self.clock.now() - s.at < self.resend_period:
            return
        if want.command in TURNS and s.taken_by(self.driver.telemetry()):
            return
        self.send(want.command, want.parameter)

    def telemetry(self) -> Telemetry | None:
        return self.driver.telemetry()

    def health(self) -> LinkHealth:
        return self.driver.health()
