"""The gyro's scale, measured by turning in place and checking the turns with the scan matcher.

The firmware integrates the gyro's z rate times ``GYRO_SCALE`` (``firmware/aroa_rover/gyro_scale.h``).
A scale that is off by ``e`` turns every 360 deg the rover turns into ``360 (1 + e)`` of heading:
0.3 % is 1 deg a turn. The rover stands facing something with corners (furniture, a room's
walls), makes a map of what it sees, turns ``turns`` full turns clockwise in quarter turns, and
matches what it sees against that map: the match's heading less the odometry's is the error the
turns left. Then as many turns anticlockwise, and the same again. A scale error moves the heading
one way turning clockwise and the other way turning back; a gyro bias the learnt bias misses moves
it the same way both times, with the time turned: the half difference of the two is the scale's
alone (the way UMBmark separates a robot's odometry errors by driving a square both ways).

    true rotation = k x the gyro's rotation,   k = 1 + (d_cw - d_ccw) / (2 x 360 x turns)

and the new scale is ``k`` times the one the firmware was built with.

Nothing moves unless the rover's link is healthy and the first view matches itself; any failure,
an exception or Ctrl-C sends STOP.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from aroa_bt.core.clock import Clock
from aroa_bt.core.frames import wrap_deg
from aroa_bt.core.params import Params
from aroa_bt.drivers.link import CommandRequest, RoverLink
from aroa_bt.drivers.rover import Command, Pose, Telemetry
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.scan_match import MatchField, MatchResult, MatchWindow, ScanMatcher, scan_points
from aroa_bt.perception.sensor import ObstacleSensor

#: The scale the firmware is built with when nothing has calibrated it (``gyro_scale.h``).
DEFAULT_SCALE = 1.01
#: The match after the turns searches this far round the odometry's pose: m, and deg.
SEARCH_XY, SEARCH_HEADING = 0.15, 10.0
#: A quarter turn: the rover's turns are to absolute headings, so each goes 90 deg on.
STEP = 90.0
_DEFINE = re.compile(r"^\s*#define\s+GYRO_SCALE\s+([0-9.eE+-]+)f?\s*$", re.M)


class CalibrationError(RuntimeError):
    """The calibration could not measure the scale; the rover was sent STOP."""


@dataclass(frozen=True)
class GyroCalibration:
    """What the turns measured. Headings in deg, clockwise positive."""

    turns: int
    #: Heading error (true less odometry) the clockwise turns added, and the anticlockwise ones.
    error_cw: float
    error_ccw: float
    #: The matches' heading standard deviation, deg (the worst of the three views).
    heading_sigma: float
    scale_before: float
    #: True rotation over the gyro's: the new scale is ``scale_before x k``.
    k: float
    #: The part the bias missed, deg/s over the time turned (same sign both ways).
    bias_error_dps: float
    seconds_turning: float

    @property
    def scale(self) -> float:
        return self.scale_before * self.k

    @property
    def uncertainty(self) -> float:
        """One standard deviation of ``k``, from the matches' heading uncertainty."""
        # d_cw - d_ccw = -h0 + 2 h1 - h2 of three matches, each within heading_sigma: sqrt(6) of it.
        return math.sqrt(6.0) * self.heading_sigma / (2.0 * 360.0 * self.turns)

    def lines(self) -> list[str]:
        return [f"{self.turns} turn(s) each way: heading error {self.error_cw:+.2f} deg clockwise, "
                f"{self.error_ccw:+.2f} deg back (matches within {self.heading_sigma:.2f} deg)",
                f"scale error {100 * (self.k - 1):+.3f} % (+- {100 * self.uncertainty:.3f} %); bias left "
                f"{self.bias_error_dps:+.4f} deg/s over {self.seconds_turning:.0f} s of turning",
                f"GYRO_SCALE {self.scale_before:.5f} -> {self.scale:.5f}"]


