"""The firmware's gyro bias filter (``firmware/aroa_rover/gyro_filter.h``), for the simulated rover.

A running mean of the still readings whose weight grows with the time stood still: each still
reading counts ``1 / n``, ``n`` the still readings so far, up to a window (then an exponential
mean over that many). A motion may have moved the bias, so the next rest starts with the old
mean counting as a prior of a few readings only: a short rest moves it a little, a long one
replaces it with that rest's own mean. The firmware counts readings of its 40 ms gyro period;
the model keeps the same times at its own period. ``tests/firmware/test_gyro_bias_model.py``
feeds one sequence of readings to this and to the firmware's filter and holds them equal.
"""

from __future__ import annotations

#: The firmware's gyro period and its counts of readings (config.h).
FIRMWARE_PERIOD = 0.040  # s, GYRO_PERIOD_MS
FIRMWARE_MIN_SAMPLES = 25  # GYRO_BIAS_MIN_SAMPLES: 1 s of still readings, then the bias is known
FIRMWARE_WINDOW = 250  # GYRO_BIAS_WINDOW: a rest's mean spans at most 10 s
FIRMWARE_PRIOR = 25  # GYRO_BIAS_PRIOR: after a motion the old bias counts as 1 s of readings


class GyroBias:
    """The bias filter for readings every ``period`` s (the firmware's counts scaled to it)."""

    def __init__(self, period: float = FIRMWARE_PERIOD) -> None:
        scale = FIRMWARE_PERIOD / period
        self.min_samples = round(FIRMWARE_MIN_SAMPLES * scale)
        self.window = round(FIRMWARE_WINDOW * scale)
        self.prior = round(FIRMWARE_PRIOR * scale)
        self.n = 0
        self.mean = 0.0

    def add(self, reading: float) -> None:
        """One still reading."""
        self.n = min(self.n + 1, self.window)
        self.mean += (reading - self.mean) / self.n

    def moved(self) -> None:
        """A reading while not still: the next rest starts from the prior."""
        self.n = min(self.n, self.prior)

    @property
    def known(self) -> bool:
        return self.n >= self.min_samples
