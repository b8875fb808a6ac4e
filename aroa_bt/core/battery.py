"""The main battery judged from the RoboClaw's readings: a low-pass filter, then a level that
holds against noise (the filtered voltage must stay below a threshold ``battery_hold`` s before it
counts).

Once low or critical, it stays so for the mission: a pack sags under load and recovers when the
motors stop, so a rover stopped for its battery would otherwise read well again and set off.
NaN readings (not read) leave the filter as it was; before the first reading the level is unknown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

OK, LOW, CRITICAL, UNKNOWN = "ok", "low", "critical", "unknown"


@dataclass(frozen=True)
class Battery:
    #: ok, low, critical or unknown (no reading yet).
    level: str
    #: The filtered voltage, V (NaN: no reading yet).
    volts: float = math.nan
    #: The last reading, V (NaN: not read).
    reading: float = math.nan
    #: Why the level is low or critical ("" otherwise).
    reason: str = ""


class BatteryFilter:
    """Readings in, the ``Battery`` out; ``low``, ``critical`` in V, ``tau`` and ``hold`` in s."""

    def __init__(self, low: float, critical: float, tau: float, hold: float) -> None:
        self.low, self.critical, self.tau, self.hold = low, critical, tau, hold
        self.state = Battery(UNKNOWN)
        self._t: float | None = None
        self._below: dict[str, float | None] = {LOW: None, CRITICAL: None}

    def update(self, reading: float, t: float) -> Battery:
        """The reading ``reading`` V at time ``t`` s (readings in time order)."""
        s = self.state
        if not math.isfinite(reading):
            self.state = Battery(s.level, s.volts, math.nan, s.reason)
            return self.state
        if self._t is None or not math.isfinite(s.volts):
            volts = reading
        else:
            a = 1.0 - math.exp(-(t - self._t) / self.tau) if self.tau > 0 else 1.0
            volts = s.volts + a * (reading - s.volts)
        self._t = t
        level, reason = (OK, "") if s.level == UNKNOWN else (s.level, s.reason)
        for name, threshold in ((LOW, self.low), (CRITICAL, self.critical)):
            if volts >= threshold:
                self._below[name] = None
                continue
            since = self._below[name]
            if since is None:
                since = self._below[name] = t
            if t - since >= self.hold and _rank(name) > _rank(level):
                level = name
                reason = (f"battery {name}: {volts:.2f} V (filtered) below {threshold:g} V for "
                          f"{self.hold:g} s")
        self.state = Battery(level, volts, reading, reason)
        return self.state


def _rank(level: str) -> int:
    return (UNKNOWN, OK, LOW, CRITICAL).index(level)
