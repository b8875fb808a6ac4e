"""The simulated rover: the Arduino firmware on a skid-steer platform with real flaws.

What the firmware does (and this model does)
    * STOP / STOPPED_BY_USER: both sides to zero. Always taken, also during a turn (a turn is
      then abandoned where it is).
    * FORWARD with a speed in m/s (0 = ``DEFAULT_FORWARD_SPEED``, 0.1 m/s = 2770 counts/s per
      side); BACKWARD likewise backwards (0 = ``DEFAULT_BACKWARD_SPEED``, 0.05 m/s). A speed
      that is negative, not finite or above ``MAX_LINEAR_SPEED`` is refused: not taken
      (``command_seq`` does not move; ``counters["refused"]``), the rover keeps doing what it
      did. FORWARD is refused too while ``front_obstacle`` is set. Taken again while already
      driving the same way, only the speed changes.
    * TURN_RIGHT / TURN_LEFT with an absolute target heading (deg): the relative angle
      ``wrap(target - heading estimate)`` is turned in place. The sign of the error picks the
      direction (the shortest way, whichever turn command was sent); the sides run at
      +-2500 counts/s (about ``TURN_RATE`` = 35.7 deg/s with the effective track width
      ``TRACK_WIDTH`` = 0.29 m). When the turn starts and after every gyro sample the error is
      ``turned - relative angle``, ``turned`` being the sum of the heading increments (below)
      since the turn began: error > 1.1 deg turns left (left side -2500, right +2500), error
      < -1.1 deg turns right (left +2500, right -2500), and once |error| <=
      ``HEADING_THRESHOLD`` (1.1 deg) both sides go to 0 and the state to STOP. The wheels coast after that (motor
      time constant ``MOTOR_TAU``); the heading keeps integrating the gyro, so the coast is in
      the estimate. A turn starts at once when a gyro bias is known (``BIAS_MIN_SAMPLES`` still
      samples, 1 s); only before that does it first stop and wait, in the turn's state, until that
      many still samples are in (the firmware's ``calibrating`` flag; the model does not report
      it).
    * During a turn every command except STOP and STOPPED_BY_USER is ignored (not taken,
      ``counters["ignored"]``). A turn command is carried out once.

Heading (every ``GYRO_PERIOD`` = 10 ms, whatever the rover does)
    1. Read the gyro's z rate ``g`` (deg/s clockwise) and both encoders; ``cl``, ``cr`` are
       each side's counts since the previous sample, ``dl = cl / COUNTS_PER_M``, ``dr = cr /
       COUNTS_PER_M`` (m).
    2. At rest, i.e. both sides commanded 0 and ``cl == cr == 0`` (no count on either side) in
       this sample and the ``REST_SAMPLES`` (5) before it (the wheels may still creep by less
       than a count per sample while they settle): the rover is not turning, so the sample
       teaches the bias and the heading holds: the firmware's filter (``gyro_bias.py``),
       ``n = min(n + 1, BIAS_WINDOW)``; ``bias += (g - bias) / n``, a running mean of the still
       samples whose weight grows with the time stood still, over at most the last
       ``BIAS_WINDOW`` (10 s) of them; any other sample lowers ``n`` to at most ``BIAS_PRIOR``
       (1 s), so after a motion the old bias counts as 1 s of still samples.
    3. Otherwise ``gyro = GYRO_SCALE (g - bias) GYRO_PERIOD`` (deg) and
         * driving straight (state FORWARD or BACKWARD): a complementary blend with the
           encoders' differential yaw ``enc = degrees((dl - dr) / TRACK_WIDTH)``:
           ``heading += (1 - ENCODER_WEIGHT) gyro + ENCODER_WEIGHT enc``;
         * otherwise (turning, coasting, calibrating): ``heading += gyro``.
       The heading is wrapped to (-180, 180].
    Before any still sample the bias is taken as 0; the firmware has been standing for
    ``PRE_RUN_REST`` s before the run starts (it boots before a mission), so it has one.

Position (with each telemetry report, 20 Hz)
    Both encoders are read through the glitch filter: an encoder whose count moved by more
    than ``GLITCH_THRESHOLD`` (15000) since its last good read is invalid. The distance so far
    is the mean of the valid encoders' counts / ``COUNTS_PER_M`` (one encoder alone when the
    other is invalid; none valid: no pose, ``pose_valid`` False, and the counts are taken up at
    the next good read); ``d`` is its change since the last good read. The pose integrates
    ``x += d sin(h), y += d cos(h)`` with ``h`` the mean of the heading estimate at the last
    read and now, in every state (a turn in place gives d of about 0). BACKWARD gives d < 0.

IR rangers and ``front_obstacle`` (when the world has them, ``ir.py``)
    With each report the four GP2D12 are read: ``Telemetry.ir_ranges`` = (front-right,
    front-left, down-right, down-left) in m, NaN = no valid reading. ``front_obstacle`` is set
    when a front ranger saw something at or nearer than ``ir.FRONT_STOP`` (0.20 m, including
    nearer than its 0.10 m range) in two readings in a row, and cleared by a reading where
    neither does; while set it is in ``Telemetry.faults``, FORWARD is refused and a rover
    driving forward is stopped (state STOP). BACKWARD and turns are still taken.

The platform's flaws (the truth the estimate does not see)
    Each side's encoder has a small scale error; the wheels lose a little of their travel to
    slip; driving straight the platform yaws a little (``DRIFT_SIGMA``, drawn per leg, with a
    random walk: the gyro sees it, the encoders do not); in a turn in place the true yaw is
    the wheels' yaw times a factor drawn per turn (``platform.turn_slip``; the encoders'
    differential yaw is then wrong, the gyro is not); the gyro has a per-run bias that walks,
    white noise and a gain error that ``GYRO_SCALE`` does not correct. With contact ``stop``
    the simulation's ``contact`` check refuses a true motion into an obstacle: the wheels
    spin (the encoders count), the true pose stays.

Telemetry at 20 Hz: pose (heading in degrees), state, the clock time, a sequence number, the
seq of the last command taken, whether the pose is valid, ``faults`` (``front_obstacle``), the
IR ranges and the battery's voltage (read every ``battery.READ_PERIOD``, ``battery.py``; NaN
without a battery model). Faults (``faults.py``) act on the encoders, the reported pose, the telemetry,
the link and (``kidnap``) the true pose. All randomness comes from the generators handed in (seeded by the simulation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from aroa_bt.drivers.rover import (
    DEFAULT_BACKWARD_SPEED,
    DEFAULT_FORWARD_SPEED,
    MAX_LINEAR_SPEED,
    Command,
    LinkHealth,
    Pose,
    Telemetry,
)

from aroa_bt.core.frames import wrap_deg

from .battery import READ_PERIOD as BATTERY_READ_PERIOD
from .battery import SimBattery
from .faults import Faults
from .gyro_bias import GyroBias
from .settings import TURN_SLIP

COUNTS_PER_M = 27700.0
FORWARD_COUNTS = DEFAULT_FORWARD_SPEED * COUNTS_PER_M  # counts/s per side: 0.1 m/s
TURN_COUNTS = 2500.0  # counts/s per side, opposite directions
#: Effective track width of the skid-steer platform for turning in place, m.
TRACK_WIDTH = 0.29
#: Yaw rate of a turn in place, deg/s (before the per-turn skid variation).
TURN_RATE = math.degrees(2 * TURN_COUNTS / COUNTS_PER_M / TRACK_WIDTH)
MOTOR_TAU = 0.05  # s, first-order response of each side's speed (RoboClaw PID + inertia)
GLITCH_THRESHOLD = 15000  # counts in one read: the firmware's glitch filter
GLITCH_JUMP = 2 ** 16 // 2  # counts: the corruption the thesis's filter was written for
HEADING_THRESHOLD = 1.1  # deg: a turn ends within this error
GYRO_PERIOD = 0.010  # s: the gyro and the encoders are sampled for the heading this often
GYRO_SCALE = 1.01  # the firmware's correction of the gyro's scale
REST_SAMPLES = 5  # samples (50 ms) without a count before the rover is at rest
_BIAS = GyroBias(GYRO_PERIOD)  # the firmware's filter at this sample period
BIAS_MIN_SAMPLES = _BIAS.min_samples  # still samples (1 s) before a turn may start
BIAS_WINDOW = _BIAS.window  # still samples (10 s) the bias's running mean spans at most
BIAS_PRIOR = _BIAS.prior  # still samples (1 s) the old bias counts as after a motion
ENCODER_WEIGHT = 0.05  # weight of the encoders' yaw in the heading while driving straight
PRE_RUN_REST = 2.0  # s the firmware has stood still before the run starts
TELEMETRY_PERIOD = 0.05  # s (20 Hz)
PHYSICS_PERIOD = GYRO_PERIOD  # s: physics and the firmware's heading step run together

# The platform's flaws, drawn once per run (or per leg / turn where said).
ENCODER_SCALE_SIGMA = 0.004  # relative scale error of each side's encoder
SLIP_MEAN, SLIP_SIGMA = 0.012, 0.003  # fraction of the wheel travel lost to slip going forward
TURN_SKID_SIGMA = 0.03  # relative variation of the wheel speed of each turn (the encoders see it)
DRIFT_SIGMA = 0.15  # deg/s at 0.1 m/s: true yaw rate while driving straight, drawn per leg
DRIFT_WALK = 0.05  # deg/s per sqrt(s): its random walk
GYRO_BIAS_SIGMA = 0.5  # deg/s, per run
GYRO_BIAS_WALK = 0.01  # deg/s per sqrt(s)
GYRO_NOISE = 0.15  # deg/s per sample
GYRO_GAIN_SIGMA = 0.003  # relative, per run: what GYRO_SCALE does not correct

_EPS = 1e-9
_REST = 1e-4  # m/s: a side slower than this with a zero target has stopped
_DRIVING = (Command.FORWARD, Command.BACKWARD)

#: ``contact(x0, y0, h0, x1, y1, h1)``: True when the true move from the first pose to the
#: second would push the footprint into an obstacle (the simulation's check).
ContactCheck = Callable[[float, float, float, float, float, float], bool]
#: ``ir(pose)``: the four IR readings (m, NaN = none) and whether each front ranger sees
#: something at or nearer than the stop distance.
IrReader = Callable[[Pose], tuple[tuple[float, float, float, float], tuple[bool, bool]]]


@dataclass
class _Turn:
    """The firmware's turn in progress."""

    target: float  # relative angle to turn, deg, clockwise
    calibrating: bool
    turned: float = 0.0  # heading increments since the turn began, deg
    direction: int = 0  # +1 right (clockwise), -1 left, 0 stopped
    skid: float = 1.0


