"""The simulated main battery, read by the simulated RoboClaw as the firmware reads the real one.

The voltage falls linearly from the world's ``battery.start`` by ``battery.drain`` V a minute of
run time; each read adds a normal error of ``battery.noise`` V and is rounded to the RoboClaw's
0.1 V steps (never below 0). The firmware reads it every ``READ_PERIOD`` s and the telemetry
holds the last read (``firmware/PROTOCOL.md``, "Battery").
"""

from __future__ import annotations

import numpy as np

from .settings import BatterySettings

READ_PERIOD = 0.5  # s: the firmware's BATTERY_PERIOD_MS


class SimBattery:
    def __init__(self, settings: BatterySettings, rng: np.random.Generator) -> None:
        self.settings = settings
        self._rng = rng

    def true_voltage(self, run_time: float) -> float:
        """V after ``run_time`` s of the run, without the reading's error."""
        s = self.settings
        return max(0.0, s.start - s.drain * run_time / 60.0)

    def read(self, run_time: float) -> float:
        """One reading, V, in 0.1 V steps."""
        v = self.true_voltage(run_time)
        if self.settings.noise > 0.0:
            v += self._rng.normal(0.0, self.settings.noise)
        return round(max(0.0, v) * 10.0) / 10.0
