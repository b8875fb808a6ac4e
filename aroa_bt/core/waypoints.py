"""Waypoints in the mission frame, and the thesis's waypoints file (the route itself is ``aroa_bt.core.route``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import pair


@dataclass(frozen=True)
class Waypoint:
    x: float
    y: float
    #: True for a waypoint the avoidance put before the route.
    inserted: bool = False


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
        points.append(Waypoint(*pair([x, y], str(path), f"line {n}", "m")))
    if not points:
        raise InputError(path, None, "expected at least one `x y` line, found none")
    return points
