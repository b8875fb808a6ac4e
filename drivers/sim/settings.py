"""How hard a simulated world is: the sensors' flaws (``sensors:``), the platform's (``platform:``)
and its battery (``battery:``).

The defaults are no easier than the real rover was measured to be; a world may change each one
(see ``world.py``). Unknown keys and values out of range are errors naming the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import join, known_keys, mapping, number

#: Fraction of camera frames carrying a false-positive cluster (the thesis measured 1.2 %).
FALSE_POSITIVE_RATE = 0.012
#: Relative spread, per turn in place, of the true yaw against the yaw the wheels' travel gives
#: (skid-steer wheels slip sideways by a different amount in every turn).
TURN_SLIP = 0.04
CONTACT_MODES = ("stop", "pass")
#: The rover's pack (SPEC: 4550 mAh 14.8 V LiPo, 4S): charged and settled, V.
BATTERY_START = 16.4
#: V/min: 4S from 16.8 V to 14.0 V (3.5 V a cell) in its 2 h 12 min of running at 30.3 W.
BATTERY_DRAIN = 0.02
#: V, standard deviation of one reading (the pack sags and recovers with the motors' current).
BATTERY_NOISE = 0.05


@dataclass(frozen=True)
class SensorSettings:
    """``false_positive_rate`` of frames; Kinect ``flying_pixels`` at depth edges; ``depth_noise``
    scales the depth noise (1 = the Kinect's); ``ir`` False leaves the IR rangers unfitted (their
    readings NaN, no ``front_obstacle``)."""

    false_positive_rate: float = FALSE_POSITIVE_RATE
    flying_pixels: bool = True
    depth_noise: float = 1.0
    ir: bool = True

    @classmethod
    def from_mapping(cls, data: Any, file: str | None, key: str) -> "SensorSettings":
        if data is None:
            return cls()
        d = mapping(data, file, key, "false_positive_rate, flying_pixels, depth_noise, ir")
        known_keys(d, ("false_positive_rate", "flying_pixels", "depth_noise", "ir"), file, key)
        return cls(
            false_positive_rate=number(d.get("false_positive_rate", FALSE_POSITIVE_RATE), file,
                                       join(key, "false_positive_rate"), "fraction of frames 0..1",
                                       low=0.0, high=1.0),
            flying_pixels=_flag(d.get("flying_pixels", True), file, join(key, "flying_pixels")),
            depth_noise=number(d.get("depth_noise", 1.0), file, join(key, "depth_noise"),
                               "times the Kinect's noise", low=0.0, high=100.0),
            ir=_flag(d.get("ir", True), file, join(key, "ir")),
        )


@dataclass(frozen=True)
class PlatformSettings:
    """``turn_slip``: relative spread per turn of the true yaw against the wheels' (0 = none);
    ``contact``: ``stop`` (an obstacle stops the rover, its wheels slip) or ``pass`` (the rover
    drives through). A contact counts as a collision either way."""

    turn_slip: float = TURN_SLIP
    contact: str = "stop"

    @classmethod
    def from_mapping(cls, data: Any, file: str | None, key: str) -> "PlatformSettings":
        if data is None:
            return cls()
        d = mapping(data, file, key, "turn_slip, contact")
        known_keys(d, ("turn_slip", "contact"), file, key)
        contact = d.get("contact", "stop")
        if contact not in CONTACT_MODES:
            raise InputError(file, join(key, "contact"), f"expected stop or pass, got {contact!r}")
        return cls(turn_slip=number(d.get("turn_slip", TURN_SLIP), file, join(key, "turn_slip"),
                                    "relative spread 0..0.5", low=0.0, high=0.5),
                   contact=contact)


@dataclass(frozen=True)
class BatterySettings:
    """The main battery the RoboClaw measures: ``start`` V at the start of the run, falling by
    ``drain`` V a minute, each reading off by a normal error of ``noise`` V (then in the
    RoboClaw's 0.1 V steps)."""

    start: float = BATTERY_START
    drain: float = BATTERY_DRAIN
    noise: float = BATTERY_NOISE

    @classmethod
    def from_mapping(cls, data: Any, file: str | None, key: str) -> "BatterySettings":
        if data is None:
            return cls()
        d = mapping(data, file, key, "start, drain, noise")
        known_keys(d, ("start", "drain", "noise"), file, key)
        return cls(
            # The RoboClaw 2x15A runs on 6-34 V; below 6 V it reads what it can, to 0.
            start=number(d.get("start", BATTERY_START), file, join(key, "start"), "V",
                         low=0.0, high=34.0),
            drain=number(d.get("drain", BATTERY_DRAIN), file, join(key, "drain"), "V a minute",
                         low=0.0, high=10.0),
            noise=number(d.get("noise", BATTERY_NOISE), file, join(key, "noise"), "V",
                         low=0.0, high=5.0),
        )


def _flag(value: Any, file: str | None, key: str) -> bool:
    if not isinstance(value, bool):
        raise InputError(file, key, f"expected true or false, got {value!r}")
    return value
