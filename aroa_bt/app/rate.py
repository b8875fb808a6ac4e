"""A token bucket: how the console and the ROS 2 control topics hold outside input to a rate.

Wall-clock time: it meters what arrives over the network, not the mission's time.
"""

from __future__ import annotations

import time


class TokenBucket:
    """``capacity`` units at most, refilled at ``rate`` per second (rates of commands and bytes)."""

    def __init__(self, rate: float, capacity: float) -> None:
        self.rate, self.capacity = rate, capacity
        self.level, self._t = capacity, time.monotonic()

    def _refill(self) -> None:
        now = time.monotonic()
        self.level = min(self.capacity, self.level + (now - self._t) * self.rate)
        self._t = now

    def take(self, amount: float = 1.0) -> bool:
        self._refill()
        if self.level >= amount:
            self.level -= amount
            return True
        return False

    def spend(self, amount: float) -> None:
        """Spend even into debt: state messages always go, images wait until the debt is paid."""
        self._refill()
        self.level -= amount
