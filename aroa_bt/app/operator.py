"""What an operator asks of a running mission from outside the tree (the browser console):
stop, pause, resume and route edits. Thread-safe: the console's thread puts, the runner takes at
the top of each tick.

Route edits are checked when they are asked for (``check_waypoint``), like a mission file's
waypoints, and refused with a message; the runner applies an accepted edit between ticks, and
only when no avoidance is under way (an edit made during one applies after it).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, replace
from typing import Literal

from aroa_bt.core.inputs import pair
from aroa_bt.core.localisation import PoseEstimate
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint


@dataclass(frozen=True)
class RouteEdit:
    """``add`` appends (x, y); ``delete`` removes route waypoint ``index``; ``move`` puts it at (x, y).
    Indices count the mission's own waypoints still ahead (inserted ones are the avoidance's).
    ``asks``, given, is what the waypoint added or moved asks for on arrival (a waypoint whose
    heading, wait and actions are its); a move without it keeps what the waypoint asked for."""

    op: Literal["add", "delete", "move"]
    x: float = 0.0
    y: float = 0.0
    index: int = -1
    asks: Waypoint | None = None


def check_waypoint(x: object, y: object, key: str = "waypoint") -> tuple[float, float]:
    """(x, y) as a mission file's waypoint must be; InputError otherwise."""
    return pair([x, y], None, key, "m")


def apply_edit(route: Route, edit: RouteEdit) -> Route:
    """The route with ``edit`` made; IndexError when it names a waypoint that is not there."""
    split = next((i for i, w in enumerate(route.points) if not w.inserted), len(route.points))
    detour, own = route.points[:split], list(route.points[split:])
    asks = {} if edit.asks is None else {"heading": edit.asks.heading, "wait": edit.asks.wait,
                                         "actions": edit.asks.actions}
    if edit.op == "add":
        own.append(Waypoint(edit.x, edit.y, **asks))
    elif not 0 <= edit.index < len(own):
        raise IndexError(f"no waypoint {edit.index} ahead (there are {len(own)})")
    elif edit.op == "delete":
        del own[edit.index]
    else:
        own[edit.index] = replace(own[edit.index], x=edit.x, y=edit.y, **asks)  # without asks, its own stay
    # A detour leads to the route's next waypoint: if that one changed, the detour is stale.
    keep_detour = bool(own) and bool(route.goal) and own[0] == route.goal
    return replace(route, points=(detour if keep_detour else ()) + tuple(own))


class OperatorInbox:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._stop: str | None = None
        self._paused = False
        self._home = False
        self._edits: list[RouteEdit] = []
        self._estimate: PoseEstimate | None = None

    def stop(self, reason: str = "stopped by the operator") -> None:
        with self._lock:
            self._stop = self._stop or reason

    def pause(self, paused: bool = True) -> None:
        with self._lock:
            self._paused = paused

    def go_home(self) -> None:
        """Ask the rover to turn for home (the tree does, once, when it is safe to)."""
        with self._lock:
            self._home = True

    @property
    def home_asked(self) -> bool:
        with self._lock:
            return self._home

    def relocalise(self, x: float, y: float, heading: float, sigma: tuple[float, float] = (0.0, 0.0)) -> None:
        """Where the rover is, as the operator says (m, deg; mission frame): the localisation starts
        again from there (the newest one counts)."""
        with self._lock:
            seq = self._estimate.seq + 1 if self._estimate is not None else 1
            self._estimate = PoseEstimate(seq, x, y, heading, sigma)

    @property
    def estimate(self) -> PoseEstimate | None:
        with self._lock:
            return self._estimate

    def edit(self, edit: RouteEdit) -> None:
        with self._lock:
            self._edits.append(edit)

    @property
    def stop_reason(self) -> str | None:
        with self._lock:
            return self._stop

    @property
    def paused(self) -> bool:
        with self._lock:
            return self._paused

    def take_edits(self) -> list[RouteEdit]:
        with self._lock:
            edits, self._edits = self._edits, []
            return edits
