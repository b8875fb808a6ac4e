"""The executive's side of the rover link: every command goes through here.

It remembers the last command (the obstacle check is on only while driving forward), when it was
sent and how many of each were sent (for the result), around any ``RoverDriver``.
"""

from __future__ import annotations

import math
from collections import Counter

from aroa_bt.clock import Clock
from aroa_bt.drivers.rover import Command, LinkHealth, RoverDriver, Telemetry


class RoverLink:
    def __init__(self, driver: RoverDriver, clock: Clock) -> None:
        self.driver = driver
        self.clock = clock
        self.last_command: Command | None = None
        self.last_parameter = 0.0
        self.last_seq = 0
        self.last_sent_at = float("-inf")
        self.counts: Counter[str] = Counter()

    def send(self, command: Command, parameter: float = 0.0) -> int:
        if not math.isfinite(parameter):
            # A heading computed from a broken pose: never hand it to the rover.
            raise ValueError(f"{command.name} with a non-finite parameter {parameter!r}")
        self.last_seq = self.driver.send(command, float(parameter))
        self.last_command, self.last_parameter = command, float(parameter)
        self.last_sent_at = self.clock.now()
        self.counts[command.name] += 1
        return self.last_seq

    def stop(self) -> int:
        return self.send(Command.STOP)

    def telemetry(self) -> Telemetry | None:
        return self.driver.telemetry()

    def health(self) -> LinkHealth:
        return self.driver.health()