class SimRover:
    """Implements ``RoverDriver`` on simulated time; the simulation calls :meth:`advance`.

    ``turn_slip`` is the world's ``platform.turn_slip``; ``contact`` and ``ir`` are the
    simulation's checks (None: no obstacles stop the rover / no IR rangers fitted)."""

    def __init__(self, start: Pose, t0: float, rng: np.random.Generator, fault_rng: np.random.Generator,
                 faults: Faults | None = None, turn_slip: float = TURN_SLIP,
                 contact: ContactCheck | None = None, ir: IrReader | None = None,
                 rest_before: float | None = None, battery: SimBattery | None = None) -> None:
        self._rng = rng
        self._fault_rng = fault_rng
        self.faults = faults or Faults()
        self.contact = contact
        self.ir = ir
        self.turn_slip = float(turn_slip)
        self._t = float(t0)
        self._t0 = float(t0)
        # Truth.
        self.true_x, self.true_y, self.true_heading = float(start.x), float(start.y), float(start.heading)
        self.true_distance = 0.0
        self._vl = self._vr = 0.0  # wheel surface speeds, m/s
        self._tl = self._tr = 0.0  # their targets
        self._true_yaw = 0.0  # true yaw since the last gyro sample, deg clockwise
        self._drift = 0.0
        self._turn_yaw = 1.0  # true yaw / wheel yaw of the current turn in place
        # Per-run flaws.
        self._scale_l = 1.0 + rng.normal(0.0, ENCODER_SCALE_SIGMA)
        self._scale_r = 1.0 + rng.normal(0.0, ENCODER_SCALE_SIGMA)
        self._slip = float(np.clip(rng.normal(SLIP_MEAN, SLIP_SIGMA), 0.0, 0.1))
        self._gyro_bias = rng.normal(0.0, GYRO_BIAS_SIGMA)
        self._gyro_gain = (1.0 + rng.normal(0.0, GYRO_GAIN_SIGMA)) / GYRO_SCALE
        # Encoders (counts, as the hardware keeps them).
        self._enc = [0.0, 0.0]
        # The firmware's state and estimate.
        self.state = Command.STOP
        self._turn: _Turn | None = None
        self.est_x, self.est_y, self.est_heading = self.true_x, self.true_y, self.true_heading
        self._bias = GyroBias(GYRO_PERIOD)  # the firmware's gyro bias, deg/s
        self.battery = battery
        self._battery_voltage = math.nan
        self._k_battery = 0  # battery reads so far (the next is due at _k_battery * its period)
        self._still = 0  # gyro samples in a row with both sides commanded 0 and no count
        self._gyro_counts = [0, 0]  # encoder counts at the last gyro sample
        self._read_counts = [0, 0]  # at the last good pose read, per encoder
        self._distance = 0.0  # the distance the encoders gave at the last good read, m
        self._read_heading = self.est_heading
        self._pose_valid = True
        self._frozen: Pose | None = None
        self.front_obstacle = False
        self._front_near = (False, False)
        self._ir_ranges: tuple[float, ...] = ()
        self.turns_done = 0
        self._kidnap_due = self.faults.kidnap is not None
        rest = PRE_RUN_REST if rest_before is None else rest_before
        for _ in range(int(round(rest / GYRO_PERIOD))):
            self._bias.add(self._gyro(0.0))
        self._still = REST_SAMPLES + 1 if rest > 0 else 0
        # Link.
        self._seq = 0
        self._taken_seq = 0
        self._tel_seq = 0
        self._telemetry: Telemetry | None = None
        self._closed = False
        self.commands: list[tuple[float, Command, float]] = []
        self.counters = {"commands": 0, "ignored": 0, "refused": 0, "lost": 0, "telemetry": 0,
                         "telemetry_lost": 0, "glitches": 0, "one_encoder_reads": 0, "pose_invalid": 0}
        # Periodic events: counters from t0 so the times do not drift.
        self._k_phys = 1
        self._k_tel = 1

    # ------------------------------------------------------------------ RoverDriver
    def send(self, command: Command, parameter: float = 0.0) -> int:
        command = Command(command)
        self._seq += 1
        self.counters["commands"] += 1
        self.commands.append((self._t, command, float(parameter)))
        link = self.faults.link_fault
        if link is not None and link.lose_commands and link.window.active(self._run_time):
            self.counters["lost"] += 1
            return self._seq
        stop = command in (Command.STOP, Command.STOPPED_BY_USER)
        if (self._closed or self._turn is not None) and not stop:
            self.counters["ignored"] += 1
            return self._seq
        if command in _DRIVING and not self._speed_ok(command, parameter):
            self.counters["refused"] += 1
            return self._seq
        self._taken_seq = self._seq
        self._take(command, float(parameter))
        return self._seq

    def telemetry(self) -> Telemetry | None:
        return self._telemetry

    def health(self) -> LinkHealth:
        counters = {k: float(v) for k, v in self.counters.items()}
        if self._closed:
            return LinkHealth(False, "closed", counters)
        link = self.faults.link_fault
        if link is not None and link.window.active(self._run_time):
            return LinkHealth(False, "simulated link fault: no answer from the rover", counters)
        return LinkHealth(True, "", counters)

    def close(self) -> None:
        if not self._closed:
            self._take(Command.STOP, 0.0)
            self._closed = True

    def report(self) -> None:
        """Publish a telemetry report now, off the 20 Hz grid (the simulation does at its start,
        so a driver has telemetry before the clock first moves)."""
        self._telemetry_tick(self._t)

    # ------------------------------------------------------------------ what the simulation reads
    @property
    def time(self) -> float:
        return self._t

    @property
    def true_pose(self) -> Pose:
        return Pose(self.true_x, self.true_y, wrap_deg(self.true_heading))

    @property
    def estimated_pose(self) -> Pose:
        """The firmware's own estimate (what it uses to turn)."""
        return Pose(self.est_x, self.est_y, wrap_deg(self.est_heading))

    @property
    def reported_pose(self) -> Pose:
        """The pose the telemetry carries (frozen by ``pose_freeze_after_turn``)."""
        return self._frozen if self._frozen is not None else self.estimated_pose

    @property
    def _run_time(self) -> float:
        """Seconds since the run began: fault windows are given in it."""
        return self._t - self._t0

    @property
    def turning(self) -> bool:
        return self._turn is not None

    @property
    def moving(self) -> bool:
        return self._vl != 0.0 or self._vr != 0.0

    def advance(self, t: float) -> None:
        """Run the rover and its firmware up to sim time ``t``."""
        while True:
            t_phys = self._t0 + self._k_phys * PHYSICS_PERIOD
            t_tel = self._t0 + self._k_tel * TELEMETRY_PERIOD
            te = min(t_phys, t_tel)
            if te > t + _EPS:
                break
            self._move_to(te)
            if t_phys <= te + _EPS:
                self._k_phys += 1
                self._physics_tick()
                self._heading_step()
            if t_tel <= te + _EPS:
                self._k_tel += 1
                self._telemetry_tick(min(te, t), te)
        self._move_to(t)

    # ------------------------------------------------------------------ firmware: commands
    @staticmethod
    def _speed(command: Command, parameter: float) -> float:
        if parameter == 0.0:
            return DEFAULT_FORWARD_SPEED if command == Command.FORWARD else DEFAULT_BACKWARD_SPEED
        return parameter

    def _speed_ok(self, command: Command, parameter: float) -> bool:
        p = float(parameter)
        if not (math.isfinite(p) and 0.0 <= p <= MAX_LINEAR_SPEED):
            return False
        return not (command == Command.FORWARD and self.front_obstacle)

    def _take(self, command: Command, parameter: float) -> None:
        if command in (Command.STOP, Command.STOPPED_BY_USER):
            if self._turn is not None:
                self._end_turn()
            self._set_sides(0.0, 0.0)
            self.state = command
        elif command in _DRIVING:
            v = self._speed(command, parameter) * (1.0 if command == Command.FORWARD else -1.0)
            self._set_sides(v, v)
            if self.state != command:
                self._drift = self._rng.normal(0.0, DRIFT_SIGMA)
            self.state = command
        else:  # a turn
            self._set_sides(0.0, 0.0)
            self.state = command
            self._turn = _Turn(target=wrap_deg(parameter - self.est_heading),
                               calibrating=not self._bias.known,
                               skid=1.0 + self._rng.normal(0.0, TURN_SKID_SIGMA))
            self._turn_yaw = float(np.clip(1.0 + self._rng.normal(0.0, self.turn_slip), 0.5, 1.5))
            if not self._turn.calibrating:
                self._steer(self._turn)

    def _set_sides(self, left: float, right: float) -> None:
        self._tl, self._tr = left, right

    # ------------------------------------------------------------------ firmware: heading
    def _gyro(self, true_rate: float) -> float:
        """One reading of the gyro's z rate, deg/s clockwise, bias included."""
        return self._gyro_gain * true_rate + self._gyro_bias + self._rng.normal(0.0, GYRO_NOISE)

    @property
    def bias(self) -> float:
        """The firmware's gyro bias, deg/s."""
        return self._bias.mean

    @property
    def bias_samples(self) -> int:
        return self._bias.n

    def _counts(self) -> list[int]:
        return [math.floor(self._enc[0]), math.floor(self._enc[1])]

    def _heading_step(self) -> None:
        reading = self._gyro(self._true_yaw / GYRO_PERIOD)
        self._true_yaw = 0.0
        counts = self._counts()
        dl, dr = (counts[i] - self._gyro_counts[i] for i in (0, 1))
        self._gyro_counts = counts
        if self._tl == 0.0 and self._tr == 0.0 and dl == 0 and dr == 0:
            self._still += 1
        else:
            self._still = 0
        if self._still > REST_SAMPLES:
            self._bias.add(reading)
            dh = 0.0
        else:
            self._bias.moved()
            dh = GYRO_SCALE * (reading - self.bias) * GYRO_PERIOD
            if self.state in _DRIVING and self._turn is None:
                enc = math.degrees((dl - dr) / COUNTS_PER_M / TRACK_WIDTH)
                dh = (1.0 - ENCODER_WEIGHT) * dh + ENCODER_WEIGHT * enc
            self.est_heading = wrap_deg(self.est_heading + dh)
        tr = self._turn
        if tr is None:
            return
        if tr.calibrating:
            if self._bias.known:
                tr.calibrating = False
                self._steer(tr)
            return
        tr.turned += dh
        self._steer(tr)

    def _steer(self, tr: _Turn) -> None:
        error = tr.turned - tr.target
        if error > HEADING_THRESHOLD:
            self._turn_sides(-1, tr)
        elif error < -HEADING_THRESHOLD:
            self._turn_sides(+1, tr)
        else:
            self._set_sides(0.0, 0.0)
            self.state = Command.STOP
            self._end_turn()

    def _turn_sides(self, direction: int, tr: _Turn) -> None:
        if tr.direction != direction:
            v = TURN_COUNTS / COUNTS_PER_M * tr.skid
            self._set_sides(direction * v, -direction * v)
            tr.direction = direction

    def _end_turn(self) -> None:
        self._turn = None
        self.turns_done += 1
        if self.faults.pose_freeze_after_turn == self.turns_done and self._frozen is None:
            self._frozen = self.estimated_pose

    # ------------------------------------------------------------------ firmware: position, IR
    def _read_encoders(self) -> None:
        """One read of both encoders through the glitch filter; integrates the position."""
        counts = self._counts()
        reads = [float(c) for c in counts]
        glitch = self.faults.encoder_glitch
        if glitch is not None and glitch.active(self._run_time):
            hits = self._fault_rng.random(2) < glitch.rate
            for i in (0, 1):
                if hits[i]:
                    reads[i] += GLITCH_JUMP
                    self.counters["glitches"] += 1
        valid = [abs(reads[i] - self._read_counts[i]) <= GLITCH_THRESHOLD for i in (0, 1)]
        if any(valid) and not all(valid):
            self.counters["one_encoder_reads"] += 1
        if not any(valid):
            self._pose_valid = False
            self.counters["pose_invalid"] += 1
            return
        used = [counts[i] for i in (0, 1) if valid[i]]
        for i in (0, 1):
            if valid[i]:
                self._read_counts[i] = counts[i]
        distance = sum(used) / len(used) / COUNTS_PER_M
        d, self._distance = distance - self._distance, distance
        h = math.radians(self._read_heading + 0.5 * wrap_deg(self.est_heading - self._read_heading))
        self._read_heading = self.est_heading
        self.est_x += d * math.sin(h)
        self.est_y += d * math.cos(h)
        self._pose_valid = True

    def _read_ir(self) -> None:
        if self.ir is None:
            self._ir_ranges = (math.nan,) * 4
            return
        self._ir_ranges, near = self.ir(self.true_pose)
        twice = any(a and b for a, b in zip(near, self._front_near))
        if twice:
            self.front_obstacle = True
        elif not any(near):
            self.front_obstacle = False
        self._front_near = near
        if self.front_obstacle and self.state == Command.FORWARD:
            self._set_sides(0.0, 0.0)
            self.state = Command.STOP

    def _read_battery(self, run_time: float) -> None:
        """The firmware's battery read, when one is due (its 2 Hz, from the start of the run)."""
        if self.battery is None:
            return
        while run_time >= self._k_battery * BATTERY_READ_PERIOD - _EPS:
            self._battery_voltage = self.battery.read(self._k_battery * BATTERY_READ_PERIOD)
            self._k_battery += 1

    def _telemetry_tick(self, stamp: float, nominal: float | None = None) -> None:
        """A report at ``stamp``; fault windows are judged at the report's ``nominal`` time (its
        slot on the 20 Hz grid), which rounding of the clock does not move."""
        when = (stamp if nominal is None else nominal) - self._t0
        self._read_encoders()
        self._read_ir()
        self._read_battery(when)
        self._tel_seq += 1
        blocked = self.faults.telemetry_dropout is not None and self.faults.telemetry_dropout.active(when)
        link = self.faults.link_fault
        blocked = blocked or (link is not None and link.window.active(when))
        if blocked:
            self.counters["telemetry_lost"] += 1
            return
        self.counters["telemetry"] += 1
        last = self._telemetry
        pose = self.reported_pose if self._pose_valid or last is None else last.pose
        faults = frozenset(("front_obstacle",)) if self.front_obstacle else frozenset()
        self._telemetry = Telemetry(pose=pose, state=self.state, stamp=stamp, seq=self._tel_seq,
                                    command_seq=self._taken_seq, pose_valid=self._pose_valid,
                                    faults=faults, ir_ranges=self._ir_ranges,
                                    battery_voltage=self._battery_voltage)

    # ------------------------------------------------------------------ physics
    def _physics_tick(self) -> None:
        if self._kidnap_due and self._run_time >= self.faults.kidnap.at - _EPS:
            self._kidnap()
        if self.state in _DRIVING:
            self._drift += self._rng.normal(0.0, DRIFT_WALK * math.sqrt(PHYSICS_PERIOD))
        self._gyro_bias += self._rng.normal(0.0, GYRO_BIAS_WALK * math.sqrt(PHYSICS_PERIOD))

    def _kidnap(self) -> None:
        """Lifted and put down: the true pose moves, no encoder counts, the gyro feels nothing."""
        k = self.faults.kidnap
        self._kidnap_due = False
        self.true_x += k.dx
        self.true_y += k.dy
        self.true_heading = wrap_deg(self.true_heading + k.dheading)

    def _move_to(self, t: float) -> None:
        dt = t - self._t
        if dt <= 0.0:
            return
        self._t = t
        if not (self.moving or self._tl or self._tr):
            return
        e = math.exp(-dt / MOTOR_TAU)
        dl = self._tl * dt + (self._vl - self._tl) * MOTOR_TAU * (1.0 - e)
        dr = self._tr * dt + (self._vr - self._tr) * MOTOR_TAU * (1.0 - e)
        self._vl = self._tl + (self._vl - self._tl) * e
        self._vr = self._tr + (self._vr - self._tr) * e
        if abs(self._vl) < _REST and abs(self._vr) < _REST and not (self._tl or self._tr):
            self._vl = self._vr = 0.0  # at rest (the PID holds the wheels)
        self._enc[0] += dl * COUNTS_PER_M * self._scale_l
        self._enc[1] += dr * COUNTS_PER_M * self._scale_r
        forward = 0.5 * (dl + dr) * (1.0 - self._slip)
        dyaw = math.degrees((dl - dr) / TRACK_WIDTH)
        if dl * dr < 0.0:  # turning in place: the wheels slip sideways
            dyaw *= self._turn_yaw
        # Driving straight the platform yaws a little, in proportion to the distance.
        dyaw += self._drift * abs(forward) / DEFAULT_FORWARD_SPEED
        h_mid = math.radians(self.true_heading + 0.5 * dyaw)
        x = self.true_x + forward * math.sin(h_mid)
        y = self.true_y + forward * math.cos(h_mid)
        heading = wrap_deg(self.true_heading + dyaw)
        if self.contact is not None and self.contact(self.true_x, self.true_y, self.true_heading, x, y, heading):
            return  # against an obstacle: the wheels spin, the rover stays
        self.true_x, self.true_y, self.true_heading = x, y, heading
        self.true_distance += abs(forward)
        self._true_yaw += dyaw
