"""Waypoints in the mission frame, and the thesis's waypoints file (the route itself is ``aroa_bt.core.route``).

A mission's waypoint is ``[x, y]`` or ``{x, y, heading, wait, action, name}``: on arrival the
rover faces ``heading`` (deg, clockwise from +y), holds still ``wait`` s and does each ``action``
(a node of the tree does each: ``aroa_bt.behaviours.waypoint_actions``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import COORDINATE_LIMIT_M, known_keys, number, pair

#: The keys of a waypoint given as a mapping.
WAYPOINT_KEYS = ("x", "y", "heading", "wait", "action", "name")
#: The longest hold at a waypoint, s (a longer one is a mistake, or a pause the operator gives).
WAIT_LIMIT_S = 3600.0


@dataclass(frozen=True)
class Waypoint:
    x: float
    y: float
    #: True for a waypoint the avoidance put before the route.
    inserted: bool = False
    #: The heading to face on arrival, deg (None: as the rover arrives).
    heading: float | None = None
    #: How long to hold still on arrival, s.
    wait: float = 0.0
    #: What to do there, in order (each by the tree's node for it).
    actions: tuple[str, ...] = ()
    #: The name snapshots and the result use (the mission's ``wp1``, ``wp2``... unless named).
    name: str = field(default="", compare=False)
    #: Its place in the mission's list (-1: not one of the mission's waypoints).
    index: int = field(default=-1, compare=False)

    @property
    def asks(self) -> tuple[str, ...]:
        """What this waypoint asks of the tree on arrival: ``heading``, ``wait``, then its actions."""
        return (("heading",) if self.heading is not None else ()) + (("wait",) if self.wait > 0 else ()) \
            + self.actions


def waypoint_from(raw: Any, file: str, key: str, index: int) -> Waypoint:
    """A mission's waypoint, ``[x, y]`` or a mapping; the errors name ``file`` and ``key``."""
    name = f"wp{index + 1}"
    if not isinstance(raw, dict):
        return Waypoint(*pair(raw, file, key, "m"), name=name, index=index)
    known_keys(raw, WAYPOINT_KEYS, file, key)
    for k in ("x", "y"):
        if k not in raw:
            raise InputError(file, f"{key}.{k}", "missing; expected a number in m")
    x, y = (number(raw[k], file, f"{key}.{k}", "m", limit=COORDINATE_LIMIT_M) for k in ("x", "y"))
    heading = None
    if raw.get("heading") is not None:
        heading = number(raw["heading"], file, f"{key}.heading", "deg", low=-180.0, low_open=True, high=180.0)
    wait = number(raw.get("wait", 0.0), file, f"{key}.wait", "s", low=0.0, high=WAIT_LIMIT_S)
    actions = raw.get("action", [])
    actions = [actions] if isinstance(actions, str) else actions
    if not isinstance(actions, list) or not all(isinstance(a, str) and a.strip() for a in actions):
        raise InputError(file, f"{key}.action", f"expected an action's name or a list of them, got {raw.get('action')!r}")
    if "name" in raw:
        name = raw["name"]
        if not isinstance(name, str) or not name.strip() or not all(c.isalnum() or c in "-_." for c in name):
            raise InputError(file, f"{key}.name", f"expected a name of letters, digits, -, _ or . "
                             f"(it names the waypoint's snapshot files), got {name!r}")
    return Waypoint(x, y, heading=heading, wait=wait, actions=tuple(actions), name=name, index=index)


def read_waypoints_file(path: str | Path) -> list[Waypoint]:
    """The thesis's format: one ``x y`` per line (metres, mission frame); ``#`` starts a comment."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise InputError(path, None, f"cannot read the waypoints file ({e.strerror})") from e
    points = []
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        fields = line.replace(",", " ").split()
        try:
            if len(fields) != 2:
                raise ValueError
            x, y = float(fields[0]), float(fields[1])
        except ValueError:
            raise InputError(path, f"line {n}", f"expected two numbers `x y` in metres, got {line!r}") from None
        # The same checks and words as a mission's inline waypoints (finite, within the limit).
        points.append(Waypoint(*pair([x, y], str(path), f"line {n}", "m"), name=f"wp{len(points) + 1}",
                               index=len(points)))
    if not points:
        raise InputError(path, None, "expected at least one `x y` line, found none")
    return points
