"""Pre-mission checks: the rover standing, watched on the mission's own drivers for a moment, and
judged part by part (the link, telemetry, faults, gyro, encoders, IR rangers, camera, disk), each
with what to do when it fails.

Nothing is sent to the rover: the checks only read telemetry, health and frames, and let the
project's clock pass (the simulator steps, the wall clock waits). A check either passes, fails
(the mission must not start), warns (it may start, but should not on a real rover for long) or is
skipped (the part is not there, e.g. IR rangers in a simulated world without them).
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aroa_bt.app.mission import Mission
from aroa_bt.core.battery import UNKNOWN, BatteryFilter
from aroa_bt.core.frames import wrap_deg
from aroa_bt.core.params import Params

PASS, FAIL, WARN, SKIP = "pass", "FAIL", "warn", "skip"

#: The firmware's front_obstacle distance (firmware/PROTOCOL.md, flags): nearer blocks FORWARD.
FRONT_STOP = 0.20  # m
#: A Kinect v2 streams depth at 30 Hz.
KINECT2_RATE = 30.0  # Hz
IR_NAMES = ("front-right", "front-left", "down-right", "down-left")

#: What to do about each fault flag the rover reports (firmware/PROTOCOL.md, flags).
FAULT_FIXES = {
    "gyro_missing": "the L3GD20 gyro does not answer on I2C: check its wiring and power",
    "roboclaw_no_ack": "the RoboClaw does not answer: switch on the motor battery, check its serial wires",
    "watchdog_stop": "the rover stopped for lack of host frames: check the USB cable; it clears with the next command",
    "encoder1_invalid": "the right (M1) encoder read failed or jumped: check its cable on the RoboClaw",
    "encoder2_invalid": "the left (M2) encoder read failed or jumped: check its cable on the RoboClaw",
    "pose_invalid": "both encoders are invalid: is the RoboClaw powered and are the encoders plugged in?",
    "ir_fault": "an IR ranger reads outside its electrical range: check that all four are plugged in",
    "front_obstacle": "something is within 0.20 m in front of the rover: clear the way",
    "cliff": "a down IR ranger sees no floor: put the rover on the floor",
    "host_silent": "the rover hears no valid host frames: check the USB cable and the baud rate",
    "no_host": "the rover has had no HELLO since it booted: the handshake did not complete",
}
#: Flags that say what the rover does, not what is wrong with it.
BENIGN_FLAGS = frozenset({"calibrating"})


@dataclass(frozen=True)
class Check:
    name: str
    status: str
    detail: str
    fix: str = ""

    @property
    def failed(self) -> bool:
        return self.status == FAIL


@dataclass
class _Watch:
    """What the checks saw of the standing rover."""

    telemetry: list[Any] = field(default_factory=list)
    first_health: Any = None
    last_health: Any = None
    frames: list[tuple[int, float]] = field(default_factory=list)
    scan: Any = None
    camera_health_first: Any = None
    camera_health: Any = None
    duration: float = 0.0
    link_wait: float = 0.0


def failures(checks: list[Check]) -> list[Check]:
    return [c for c in checks if c.failed]


def run_checks(mission: Mission, rig, record: Path | None = None) -> list[Check]:
    """Watch the rover standing on ``rig`` (``aroa_bt.app.rig.build_rig``) and judge every part."""
    params = mission.params
    w = _watch(rig, params)
    checks = _link_checks(rig, w, params)
    checks.append(_telemetry_rate(rig, w, params))
    checks.append(_fault_flags(w))
    checks.append(_gyro(rig, w, params))
    checks.append(_encoders(rig, w))
    checks.append(_ir_rangers(rig, w, params))
    checks.append(_battery(w, params))
    checks += _camera_checks(mission, rig, w, params)
    checks.append(_disk(record, params))
    return checks


# --------------------------------------------------------------------------- watching


def _handshaken(rover) -> bool:
    tel = rover.telemetry()
    if tel is None:
        return False
    if hasattr(rover, "hello_ack"):  # the Arduino link: telemetry of this session, after HELLO_ACK
        return rover.hello_ack is not None and "no_host" not in tel.faults
    return True


def _watch(rig, params: Params) -> _Watch:
    clock, rover = rig.clock, rig.rover
    camera = _camera(rig)
    step = 0.01
    w = _Watch()
    t0 = clock.now()
    while not _handshaken(rover) and clock.now() - t0 < params.check_link_timeout:
        clock.sleep(step)
    # Opening the port resets an Arduino: its first reports come before its first encoder and
    # ranger reads, flagged as faults it does not have. The watch starts at its first pose (a
    # rover whose encoders never read still shows it, a moment later, in every report).
    settled = clock.now() + params.check_settle
    while clock.now() < settled and not getattr(rover.telemetry(), "pose_valid", False):
        clock.sleep(step)
    w.link_wait = clock.now() - t0
    w.first_health = rover.health()
    w.camera_health_first = rig.obstacles.health()
    start = clock.now()
    last_seq = None
    while True:
        tel = rover.telemetry()
        if tel is not None and tel.seq != last_seq:
            w.telemetry.append(tel)
            last_seq = tel.seq
        frame = camera.latest() if camera is not None else None
        if frame is not None and (not w.frames or w.frames[-1][0] != frame.seq):
            w.frames.append((frame.seq, frame.stamp))
        w.scan = rig.obstacles.latest_scan() or w.scan
        w.last_health = rover.health()
        if clock.now() - start >= params.check_duration:
            break
        clock.sleep(step)
    w.duration = clock.now() - start
    w.camera_health = rig.obstacles.health()
    return w


def _counters_delta(w: _Watch, name: str) -> float | None:
    a, b = w.first_health.counters.get(name), w.last_health.counters.get(name)
    return None if a is None or b is None else b - a


# --------------------------------------------------------------------------- the link


def _link_checks(rig, w: _Watch, params: Params) -> list[Check]:
    rover = rig.rover
    if rig.sim is not None:
        return [Check("rover link", PASS, "the simulated rover")]
    if not hasattr(rover, "hello_ack"):
        h = w.last_health
        return [Check("rover link", PASS if h.ok else FAIL, h.reason or "ok", "" if h.ok else "see the reason")]
    from aroa_bt.drivers import protocol as p
    from aroa_bt.drivers.arduino import DEFAULT_BAUD

    port = f"{rover.port} at {rover.baud} baud"
    out = []
    if rover.connected:
        out.append(Check("serial port", PASS, f"{port} open"))
    else:
        out.append(Check("serial port", FAIL, f"{port}: {w.last_health.reason}",
                         "plug in the rover's USB cable; check rover.port in the mission (ls /dev/ttyUSB* /dev/ttyACM*)"))
        return out
    ack = rover.hello_ack
    old = w.last_health.counters.get("version1_frames", 0) > 0
    if ack is None:
        why = w.last_health.reason or "HELLO not answered"
        fix = ("flash the firmware of this release (firmware/README.md)" if old else
               f"check the baud rate (the firmware's is {DEFAULT_BAUD}) and that the Arduino "
               "runs the AROA firmware (firmware/README.md)")
        out.append(Check("handshake", FAIL, f"no HELLO_ACK within {params.check_link_timeout:g} s: {why}", fix))
        out.append(Check("firmware version", FAIL if old else SKIP,
                         "frames of protocol version 1 (old firmware)" if old else "no handshake",
                         "flash the firmware of this release (firmware/README.md)" if old else ""))
        return out
    out.append(Check("handshake", PASS, f"boot {ack.boot_id}, telemetry every {ack.telemetry_period_ms} ms, "
                                        f"watchdog {ack.watchdog_ms} ms"))
    if ack.version == p.VERSION:
        out.append(Check("firmware version", PASS, f"protocol version {ack.version}"))
    else:
        out.append(Check("firmware version", FAIL, f"the rover speaks protocol version {ack.version}, "
                                                   f"this executive version {p.VERSION}",
                         "flash the firmware of this release (firmware/README.md), or update the executive"))
    return out


def _telemetry_rate(rig, w: _Watch, params: Params) -> Check:
    need = params.check_telemetry_rate
    fix = "check the USB cable and the baud rate; a rover loop that overruns shows in its uptime"
    frames, uptime = _counters_delta(w, "telemetry_frames"), _counters_delta(w, "rover_uptime_ms")
    if frames is not None and uptime is not None and uptime > 0:
        # The rover's own uptime: its rate, not the host's reception jitter.
        rate, on = frames / (uptime / 1000.0), "the rover's clock"
    elif len(w.telemetry) >= 2:
        a, b = w.telemetry[0], w.telemetry[-1]
        rate = (len(w.telemetry) - 1) / (b.stamp - a.stamp) if b.stamp > a.stamp else 0.0
        on = "the executive's clock"
    else:
        return Check("telemetry rate", FAIL, f"{len(w.telemetry)} report(s) in {w.duration:.1f} s", fix)
    drops = _counters_delta(w, "drops") or 0.0
    detail = f"{rate:.1f} Hz on {on}" + (f", {drops:g} frame(s) lost" if drops else "")
    ok = rate >= need * (1 - 1e-6)
    return Check("telemetry rate", PASS if ok else FAIL, detail if ok else f"{detail} (need >= {need:g} Hz)",
                 "" if ok else fix)


def _fault_flags(w: _Watch) -> Check:
    seen: set[str] = set()
    for t in w.telemetry:
        seen |= set(t.faults)
    bad = sorted(seen - BENIGN_FLAGS)
    if not w.telemetry:
        return Check("fault flags", SKIP, "no telemetry: see the link checks")
    if not bad:
        return Check("fault flags", PASS, "none")
    return Check("fault flags", FAIL, ", ".join(bad), "; ".join(FAULT_FIXES.get(f, f"clear {f}") for f in bad))


def _gyro(rig, w: _Watch, params: Params) -> Check:
    name = "gyro bias"
    if not w.telemetry:
        return Check(name, SKIP, "no telemetry: see the link checks")
    if any("gyro_missing" in t.faults for t in w.telemetry):
        return Check(name, FAIL, "gyro missing", FAULT_FIXES["gyro_missing"])
    if all("calibrating" in t.faults for t in w.telemetry):
        return Check(name, FAIL, f"still learning the bias after {w.duration:.1f} s at rest",
                     "keep the rover still; a bias that never settles is a faulty gyro")
    drift = abs(wrap_deg(w.telemetry[-1].pose.heading - w.telemetry[0].pose.heading))
    parts, problems = [], []
    a, b = w.first_health.counters.get("gyro_bias_dps"), w.last_health.counters.get("gyro_bias_dps")
    if a is not None and b is not None:
        parts.append(f"bias {b:+.3f} deg/s, changed {b - a:+.3f}")
        if abs(b - a) > params.check_gyro_bias_change:
            problems.append(f"the bias changed by {abs(b - a):.3f} deg/s (limit {params.check_gyro_bias_change:g})")
        if abs(b) > params.check_gyro_bias_max:
            problems.append(f"the bias is {abs(b):.2f} deg/s (limit {params.check_gyro_bias_max:g})")
    else:
        parts.append("bias not reported")
    parts.append(f"heading moved {drift:.2f} deg in {w.duration:.1f} s")
    if drift > params.check_heading_drift:
        problems.append(f"the heading moved {drift:.2f} deg at rest (limit {params.check_heading_drift:g})")
    if problems:
        return Check(name, FAIL, "; ".join(problems),
                     "keep the rover still during the checks (nothing touching it, motors off); if it persists "
                     "the gyro is faulty or loose on its mount")
    return Check(name, PASS, ", ".join(parts))


def _encoders(rig, w: _Watch) -> Check:
    name = "encoders"
    if not w.telemetry:
        return Check(name, SKIP, "no telemetry: see the link checks")
    flags = {"encoder1_invalid": "right (M1)", "encoder2_invalid": "left (M2)"}
    bad = sorted({flags[f] for t in w.telemetry for f in t.faults if f in flags})
    invalid = sum(1 for t in w.telemetry if not t.pose_valid)
    glitches = sum(_counters_delta(w, c) or 0.0 for c in ("glitches", "one_encoder_reads", "pose_invalid"))
    if invalid == len(w.telemetry):
        return Check(name, FAIL, "no encoder read: the pose is invalid in every report", FAULT_FIXES["pose_invalid"])
    if bad or invalid or glitches:
        what = ", ".join(bad) if bad else "an encoder"
        return Check(name, FAIL, f"{what} invalid or glitching: {invalid} of {len(w.telemetry)} reports without "
                                 f"a pose, {glitches:g} glitch(es) counted",
                     "check the encoder cables on the RoboClaw; a glitching encoder gives a jumping pose")
    return Check(name, PASS, f"both read in all {len(w.telemetry)} reports")


def _ir_rangers(rig, w: _Watch, params: Params) -> Check:
    name = "IR rangers"
    if rig.sim is not None and getattr(rig.sim.rover, "ir", None) is None:
        return Check(name, SKIP, "the simulated world has no IR rangers (world sensors.ir)")
    if not w.telemetry:
        return Check(name, SKIP, "no telemetry: see the link checks")
    reports = [t.ir_ranges for t in w.telemetry if len(t.ir_ranges) == 4]
    if not reports:
        return Check(name, FAIL, "the rover reports no IR ranges", "update the firmware (protocol version 2 reports them)")
    if any("ir_fault" in t.faults for t in w.telemetry):
        return Check(name, FAIL, "ir_fault: a ranger reads outside its electrical range", FAULT_FIXES["ir_fault"])
    last = reports[-1]
    problems, fixes = [], []
    for i in (2, 3):
        r, floor, tol = last[i], params.check_ir_floor, params.check_ir_floor_tolerance
        if not math.isfinite(r) or abs(r - floor) > tol:
            problems.append(f"{IR_NAMES[i]} reads {_m(r)}, expected the floor at {floor:.2f} +- {tol:.2f} m")
            fixes.append("put the rover on a flat floor; check the down ranger's cable and that it points down")
    for i in (0, 1):
        r = last[i]
        if math.isfinite(r) and r <= FRONT_STOP:
            problems.append(f"{IR_NAMES[i]} sees something at {r:.2f} m")
            fixes.append("clear the way in front of the rover (the firmware refuses FORWARD within 0.20 m)")
        elif math.isfinite(r) and not params.ir_min_range <= r <= params.ir_max_range:
            problems.append(f"{IR_NAMES[i]} reads {r:.2f} m, outside {params.ir_min_range:g}-{params.ir_max_range:g} m")
            fixes.append("check the front ranger's cable")
    text = ", ".join(f"{n} {_m(r)}" for n, r in zip(IR_NAMES, last))
    if problems:
        return Check(name, FAIL, "; ".join(problems), "; ".join(dict.fromkeys(fixes)))
    return Check(name, PASS, text)


def _battery(w: _Watch, params: Params) -> Check:
    """The main battery, filtered over the watch as in flight: known, above ``battery_low`` (a
    mission started below it would turn for home at once), and a margin above it."""
    name = "battery"
    if not w.telemetry:
        return Check(name, SKIP, "no telemetry: see the link checks")
    judge = BatteryFilter(params.battery_low, params.battery_critical, params.battery_filter, 0.0)
    for t in w.telemetry:
        judge.update(t.battery_voltage, t.stamp)
    b = judge.state
    if b.level == UNKNOWN:
        return Check(name, FAIL, "the rover reports no battery voltage",
                     "switch on the motor battery (the RoboClaw measures it); flash the firmware of this release "
                     "(protocol version 3 reads it)")
    low = params.battery_low
    detail = f"{b.volts:.2f} V (low {low:g} V, critical {params.battery_critical:g} V)"
    if b.volts < low:
        return Check(name, FAIL, detail, "charge the battery (or swap it for a charged one)")
    if b.volts < low + params.check_battery_margin:
        return Check(name, WARN, f"{detail}: less than {params.check_battery_margin:g} V above low",
                     "charge the battery before a long mission")
    return Check(name, PASS, detail)


def _m(r: float) -> str:
    return f"{r:.2f} m" if math.isfinite(r) else "nothing"


# --------------------------------------------------------------------------- the camera


def _camera(rig):
    """The depth camera behind the obstacle sensor, None when it has none."""
    camera = getattr(rig.obstacles, "camera", None)
    return camera if hasattr(camera, "latest") else None


def _nominal_rate(camera) -> float:
    if hasattr(camera, "period"):  # the replay camera plays at its configured rate
        return 1.0 / camera.period
    if type(camera).__name__ == "SimCamera":
        from aroa_bt.drivers.sim.camera import FRAME_PERIOD

        return 1.0 / FRAME_PERIOD
    return KINECT2_RATE


def _camera_checks(mission: Mission, rig, w: _Watch, params: Params) -> list[Check]:
    camera = _camera(rig)
    out = []
    nominal = _nominal_rate(camera)
    need = nominal * params.check_camera_rate_fraction
    health = w.camera_health
    dropped = health.dropped - w.camera_health_first.dropped
    fix = "check the Kinect's USB 3 cable and power (it needs its own supply); a busy board drops frames"
    if len(w.frames) < 2:
        out.append(Check("camera frames", FAIL, f"{len(w.frames)} frame(s) in {w.duration:.1f} s"
                                                f"{': ' + health.reason if health.reason else ''}", fix))
    else:
        (s0, t0), (s1, t1) = w.frames[0], w.frames[-1]
        # By the camera's own frame numbers less the frames it dropped: a slow check loop must not
        # make a camera look slow.
        got = max(0, s1 - s0 - dropped) / (t1 - t0) if t1 > t0 else 0.0
        detail = f"{got:.1f} Hz of {nominal:.0f} Hz, {dropped} dropped"
        ok = got >= need and health.ok
        if not health.ok:
            detail += f"; {health.reason}"
        out.append(Check("camera frames", PASS if ok else FAIL, detail, "" if ok else fix))
    scan = w.scan
    if scan is None:
        out.append(Check("camera view", FAIL, "no scan", "see the camera frames above"))
    else:
        frac = scan.valid_fraction
        ok = not scan.blind and frac >= params.min_valid_fraction
        out.append(Check("camera view", PASS if ok else FAIL,
                         f"{frac:.0%} valid in the envelope (need {params.min_valid_fraction:.0%})",
                         "" if ok else "the camera sees too little of the floor ahead: check that it looks ahead and "
                                       "down (camera_pitch), the lens is clean, and no sunlight blinds it"))
    out += _calibration(mission, rig)
    return out


def _calibration(mission: Mission, rig) -> list[Check]:
    if rig.sim is not None:
        return [Check("camera calibration", PASS, "the simulated camera's exact model"),
                Check("depth correction", SKIP, "the simulated camera needs none")]
    cfg, det = mission.camera, getattr(rig.obstacles, "detector", None)
    if det is None:
        return [Check("camera calibration", SKIP, "no detection on this obstacle sensor")]
    out = []
    if "calibration" in cfg:
        m = det.camera
        out.append(Check("camera calibration", PASS, f"{cfg['calibration']}: fx {m.fx:.1f}, fy {m.fy:.1f}"))
    else:
        own = "the device's own intrinsics" if cfg["driver"] == "kinect2" else "the Kinect v2 defaults"
        out.append(Check("camera calibration", WARN, f"no camera.calibration: {own}",
                         "aroa calibrate intrinsics, then set camera.calibration in the mission"))
    if "depth_correction" in cfg and det.correction is not None:
        out.append(Check("depth correction", PASS, f"{cfg['depth_correction']} loaded"))
    else:
        out.append(Check("depth correction", WARN, "no camera.depth_correction: depths as the camera gives them",
                         "aroa calibrate depth, then set camera.depth_correction in the mission"))
    return out


# --------------------------------------------------------------------------- the disk


def _disk(record: Path | None, params: Params) -> Check:
    if record is None:
        return Check("disk space", SKIP, "not recording (--record)")
    folder = record.parent if str(record.parent) else Path(".")
    free = shutil.disk_usage(folder).free / 1e6
    ok = free >= params.check_free_disk
    return Check("disk space", PASS if ok else FAIL, f"{free:,.0f} MB free in {folder} (need {params.check_free_disk:g} MB)",
                 "" if ok else f"free some space in {folder} or record elsewhere")


# --------------------------------------------------------------------------- showing


def table(checks: list[Check]):
    """The checks as a rich table: check, result, what was seen, the fix."""
    from rich.table import Table
    from rich.text import Text

    t = Table(title="pre-mission checks", show_lines=False)
    for col in ("check", "result", "seen", "fix"):
        t.add_column(col, overflow="fold")
    style = {PASS: "green", FAIL: "bold red", WARN: "yellow", SKIP: "dim"}
    for c in checks:
        t.add_row(c.name, Text(c.status, style=style[c.status]), Text(c.detail), Text(c.fix))
    return t


def passes_before_run(mission: Mission, rig, record: Path | None = None) -> bool:
    """The checks before ``aroa run`` sends its first command: True when none failed; else the table
    and the failed checks named on stderr."""
    import sys

    from rich.console import Console

    checks = run_checks(mission, rig, record)
    failed = failures(checks)
    if failed:
        Console(stderr=True).print(table(checks))
        names = "; ".join(f"{c.name} ({c.detail})" for c in failed)
        print(f"aroa: not started, pre-mission check failed: {names}. `aroa check {mission.file}` shows the "
              f"checks; --skip-checks starts without them", file=sys.stderr)
    return not failed