def read_scale(header: Path) -> float:
    """The ``GYRO_SCALE`` a header defines (``DEFAULT_SCALE`` when the file is missing)."""
    if not header.exists():
        return DEFAULT_SCALE
    m = _DEFINE.search(header.read_text())
    if m is None:
        raise CalibrationError(f"{header}: no '#define GYRO_SCALE <number>f' line")
    return float(m.group(1))


def write_scale(header: Path, cal: GyroCalibration) -> None:
    """The header the firmware includes (``config.h``), with how it was measured."""
    text = ("// The gyro's scale: the firmware multiplies the gyro's rate by it (rover.cpp).\n"
            "// Written by `aroa calibrate gyro`:\n"
            + "".join(f"//   {line}\n" for line in cal.lines())
            + "// Rebuild and upload the firmware (make -C firmware/aroa_rover upload) for it to count.\n"
            f"#define GYRO_SCALE {cal.scale:.5f}f\n")
    header.write_text(text)


class GyroCalibrator:
    """Turns the rover in place and measures the gyro's scale (see the module's docstring).

    Blocking: a command-line procedure, not a tree node; it steps the clock it is given (the
    simulator's advances with it)."""

    def __init__(self, link: RoverLink, sensor: ObstacleSensor, clock: Clock, params: Params,
                 scale_before: float = DEFAULT_SCALE, period: float = 0.05) -> None:
        self.link, self.sensor, self.clock, self.p = link, sensor, clock, params
        self.scale_before = scale_before
        self.period = period
        self._matcher = ScanMatcher(params)

    def measure(self, turns: int = 2, rest: float = 2.0, turn_timeout: float = 30.0) -> GyroCalibration:
        if turns < 1:
            raise ValueError("turns must be at least 1")
        try:
            self._wait_ready(rest)
            field = self._map_here(rest)
            start = self._odom()
            base = self._match(field, start)  # the first view against its own map: ~0
            t0 = self.clock.now()
            self._turn(Command.TURN_RIGHT, turns, start.heading, turn_timeout)
            t_cw = self.clock.now() - t0
            self._rest(rest)
            after_cw = self._match(field, self._odom())
            t1 = self.clock.now()
            self._turn(Command.TURN_LEFT, turns, self._odom().heading, turn_timeout)
            t_ccw = self.clock.now() - t1
            self._rest(rest)
            after_ccw = self._match(field, self._odom())
        finally:
            self.link.stop()
        d0 = wrap_deg(base[0].heading - base[1].heading)
        d1 = wrap_deg(after_cw[0].heading - after_cw[1].heading)
        d2 = wrap_deg(after_ccw[0].heading - after_ccw[1].heading)
        d_cw, d_ccw = d1 - d0, d2 - d1
        gain = (d_cw - d_ccw) / (2.0 * 360.0 * turns)
        bias = (d_cw + d_ccw) / max(t_cw + t_ccw, 1e-9)  # what is left is a rate, the same both ways
        sigma = max(math.sqrt(max(0.0, m.covariance[2, 2])) for m, _ in (base, after_cw, after_ccw))
        return GyroCalibration(turns, d_cw, d_ccw, sigma, self.scale_before, 1.0 + gain, bias, t_cw + t_ccw)

    # ------------------------------------------------------------------ steps
    def _tel(self) -> Telemetry:
        tel = self.link.telemetry()
        health = self.link.health()
        if not health.ok:
            raise CalibrationError(f"rover link: {health.reason}")
        if tel is None:
            raise CalibrationError("no telemetry from the rover")
        if self.clock.now() - tel.stamp > self.p.pose_timeout:
            raise CalibrationError(f"pose stale: no telemetry for {self.clock.now() - tel.stamp:.2f} s")
        if not tel.pose_valid:
            raise CalibrationError("the rover reports no valid pose (encoders)")
        return tel

    def _odom(self) -> Pose:
        return self._tel().pose

    def _step(self, request: CommandRequest | None) -> None:
        self.link.flush(request)
        self.clock.sleep(self.period)

    def _wait_ready(self, rest: float) -> None:
        """Telemetry and a camera frame, within ``connect_timeout``; STOP meanwhile."""
        end = self.clock.now() + max(self.p.connect_timeout, rest)
        while self.link.telemetry() is None or self.sensor.latest_scan() is None:
            if self.clock.now() > end:
                raise CalibrationError("no telemetry or no camera frame: is the rover on and the camera plugged in?")
            self._step(None)
        self._tel()

    def _rest(self, seconds: float) -> None:
        """STOP for ``seconds``: the firmware learns the bias while still; the view settles."""
        end = self.clock.now() + seconds
        while self.clock.now() < end:
            self._step(None)
            self._tel()

    def _map_here(self, rest: float) -> MatchField:
        """A map of the view from where the rover stands, from the scans of ``rest`` seconds."""
        m = LocalMap(self.p)
        end, seq = self.clock.now() + rest, None
        while self.clock.now() < end:
            self._step(None)
            tel, scan = self._tel(), self.sensor.latest_scan()
            if scan is not None and scan.seq != seq and not scan.blind:
                seq = scan.seq
                m.update(tel.pose, scan, tel.ir_ranges, self.clock.now())
        if m.stamp is None:
            raise CalibrationError("the camera saw nothing to map: face the rover towards furniture or walls")
        pose = self._odom()
        res = m.resolution
        reach = self.p.max_range + SEARCH_XY + 0.5
        n = int(math.ceil(2 * reach / res))
        cell0 = (int(math.floor(pose.x / res)) - n // 2, int(math.floor(pose.y / res)) - n // 2)
        field = MatchField.from_logodds(m.lasting(cell0, (n, n)), (cell0[0] * res, cell0[1] * res), res, self.p)
        return field

    def _match(self, field: MatchField, odom: Pose) -> tuple[MatchResult, Pose]:
        """The newest scan matched round the odometry's pose; refused unless it fixes the heading."""
        scan = self.sensor.latest_scan()
        if scan is None or scan.blind or scan.wide is None:
            raise CalibrationError("the camera is blind: no view to check the turns against")
        off, fwd = scan_points(scan.wide, self.p.max_range)
        if off.size < self.p.loc_min_matched:
            raise CalibrationError(f"only {off.size} points in view: face the rover towards furniture or walls")
        m = self._matcher.match(field, off, fwd, odom, MatchWindow(SEARCH_XY, SEARCH_XY, SEARCH_HEADING))
        if m is None or m.score < self.p.loc_min_score or m.matched < self.p.loc_min_matched:
            raise CalibrationError("the view after the turns does not match the one before: is something moving?")
        if any(m.edge):
            raise CalibrationError("the match lies on the search's border: the gyro is far off, or the view changed")
        sigma = math.sqrt(max(0.0, m.covariance[2, 2]))
        if sigma > self.p.loc_constrained_heading:
            raise CalibrationError(f"the view fixes the heading only to {sigma:.1f} deg: "
                                   "face the rover towards a corner or furniture, not one flat wall")
        return m, odom

    def _turn(self, command: Command, turns: int, heading: float, timeout: float) -> None:
        """``turns`` full turns, each in quarter turns to absolute headings, each to its end."""
        sign = 1.0 if command == Command.TURN_RIGHT else -1.0
        for k in range(1, 4 * turns + 1):
            target = wrap_deg(heading + sign * STEP * k)
            request = CommandRequest(command, target, "gyro calibration")
            self._step(request)
            sent = self.link.sent
            end = self.clock.now() + timeout
            while True:
                tel = self._tel()
                if sent.taken_by(tel) and tel.state == Command.STOP:
                    break
                if self.clock.now() > end:
                    raise CalibrationError(f"turn to {target:.0f} deg not done in {timeout:.0f} s")
                self._step(request)
            self._rest(0.3)
