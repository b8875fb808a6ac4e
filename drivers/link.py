"""The executive's side of the rover link: the one place commands are sent from.

Actions only *request* a command (``CommandRequest`` on the blackboard); once a tick the
``Actuate`` decorator hands the request to :meth:`RoverLink.flush`, which sends it when it differs
from what was sent last and resends it on one period. A tick in which no action asks for
anything sends STOP: the rover moves only while something keeps asking it to.

A turn's target is a heading of the mission frame; the rover turns to headings of its own
odometry. Where the localisation has corrected the odometry, the two differ by its heading
correction, and the link sends the target the rover's way (``SentCommand.rover_parameter``).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

from aroa_bt.drivers.rover import Command, LinkHealth, RoverDriver, Telemetry

from aroa_bt.core.clock import Clock
from aroa_bt.core.frames import wrap_deg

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
    """The last command sent: ``seq`` is its sequence number, 0 before any; ``at`` the clock time.
    ``parameter`` is as requested (a turn's target in the mission frame), ``rover_parameter`` as
    the rover took it (in its odometry's frame)."""

    command: Command | None = None
    parameter: float = 0.0
    seq: int = 0
    at: float = -math.inf
    rover_parameter: float = 0.0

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

    def send(self, command: Command, parameter: float = 0.0, rover_parameter: float | None = None) -> int:
        """Sends ``command``; ``rover_parameter`` (default ``parameter``) is what goes to the rover."""
        wire = float(parameter if rover_parameter is None else rover_parameter)
        if not (math.isfinite(parameter) and math.isfinite(wire)):
            # A heading computed from a broken pose: never hand it to the rover.
            raise ValueError(f"{command.name} with a non-finite parameter {parameter!r}")
        seq = self.driver.send(command, wire)
        self.sent = SentCommand(command, float(parameter), seq, self.clock.now(), wire)
        self.counts[command.name] += 1
        return seq

    def stop(self) -> int:
        return self.send(Command.STOP)

    def flush(self, request: CommandRequest | None, heading_correction: float = 0.0) -> None:
        """Send this tick's request (STOP without one) if it is new, or again once a resend
        period has passed. A turn is resent only while the rover has not taken it: taken again
        after it ended, it would start another turn.

        ``heading_correction`` (deg) is the mission frame's heading less the rover odometry's: a
        new turn goes to the rover as its target less it. A resend repeats what the rover was
        sent, so a correction that moves while the rover turns does not change its target."""
        want = request or STOP_REQUEST
        s = self.sent
        if want.command != s.command or want.parameter != s.parameter:
            turn = want.command in TURNS and math.isfinite(want.parameter)  # send() refuses the rest
            wire = wrap_deg(want.parameter - heading_correction) if turn else want.parameter
            self.send(want.command, want.parameter, wire)
            return
        if self.clock.now() - s.at < self.resend_period:
            return
        if want.command in TURNS and s.taken_by(self.driver.telemetry()):
            return
        self.send(want.command, want.parameter, s.rover_parameter)

    def telemetry(self) -> Telemetry | None:
        return self.driver.telemetry()

    def health(self) -> LinkHealth:
        return self.driver.health()
