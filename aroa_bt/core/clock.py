"""The one clock of the executive.

Everything that is timed (the runner's tick period, telemetry and frame ages, the behaviours'
waits and timeouts, the simulator's physics) reads a :class:`Clock`. On the rover it is the
monotonic wall clock; in the simulator and in tests it is a :class:`ManualClock` that only moves
when told to, so a run is repeatable and as fast as the machine allows.
"""

from __future__ import annotations

import time
from typing import Callable, Protocol


class Clock(Protocol):
    """Seconds on a monotonic time line."""

    def now(self) -> float:
        """The current time, seconds."""
        ...

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` pass (the wall clock waits; a manual clock advances)."""
        ...


class WallClock:
    """The monotonic wall clock, for hardware."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


class ManualClock:
    """A clock that moves only when advanced; listeners run on every advance.

    The simulator registers itself as a listener so that ``sleep`` steps the simulated world.
    With ``pace`` > 0 each advance also waits that many wall seconds per simulated second
    (1.0 is real time); 0 runs as fast as the machine allows.
    """

    def __init__(self, start: float = 0.0, pace: float = 0.0) -> None:
        self._now = float(start)
        self._listeners: list[Callable[[float, float], None]] = []
        self.pace = pace

    @property
    def pace(self) -> float:
        return self._pace

    @pace.setter
    def pace(self, pace: float) -> None:
        """Set (or set again) the pace: it is kept from the next advance on, whatever came before (a
        changed pace, or a listener that held the clock, is not caught up in a burst)."""
        self._pace = float(pace)
        self._wall_origin: float | None = None
        self._sim_origin = self._now

    def now(self) -> float:
        return self._now

    def on_advance(self, listener: Callable[[float, float], None]) -> None:
        """Call ``listener(t0, t1)`` each time the clock moves from t0 to t1."""
        self._listeners.append(listener)

    def advance(self, seconds: float) -> None:
        if seconds < 0:
            raise ValueError(f"a clock cannot go back ({seconds} s)")
        t0, t1 = self._now, self._now + seconds
        for listener in self._listeners:
            listener(t0, t1)
        self._now = t1
        if self.pace > 0:
            self._keep_pace()

    def sleep(self, seconds: float) -> None:
        self.advance(max(0.0, seconds))

    def set(self, t: float) -> None:
        """Jump to ``t`` (not before now), running the listeners."""
        self.advance(t - self._now)

    def _keep_pace(self) -> None:
        wall = time.monotonic()
        if self._wall_origin is None:
            self._wall_origin, self._sim_origin = wall, self._now
            return
        due = self._wall_origin + (self._now - self._sim_origin) * self.pace
        if due > wall:
            time.sleep(due - wall)
