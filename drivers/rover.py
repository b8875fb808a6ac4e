"""The rover interface: send a command with its parameter; read the latest telemetry and health.

Commands and states are the firmware's (SPEC 3). Every action ends in STOP. Poses are in the
mission frame (``aroa_bt.core.frames``) with the heading in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Protocol


class Command(IntEnum):
    """A command and, in telemetry, the state the rover is in (the same codes)."""

    STOP = 1
    FORWARD = 2  # parameter: speed, m/s; 0 is the thesis's 0.1 m/s
    TURN_RIGHT = 3  # parameter: absolute target heading, degrees
    TURN_LEFT = 4  # parameter: absolute target heading, degrees
    STOPPED_BY_USER = 5
    BACKWARD = 6  # parameter: speed, m/s; 0 is 0.05 m/s (Nav2's BackUp)


#: Speeds the parameter of FORWARD / BACKWARD may ask for, m/s (the firmware refuses more).
DEFAULT_FORWARD_SPEED = 0.10
DEFAULT_BACKWARD_SPEED = 0.05
MAX_LINEAR_SPEED = 0.30


@dataclass(frozen=True)
class Pose:
    """Mission frame: x right, y forward (m), heading clockwise from +y (deg)."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class Telemetry:
    """One report from the rover, as received.

    ``stamp`` is the executive's clock time at reception. ``command_seq`` is the sequence number
    of the last command the rover has taken (0 before any); a turn is done when the rover has taken
    the turn command and reports STOP again. ``pose_valid`` is False when the rover could not
    compute a pose (both encoders invalid): the pose is then the last good one.
    """

    pose: Pose
    state: Command
    stamp: float
    seq: int
    command_seq: int = 0
    pose_valid: bool = True
    faults: frozenset[str] = frozenset()
    #: GP2D12 ranges, m: front-right, front-left, down-right, down-left; NaN = no valid reading.
    ir_ranges: tuple[float, ...] = ()
    #: The main battery's voltage as the RoboClaw measures it, V (0.1 V steps); NaN = unknown.
    battery_voltage: float = math.nan


@dataclass(frozen=True)
class LinkHealth:
    """What the driver knows of the link. ``ok`` False stops the rover (the safety guard)."""

    ok: bool
    reason: str = ""
    counters: dict[str, float] = field(default_factory=dict)


class RoverDriver(Protocol):
    """A rover the executive can command. Nothing here blocks a tick."""

    def send(self, command: Command, parameter: float = 0.0) -> int:
        """Queue a command for the rover; returns its sequence number (1, 2, ...)."""
        ...

    def telemetry(self) -> Telemetry | None:
        """The latest telemetry received, or None before the first."""
        ...

    def health(self) -> LinkHealth:
        ...

    def close(self) -> None:
        """Send STOP if possible and release the link."""
        ...
