"""Mock drivers for tick-by-tick tests: a rover that records commands and plays scripted
telemetry, and an obstacle sensor that plays scripted scans."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from aroa_bt.drivers.rover import Command, LinkHealth, Pose, Telemetry

from aroa_bt.core.clock import Clock
from aroa_bt.core.frames import advance
from aroa_bt.core.params import Params
from aroa_bt.perception.depth_camera import CameraHealth
from aroa_bt.perception.geometry import Envelope
from aroa_bt.perception.scan import ObstacleScan, WideScan


class MockRover:
    """Records every command; reports whatever telemetry the test sets with ``report``."""

    def __init__(self, clock: Clock, pose: Pose = Pose(0.0, 0.0, 0.0)) -> None:
        self.clock = clock
        self.sent: list[tuple[float, Command, float]] = []
        self.pose = pose
        self.state = Command.STOP
        self.command_seq = 0
        self.link = LinkHealth(True)
        self._tel: Telemetry | None = None
        self._tel_seq = 0
        self.closed = False

    # RoverDriver
    def send(self, command: Command, parameter: float = 0.0) -> int:
        self.sent.append((self.clock.now(), command, parameter))
        return len(self.sent)

    def telemetry(self) -> Telemetry | None:
        return self._tel

    def health(self) -> LinkHealth:
        return self.link

    def close(self) -> None:
        self.closed = True

    # scripting
    @property
    def commands(self) -> list[Command]:
        return [c for _, c, _ in self.sent]

    @property
    def last(self) -> tuple[Command, float] | None:
        return (self.sent[-1][1], self.sent[-1][2]) if self.sent else None

    def report(self, pose: Pose | None = None, state: Command | None = None, *, take_commands: bool = True,
               **fields) -> Telemetry:
        """New telemetry stamped now. By default the rover has taken every command sent so far and
        is in the state the last of them asks for (unless ``state`` says otherwise)."""
        if pose is not None:
            self.pose = pose
        if take_commands and len(self.sent) > self.command_seq:
            self.command_seq = len(self.sent)
            last = self.sent[-1][1]
            self.state = Command.STOP if last == Command.STOPPED_BY_USER else last
        if state is not None:
            self.state = state
        self._tel_seq += 1
        self._tel = Telemetry(pose=self.pose, state=self.state, stamp=self.clock.now(), seq=self._tel_seq,
                              command_seq=self.command_seq, **fields)
        return self._tel

    def finish_turn(self) -> Telemetry:
        """The rover completed the last turn command sent: heading at its target, state STOP."""
        turns = [(cmd, target) for _, cmd, target in self.sent if cmd in (Command.TURN_LEFT, Command.TURN_RIGHT)]
        assert turns, "no turn was sent"
        return self.report(replace(self.pose, heading=turns[-1][1]), Command.STOP)

    def drive(self, distance: float) -> Telemetry:
        """The rover moved ``distance`` m along its heading (still driving)."""
        x, y = advance(self.pose.x, self.pose.y, self.pose.heading, distance)
        return self.report(Pose(x, y, self.pose.heading), Command.FORWARD)


class ScriptedObstacles:
    """An obstacle sensor that returns the scan the test sets; ``obstacle`` builds one from points."""

    def __init__(self, clock: Clock, params: Params = Params()) -> None:
        self.clock = clock
        self.envelope = Envelope.from_params(params)
        self.params = params
        self.scan: ObstacleScan | None = None
        self.camera = CameraHealth(True)
        self._seq = 0

    def latest_scan(self) -> ObstacleScan | None:
        return self.scan

    def health(self) -> CameraHealth:
        return self.camera

    def set(self, points: list[tuple[float, float]] = (), valid_fraction: float = 1.0) -> ObstacleScan:
        """A new scan stamped now with obstacles at (lateral offset m + right, forward distance m),
        the whole view's scan with them too (seen from the camera's place on the mount; free up
        to them, or to the far range, in every bearing the camera covers; a blind scan sees
        nothing, neither free nor hit)."""
        offsets = self.envelope.column_offsets()
        nearest = np.full(offsets.shape, np.inf)
        for offset, forward in points:
            i = int(np.argmin(np.abs(offsets - offset)))
            nearest[i] = min(nearest[i], forward)
        self._seq += 1
        blind = valid_fraction < self.params.min_valid_fraction
        self.scan = ObstacleScan(self.clock.now(), self._seq, offsets, nearest, valid_fraction, blind,
                                 self._wide(points, blind))
        return self.scan

    def _wide(self, points, blind: bool) -> WideScan:
        p = self.params
        origin = (p.camera_offset_x, p.camera_offset_y)
        half_fov = 35.0
        bearings = np.arange(-half_fov + p.wide_scan_bin / 2, half_fov, p.wide_scan_bin)
        hit = np.full(bearings.shape, np.inf)
        for offset, forward in () if blind else points:
            dx, dy = offset - origin[0], forward - origin[1]
            b = math.degrees(math.atan2(dx, dy))
            i = int(np.argmin(np.abs(bearings - b)))
            if abs(bearings[i] - b) <= p.wide_scan_bin:
                hit[i] = min(hit[i], math.hypot(dx, dy))
        free = np.zeros(bearings.shape) if blind else np.minimum(hit, p.max_range)
        near = np.full(bearings.shape, p.min_range)
        return WideScan(self.clock.now(), self._seq, origin, bearings, hit, free, near)

    def clear(self) -> ObstacleScan:
        return self.set([])

    def box(self, offset: float, width: float, forward: float) -> ObstacleScan:
        """A flat obstacle face ``width`` m wide centred at ``offset``, ``forward`` m ahead."""
        offsets = self.envelope.column_offsets()
        pts = [(float(o), forward) for o in offsets if abs(o - offset) <= width / 2]
        return self.set(pts)
