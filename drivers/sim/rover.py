"""The simulated rover: the Arduino firmware of SPEC 5 on a skid-steer platform with real flaws.

What the firmware does (and this model does)
    * STOP / STOPPED_BY_USER: both sides to zero. Always taken, also during a turn (a turn is
      then abandoned where it is: the heading estimate keeps what the gyro measured so far).
    * FORWARD: both sides at ``FORWARD_COUNTS`` = 2770 counts/s = 0.1 m/s. Taken again while
      already going forward (nothing changes).
    * TURN_RIGHT / TURN_LEFT with an absolute target heading (deg): the relative angle
      ``wrap(target - heading estimate)`` is turned in place. First the wheels stop and the
      gyro takes ``GYRO_CAL_SAMPLES`` = 100 still samples 10 ms apart (1 s; the state is already
      the turn) for its bias and variance (the firmware defines GYRO_READING_INTERVAL_CAL_MS =
      10 ms; the thesis's listing of ``calibrate_gyro`` waits the 40 ms loop interval instead,
      which would make it 4 s); then every 40 ms it reads the gyro, runs the one-state
      Kalman filter (process noise 0.05, measurement noise = that variance, scale 1.01) and
      integrates the rate. As in the firmware, the sign of the error picks the direction (the
      shortest way, whichever turn command was sent), the sides run at +-2500 counts/s (about
      ``TURN_RATE`` = 35.7 deg/s with the effective track width ``TRACK_WIDTH`` = 0.29 m) and
      the turn ends with STOP once |error| <= 1.1 deg. The wheels coast after that (motor time
      constant ``MOTOR_TAU``), which the gyro no longer sees: the true heading ends a little
      past the estimate.
    * During a turn every command except STOP and STOPPED_BY_USER is ignored (not taken:
      ``command_seq`` does not move), as the firmware's command callback does. Unlike the
      thesis's firmware a turn command is carried out once (it does not re-trigger after its
      STOP until another command arrives).
    * Localization: the heading estimate changes only during turns (gyro); the encoders (27700
      counts/m, each side with a small scale error and the wheels slipping a little) are read
      with each telemetry (20 Hz) outside turns and the estimate integrates
      ``x += d sin(h), y += d cos(h)`` with the estimated heading. The true pose uses the true
      heading and the true ground distance; driving straight, a skid-steer rover also yaws a
      little (``DRIFT_SIGMA``), which the estimate never sees.
    * Glitch filter: an encoder whose count jumped by more than 15000 in one read is invalid;
      the other is used alone; with both invalid no pose is computed (``pose_valid`` False).
    * Telemetry at 20 Hz: pose (heading in degrees), state, the clock time, a sequence number,
      the seq of the last command taken and whether the pose is valid. ``faults`` stays empty: the
      firmware has nothing else to report (a rejected encoder is its own business; the counts
      are in ``health().counters``).

Faults (``faults.py``) act here on the encoders, the reported pose, the telemetry and the link.
All randomness comes from the generators handed in (seeded by the simulation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aroa_bt.drivers.rover import Command, LinkHealth, Pose, Telemetry
from aroa_bt.frames import wrap_deg

from .faults import Faults

COUNTS_PER_M = 27700.0
FORWARD_COUNTS = 2770.0  # counts/s per side: 0.1 m/s
TURN_COUNTS = 2500.0  # counts/s per side, opposite directions
#: Effective track width of the skid-steer platform for turning in place, m.
TRACK_WIDTH = 0.29
#: Yaw rate of a turn in place, deg/s (before the per-turn skid variation).
TURN_RATE = math.degrees(2 * TURN_COUNTS / COUNTS_PER_M / TRACK_WIDTH)
MOTOR_TAU = 0.05  # s, first-order response of each side's speed (RoboClaw PID + inertia)
GLITCH_THRESHOLD = 15000  # counts in one read: the firmware's glitch filter
GLITCH_JUMP = 2 ** 16 // 2  # counts: the corruption the thesis's filter was written for
HEADING_THRESHOLD = 1.1  # deg: a turn ends within this error
GYRO_CAL_SAMPLES = 100
GYRO_CAL_INTERVAL = 0.010  # s
GYRO_FIRST_DELAY = 0.020  # s: the firmware's delay after the first reading
GYRO_INTERVAL = 0.040  # s
KALMAN_PROCESS_NOISE = 0.05
GYRO_SCALE = 1.01  # the firmware's correction of the gyro's scale
TELEMETRY_PERIOD = 0.05  # s (20 Hz)
PHYSICS_PERIOD = 0.010  # s

# The platform's flaws, drawn once per run (or per leg / turn where said).
ENCODER_SCALE_SIGMA = 0.004  # relative scale error of each side's encoder
SLIP_MEAN, SLIP_SIGMA = 0.012, 0.003  # fraction of the wheel travel lost to slip going forward
TURN_SKID_SIGMA = 0.03  # relative variation of the yaw rate of each turn
DRIFT_SIGMA = 0.15  # deg/s: true yaw rate while driving straight, drawn per forward leg
DRIFT_WALK = 0.05  # deg/s per sqrt(s): its random walk
GYRO_BIAS_SIGMA = 0.5  # deg/s, per run
GYRO_BIAS_WALK = 0.01  # deg/s per sqrt(s)
GYRO_NOISE = 0.15  # deg/s per sample
GYRO_GAIN_SIGMA = 0.003  # relative, per run: what GYRO_SCALE does not correct

_EPS = 1e-9
_REST = 1e-4  # m/s: a side slower than this with a zero target has stopped


@dataclass
class _Turn:
    """The firmware's ``turn_robot`` in progress."""

    target: float  # relative angle to turn, deg, clockwise
    heading_turn: float  # heading estimate when the turn began
    next_event: float  # sim time of the next step
    calibrating: bool = True
    first: bool = True
    bias: float = 0.0
    var: float = 0.0
    reading: float = 0.0  # the initial reading, used by the first step
    p: float = 1.0
    rate: float = 0.0  # filtered rate, deg/s
    acc: float = 0.0  # integrated heading change, deg
    direction: int = 0  # +1 right (clockwise), -1 left, 0 stopped
    skid: float = 1.0


