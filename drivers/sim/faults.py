"""Faults a simulated world switches on under ``faults:`` (all optional).

Times are simulation seconds from the start of the run; ``start`` defaults to 0 and
``duration`` to the rest of the run unless said otherwise.

``encoder_glitch: {rate: p, start: s, duration: d}``
    Each encoder read (20 Hz, with the telemetry) of each encoder jumps by more than 15000
    counts with probability ``p``. The firmware's glitch filter rejects that encoder and uses the
    other alone, so the pose stays fine; when both glitch in the same read (probability p^2) no
    pose is computed: the telemetry repeats the last good pose with ``pose_valid`` False and the
    counts are taken up at the next good read. ``health().counters`` counts the glitches
    (``glitches``), the reads with one encoder rejected (``one_encoder_reads``) and those with
    no pose (``pose_invalid``).
``pose_freeze_after_turn: {turn: n}``
    The thesis's worst failure: after the n-th turn (1 = the first) has ended, the reported pose
    no longer changes although telemetry keeps coming and the rover keeps moving. Nothing in
    the telemetry says so; the firmware's own heading (for later turns) still works.
``telemetry_dropout: {start: s, duration: d}``
    No telemetry at all in [s, s + d) (the sequence numbers show the gap afterwards). The
    rover still takes commands.
``camera_drop: {rate: p, start: s, duration: d}``
    Each frame is lost with probability ``p``: its sequence number is used but the frame never
    arrives (the camera's ``dropped`` counter counts them).
``camera_blind: {start: s, duration: d}``
    Frames keep coming on time but every pixel is NaN (a covered or dazzled lens).
``link_fault: {start: s, duration: d, lose_commands: false}``
    The serial link is down: ``health()`` is not ok and no telemetry arrives in [s, s + d). With
    ``lose_commands: true`` commands sent meanwhile are lost as well (not taken, the rover keeps
    doing what it did); by default they still get through.
``kidnap: {at: s, dx: m, dy: m, dheading: deg}``
    The rover is lifted and put down elsewhere: at time ``at`` (required) the true pose moves by
    (``dx``, ``dy``) in the mission frame and turns by ``dheading`` (clockwise; each 0 by
    default), at once. Neither the encoders nor the gyro see it: the firmware's pose carries on
    from where it was, so the odometry is off by the move from then on. The rover is put down
    where asked, obstacles or not (a contact there counts as a collision).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import join, known_keys, mapping, number

#: s: the longest start or duration a fault window may be given (about 115 days of sim time).
TIME_LIMIT = 1e7


@dataclass(frozen=True)
class Window:
    """A time window [start, start + duration) of simulation time, s."""

    start: float = 0.0
    duration: float = math.inf

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration


@dataclass(frozen=True)
class RateFault:
    rate: float
    window: Window = Window()

    def active(self, t: float) -> bool:
        return self.rate > 0 and self.window.active(t)


@dataclass(frozen=True)
class LinkFault:
    window: Window
    lose_commands: bool = False


@dataclass(frozen=True)
class Kidnap:
    """The true pose's move at run time ``at`` (s): ``dx``, ``dy`` in m, ``dheading`` in deg clockwise."""

    at: float
    dx: float = 0.0
    dy: float = 0.0
    dheading: float = 0.0


@dataclass(frozen=True)
class Faults:
    encoder_glitch: RateFault | None = None
    pose_freeze_after_turn: int | None = None
    telemetry_dropout: Window | None = None
    camera_drop: RateFault | None = None
    camera_blind: Window | None = None
    link_fault: LinkFault | None = None
    kidnap: Kidnap | None = None

    @classmethod
    def from_mapping(cls, data: Any, file: str | None = None, key: str = "faults") -> "Faults":
        if data is None:
            return cls()
        data = mapping(data, file, key, "fault names to their settings")
        known_keys(data, _NAMES, file, key)
        out: dict[str, Any] = {}
        for name, value in data.items():
            k = join(key, name)
            out[name] = _PARSERS[name](value if value is not None else {}, file, k)
        return cls(**out)

    def names(self) -> list[str]:
        return [n for n in _NAMES if getattr(self, n) is not None]


def _window(d: Mapping[str, Any], file: str | None, key: str) -> Window:
    start = number(d.get("start", 0.0), file, join(key, "start"), "s", low=0.0, high=TIME_LIMIT)
    duration = d.get("duration", math.inf)
    if duration != math.inf:
        duration = number(duration, file, join(key, "duration"), "s", low=0.0, low_open=True, high=TIME_LIMIT)
    return Window(start, duration)


def _rate(value: Any, file: str | None, key: str) -> RateFault:
    d = mapping(value, file, key, "rate (probability 0..1), optional start and duration in s")
    known_keys(d, ("rate", "start", "duration"), file, key)
    if "rate" not in d:
        raise InputError(file, join(key, "rate"), "missing; expected a probability from 0 to 1")
    rate = number(d["rate"], file, join(key, "rate"), "probability 0..1", low=0.0, high=1.0)
    return RateFault(rate, _window(d, file, key))


def _timed(value: Any, file: str | None, key: str) -> Window:
    d = mapping(value, file, key, "start and duration in s")
    known_keys(d, ("start", "duration"), file, key)
    return _window(d, file, key)


def _link(value: Any, file: str | None, key: str) -> LinkFault:
    d = mapping(value, file, key, "start and duration in s, optional lose_commands")
    known_keys(d, ("start", "duration", "lose_commands"), file, key)
    lose = d.get("lose_commands", False)
    if not isinstance(lose, bool):
        raise InputError(file, join(key, "lose_commands"), f"expected true or false, got {lose!r}")
    return LinkFault(_window(d, file, key), lose)


def _freeze(value: Any, file: str | None, key: str) -> int:
    d = mapping(value, file, key, "turn: the turn after which the pose freezes, 1 = first")
    known_keys(d, ("turn",), file, key)
    turn = d.get("turn", 1)
    if isinstance(turn, bool) or not isinstance(turn, int) or turn < 1:
        raise InputError(file, join(key, "turn"), f"expected a whole number >= 1 (1 = the first turn), got {turn!r}")
    return turn


#: m, deg: the largest move and turn a kidnap may be given.
KIDNAP_MOVE_LIMIT, KIDNAP_TURN_LIMIT = 100.0, 180.0


def _kidnap(value: Any, file: str | None, key: str) -> Kidnap:
    d = mapping(value, file, key, "at (s), dx and dy (m), dheading (deg)")
    known_keys(d, ("at", "dx", "dy", "dheading"), file, key)
    if "at" not in d:
        raise InputError(file, join(key, "at"), "missing; expected the time of the move in s")
    at = number(d["at"], file, join(key, "at"), "s", low=0.0, high=TIME_LIMIT)
    dx, dy = (number(d.get(k, 0.0), file, join(key, k), "m", limit=KIDNAP_MOVE_LIMIT) for k in ("dx", "dy"))
    dh = number(d.get("dheading", 0.0), file, join(key, "dheading"), "deg", limit=KIDNAP_TURN_LIMIT)
    return Kidnap(at, dx, dy, dh)


_PARSERS = {
    "encoder_glitch": _rate,
    "pose_freeze_after_turn": _freeze,
    "telemetry_dropout": _timed,
    "camera_drop": _rate,
    "camera_blind": _timed,
    "link_fault": _link,
    "kidnap": _kidnap,
}
_NAMES = tuple(_PARSERS)
