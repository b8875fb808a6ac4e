"""What happened during a mission: timestamped events and their counts.

Behaviours report events here ("obstacle at 0.62 m"); the snapshots carry them to the views
(``history``) and the result counts them (obstacle stops, static confirmations).
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass
from typing import Callable

from aroa_bt.core.clock import Clock

log = logging.getLogger("aroa_bt.events")

# Kinds of event the result counts.
OBSTACLE_STOP = "obstacle_stop"
STATIC = "static"
DYNAMIC = "dynamic"
SIDE_CHOSEN = "side_chosen"
WAYPOINT_INSERTED = "waypoint_inserted"
WAYPOINT_REACHED = "waypoint_reached"
WAYPOINT_SKIPPED = "waypoint_skipped"
RECOVERY = "recovery"
SAFETY_STOP = "safety_stop"
SAFETY_CLEAR = "safety_clear"
MISSION_END = "mission_end"


@dataclass(frozen=True)
class Event:
    t: float
    kind: str
    text: str


class MissionRecord:
    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.events: list[Event] = []
        self.counts: Counter[str] = Counter()
        self._listeners: list[Callable[[Event], None]] = []
        self._history: tuple[Event, ...] = ()

    def subscribe(self, listener: Callable[[Event], None]) -> None:
        self._listeners.append(listener)

    def history(self) -> tuple[Event, ...]:
        """The events so far, oldest first, as one immutable value (made again only after a new
        event: every tick's snapshot holds it)."""
        if len(self._history) != len(self.events):
            self._history = tuple(self.events)
        return self._history

    def event(self, kind: str, text: str) -> Event:
        ev = Event(self.clock.now(), kind, text)
        self.events.append(ev)
        self.counts[kind] += 1
        log.info("%8.2f s %s", ev.t, text)
        for listener in self._listeners:
            listener(ev)
        return ev