class SimRover:
    """Implements ``RoverDriver`` on simulated time; the simulation calls :meth:`advance`."""

    def __init__(self, start: Pose, t0: float, rng: np.random.Generator, fault_rng: np.random.Generator,
                 faults: Faults | None = None) -> None:
        self._rng = rng
        self._fault_rng = fault_rng
        self.faults = faults or Faults()
        self._t = float(t0)
        self._t0 = float(t0)
        # Truth.
        self.true_x, self.true_y, self.true_heading = float(start.x), float(start.y), float(start.heading)
        self.true_distance = 0.0
        self._vl = self._vr = 0.0  # wheel surface speeds, m/s
        self._tl = self._tr = 0.0  # their targets
        self._true_rate = 0.0  # deg/s, clockwise
        self._drift = 0.0
        # Per-run flaws.
        self._scale_l = 1.0 + rng.normal(0.0, ENCODER_SCALE_SIGMA)
        self._scale_r = 1.0 + rng.normal(0.0, ENCODER_SCALE_SIGMA)
        self._slip = float(np.clip(rng.normal(SLIP_MEAN, SLIP_SIGMA), 0.0, 0.1))
        self._gyro_bias = rng.normal(0.0, GYRO_BIAS_SIGMA)
        self._gyro_gain = (1.0 + rng.normal(0.0, GYRO_GAIN_SIGMA)) / GYRO_SCALE
        # Encoders (counts) and the firmware's view of them.
        self._enc = [0.0, 0.0]
        # The firmware's state and estimate.
        self.state = Command.STOP
        self._turn: _Turn | None = None
        self.est_x, self.est_y, self.est_heading = self.true_x, self.true_y, self.true_heading
        self._pose_valid = True
        self._frozen: Pose | None = None
        self.turns_done = 0
        self._reset_encoders()
        # Link.
        self._seq = 0
        self._taken_seq = 0
        self._tel_seq = 0
        self._telemetry: Telemetry | None = None
        self._closed = False
        self.commands: list[tuple[float, Command, float]] = []
        self.counters = {"commands": 0, "ignored": 0, "lost": 0, "telemetry": 0, "telemetry_lost": 0,
                         "glitches": 0, "one_encoder_reads": 0, "pose_invalid": 0}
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
        if self._closed and command not in (Command.STOP, Command.STOPPED_BY_USER):
            self.counters["ignored"] += 1
            return self._seq
        if self._turn is not None and command not in (Command.STOP, Command.STOPPED_BY_USER):
            self.counters["ignored"] += 1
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
            t_turn = self._turn.next_event if self._turn is not None else math.inf
            te = min(t_phys, t_tel, t_turn)
            if te > t + _EPS:
                break
            self._move_to(te)
            if t_phys <= te + _EPS:
                self._k_phys += 1
                self._physics_tick()
            if self._turn is not None and self._turn.next_event <= te + _EPS:
                self._turn_step(te)
            if t_tel <= te + _EPS:
                self._k_tel += 1
                self._telemetry_tick(min(te, t), te)
        self._move_to(t)

    # ------------------------------------------------------------------ firmware
    def _take(self, command: Command, parameter: float) -> None:
        if command in (Command.STOP, Command.STOPPED_BY_USER):
            if self._turn is not None:
                self._end_turn()
            self._set_sides(0.0, 0.0)
            self.state = command
        elif command == Command.FORWARD:
            if self.state != Command.FORWARD:
                v = FORWARD_COUNTS / COUNTS_PER_M
                self._set_sides(v, v)
                self._drift = self._rng.normal(0.0, DRIFT_SIGMA)
                self.state = Command.FORWARD
        else:  # a turn
            self._read_encoders()  # what was driven so far counts before the encoders are reset
            self._reset_encoders()
            self._set_sides(0.0, 0.0)
            self.state = command
            self._turn = _Turn(target=wrap_deg(parameter - self.est_heading), heading_turn=self.est_heading,
                               next_event=self._t + GYRO_CAL_SAMPLES * GYRO_CAL_INTERVAL,
                               skid=1.0 + self._rng.normal(0.0, TURN_SKID_SIGMA))

    def _set_sides(self, left: float, right: float) -> None:
        self._tl, self._tr = left, right

    def _gyro(self) -> float:
        """One reading of the gyro's z rate, deg/s clockwise, bias included."""
        return self._gyro_gain * self._true_rate + self._gyro_bias + self._rng.normal(0.0, GYRO_NOISE)

    def _turn_step(self, t: float) -> None:
        tr = self._turn
        assert tr is not None
        if tr.calibrating:
            # 100 still samples (the wheels were stopped when the turn began): mean and variance.
            samples = (self._gyro_gain * self._true_rate + self._gyro_bias
                       + self._rng.normal(0.0, GYRO_NOISE, GYRO_CAL_SAMPLES))
            tr.bias = float(samples.mean())
            tr.var = float(samples.var(ddof=1))
            tr.reading = self._gyro()
            tr.calibrating = False
            tr.next_event = t + GYRO_FIRST_DELAY
            return
        if tr.first:
            dt, reading = GYRO_FIRST_DELAY, tr.reading
            tr.p = 1.0
            p_pri = tr.p + KALMAN_PROCESS_NOISE
            pri = reading - tr.bias
            tr.first = False
        else:
            dt, reading = GYRO_INTERVAL, self._gyro()
            pri = tr.rate
            p_pri = tr.p + KALMAN_PROCESS_NOISE
        k = p_pri / (p_pri + tr.var)
        tr.rate = pri + k * (GYRO_SCALE * (reading - tr.bias) - pri)
        tr.p = (1.0 - k) * p_pri
        tr.acc += tr.rate * dt
        self.est_heading = wrap_deg(tr.heading_turn + tr.acc)
        error = tr.acc - tr.target
        if error > HEADING_THRESHOLD:
            self._turn_sides(-1, tr)
        elif error < -HEADING_THRESHOLD:
            self._turn_sides(+1, tr)
        else:
            self._set_sides(0.0, 0.0)
            self.state = Command.STOP
            self._end_turn()
            return
        tr.next_event = t + GYRO_INTERVAL

    def _turn_sides(self, direction: int, tr: _Turn) -> None:
        if tr.direction != direction:
            v = TURN_COUNTS / COUNTS_PER_M * tr.skid
            self._set_sides(direction * v, -direction * v)
            tr.direction = direction

    def _end_turn(self) -> None:
        tr = self._turn
        assert tr is not None
        if not tr.calibrating and not tr.first:
            self.est_heading = wrap_deg(tr.heading_turn + tr.acc)
        self._turn = None
        self._reset_encoders()
        self.turns_done += 1
        if self.faults.pose_freeze_after_turn == self.turns_done and self._frozen is None:
            self._frozen = self.estimated_pose

    def _reset_encoders(self) -> None:
        """The firmware resets the encoders after an action; the pose so far becomes the base."""
        self._enc_prev = [0.0, 0.0]
        self._enc_base = list(self._enc)
        self._base_x, self._base_y = self.est_x, self.est_y

    def _read_encoders(self) -> None:
        """One read of both encoders through the glitch filter.

        As the firmware: the distance is the counts since the last reset (both averaged, or the
        one valid encoder alone) along the heading estimate, added to the pose at that reset.
        """
        reads = [self._enc[i] - self._enc_base[i] for i in (0, 1)]
        glitch = self.faults.encoder_glitch
        if glitch is not None and glitch.active(self._run_time):
            hits = self._fault_rng.random(2) < glitch.rate
            for i in (0, 1):
                if hits[i]:
                    reads[i] += GLITCH_JUMP
                    self.counters["glitches"] += 1
        valid = [abs(reads[i] - self._enc_prev[i]) <= GLITCH_THRESHOLD for i in (0, 1)]
        if any(valid) and not all(valid):
            self.counters["one_encoder_reads"] += 1
        if not any(valid):
            self._pose_valid = False
            self.counters["pose_invalid"] += 1
            return
        used = [reads[i] for i in (0, 1) if valid[i]]
        for i in (0, 1):
            if valid[i]:
                self._enc_prev[i] = reads[i]
        d = sum(used) / len(used) / COUNTS_PER_M
        h = math.radians(self.est_heading)
        self.est_x = self._base_x + d * math.sin(h)
        self.est_y = self._base_y + d * math.cos(h)
        self._pose_valid = True

    def _telemetry_tick(self, stamp: float, nominal: float | None = None) -> None:
        """A report at ``stamp``; fault windows are judged at the report's ``nominal`` time (its
        slot on the 20 Hz grid), which rounding of the clock does not move."""
        when = (stamp if nominal is None else nominal) - self._t0
        if self._turn is None:
            self._read_encoders()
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
        self._telemetry = Telemetry(pose=pose, state=self.state, stamp=stamp, seq=self._tel_seq,
                                    command_seq=self._taken_seq, pose_valid=self._pose_valid,
                                    faults=frozenset())

    # ------------------------------------------------------------------ physics
    def _physics_tick(self) -> None:
        if self.state == Command.FORWARD:
            self._drift += self._rng.normal(0.0, DRIFT_WALK * math.sqrt(PHYSICS_PERIOD))
        self._gyro_bias += self._rng.normal(0.0, GYRO_BIAS_WALK * math.sqrt(PHYSICS_PERIOD))

    def _move_to(self, t: float) -> None:
        dt = t - self._t
        if dt <= 0.0:
            return
        self._t = t
        if not (self.moving or self._tl or self._tr):
            self._true_rate = 0.0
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
        # Driving straight the platform yaws a little, in proportion to the distance.
        drift = self._drift * forward / (FORWARD_COUNTS / COUNTS_PER_M) if forward > 0 else 0.0
        dyaw = math.degrees((dl - dr) / TRACK_WIDTH) + drift
        h_mid = math.radians(self.true_heading + 0.5 * dyaw)
        self.true_x += forward * math.sin(h_mid)
        self.true_y += forward * math.cos(h_mid)
        self.true_heading = wrap_deg(self.true_heading + dyaw)
        self.true_distance += abs(forward)
        self._true_rate = dyaw / dt
