"""Safety: unknown is not free. A stale or implausible pose, a link fault, a blind or silent
camera: the rover is stopped and held until it is known again.

``JudgeSafety`` is a sense node: at the top of the tick it judges the snapshot and writes why
the rover must stop (``unsafe_reason``) or why the mission must end (``abort_reason``). The
condition ``IsSafe`` only reads that verdict.
"""

from __future__ import annotations

import math

from aroa_bt.behaviours.base import COMMAND_PORT, AroaBehaviour, Status, port, tunable
from aroa_bt.drivers.link import SentCommand
from aroa_bt.drivers.rover import Command, LinkHealth, Telemetry

from aroa_bt.core.frames import wrap_deg
from aroa_bt.core.localisation import LOST, Localisation
from aroa_bt.core.record import SAFETY_CLEAR, SAFETY_STOP
from aroa_bt.perception.depth_camera import CameraHealth
from aroa_bt.perception.scan import ObstacleScan

#: Flags that are not a reason to hold the rover: the firmware has already stopped FORWARD for
#: them (an obstacle or a drop ahead of the IR rangers), so backing up or turning away is how the
#: tree gets out; or it is measuring the gyro before a turn.
NOT_HELD = frozenset({"front_obstacle", "cliff", "calibrating"})


class JudgeSafety(AroaBehaviour):
    """Writes ``unsafe_reason`` (empty while the pose, the link and the camera can be trusted).

    A pose that jumps or stops changing while the rover drives forward (the thesis's worst
    failure) means localization cannot be trusted again in this mission: ``abort_reason`` is
    written and the mission ends as a safe failure. The other reasons are transient: the rover
    is held stopped until they clear. A blind camera clears only after ``blind_clear_time`` of
    sight (hysteresis), so a flickering view does not start and stop the rover. Held for
    ``hold_timeout`` ends the mission safely: the time held adds up over holds with clears shorter
    than ``hold_clear_time`` between them (a camera that finds a valid pixel now and then is still
    not seeing), while brief holds with the rover going on between them never reach it.
    Always SUCCESS.
    """

    INPUT_PORTS = {
        "telemetry": port(Telemetry, "latest telemetry", required=False),
        "scan": port(ObstacleScan, "latest obstacle scan", required=False),
        "link": port(LinkHealth, "the rover link's health", required=False),
        "camera": port(CameraHealth, "the depth camera's health", required=False),
        "sent": port(SentCommand, "the last command sent", required=False),
        "blind_clear_time": tunable("seeing again for this long ends a blind hold, s"),
        "hold_timeout": tunable("held stopped this long without the reason clearing ends the mission, s (0: never)"),
        "hold_clear_time": tunable("the time held adds up over holds with clears shorter than this between, s"),
        "blind_stops": port(bool, "a blind camera holds the rover (else the tree keeps it from driving on)",
                            required=False),
        "loc_state": port(Localisation, "how well the rover knows where it is (lost holds it)", required=False),
    }
    OUTPUT_PORTS = {
        "abort_reason": port(str, "why the mission must end (localization lost)", required=False),
        "unsafe_reason": port(str, "why the rover is held stopped, empty when safe"),
        "blind": port(str, "why the camera cannot be trusted to see what is ahead now (blind, or a moment "
                           "ago: blind_clear_time), empty when it can", required=False),
    }

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        self._last_pose = None
        self._last_pose_seq = -1
        self._pose_changed_at = -math.inf
        self._forward_since: float | None = None
        self._was_safe = True
        self._seeing_since: float | None = None
        self._blind_hold = False
        self._held_since: float | None = None  # the start of the hold under way
        self._held_before = 0.0  # s held in earlier holds, since the last long enough clear
        self._safe_since: float | None = None

    def update(self) -> Status:
        self._set_output("blind", "camera not judged")  # until _check gets as far as the view
        reason, fatal = self._check()
        now = self.ctx.clock.now()
        if not reason:
            if self._held_since is not None:
                self._held_before += now - self._held_since
                self._held_since, self._safe_since = None, now
            if self._safe_since is not None and now - self._safe_since >= self.tunable("hold_clear_time"):
                self._held_before, self._safe_since = 0.0, None
        elif self._held_since is None:
            self._held_since = now
        limit = self.tunable("hold_timeout")
        held = self._held_before + (now - self._held_since if self._held_since is not None else 0.0)
        if reason and not fatal and limit > 0 and held >= limit:
            reason, fatal = f"held stopped for {held:.0f} s: {reason}", True
        self._set_output("unsafe_reason", reason)
        if fatal:
            self._set_output("abort_reason", reason)
        if reason and self._was_safe:
            self.ctx.record.event(SAFETY_STOP, f"stop: {reason}")
        elif not reason and not self._was_safe:
            self.ctx.record.event(SAFETY_CLEAR, "safe again: resuming")
        self._was_safe = not reason
        self.feedback_message = reason or "pose, link and camera healthy"
        return Status.SUCCESS

    def _check(self) -> tuple[str, bool]:
        p, now = self.ctx.params, self.ctx.clock.now()
        health: LinkHealth | None = self.read("link")
        if health is None or not health.ok:
            return f"rover link: {health.reason if health else 'unknown'}", False
        tel: Telemetry | None = self.read("telemetry")
        if tel is None:
            return "no telemetry yet", False
        age = now - tel.stamp
        if age > p.pose_timeout:
            return f"pose stale: no telemetry for {age:.2f} s", False
        if not tel.pose_valid:
            return "rover reports no valid pose (encoders)", False
        held = tel.faults - NOT_HELD
        if held:
            return "rover faults: " + ", ".join(sorted(held)), False
        fatal = self._check_pose(tel, now)
        if fatal:
            return fatal, True
        loc: Localisation | None = self.read("loc_state")
        if loc is not None and loc.state == LOST:
            return f"localisation lost: {loc.reason or 'the map and the odometry disagree'}", False
        cam: CameraHealth | None = self.read("camera")
        if cam is None or not cam.ok:
            return f"camera: {cam.reason if cam else 'unknown'}", False
        scan: ObstacleScan | None = self.read("scan")
        if scan is None:
            return "no camera frame yet", False
        cam_age = now - scan.stamp
        if cam_age > p.camera_timeout:
            return f"camera silent for {cam_age:.2f} s", False
        blind = self._blind(scan, now)
        self._set_output("blind", blind)
        if not self.get_input("blind_stops", default=True):
            return "", False
        return blind, False

    def _blind(self, scan: ObstacleScan, now: float) -> str:
        if scan.blind:
            self._blind_hold, self._seeing_since = True, None
            return f"camera blind: {scan.valid_fraction:.0%} of the envelope valid"
        if not self._blind_hold:
            return ""
        if self._seeing_since is None:
            self._seeing_since = now
        seen, hold = now - self._seeing_since, self.tunable("blind_clear_time")
        if seen < hold:
            return f"camera blind: seeing again for {seen:.2f} of {hold:g} s"
        self._blind_hold = False
        return ""

    def _check_pose(self, tel: Telemetry, now: float) -> str:
        p = self.ctx.params
        pose = tel.pose
        if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.heading)):
            return f"implausible pose: ({pose.x}, {pose.y}) {pose.heading} deg is not a number"
        sent: SentCommand = self.read("sent") or SentCommand()
        forward = sent.command == Command.FORWARD
        if tel.seq != self._last_pose_seq:
            if self._last_pose is not None:
                jump = math.hypot(pose.x - self._last_pose.x, pose.y - self._last_pose.y)
                if jump > p.pose_jump_limit:
                    return f"implausible pose: jumped {jump:.2f} m between two reports"
                turned = abs(wrap_deg(pose.heading - self._last_pose.heading))
                if forward and turned > p.heading_jump_limit:
                    return f"implausible pose: heading changed {turned:.1f} deg while driving forward"
                if jump > 1e-4 or turned > 1e-3:
                    self._pose_changed_at = now
            self._last_pose, self._last_pose_seq = pose, tel.seq
        if forward:
            if self._forward_since is None:
                self._forward_since = sent.at
            still = now - max(self._pose_changed_at, self._forward_since)
            if still > p.pose_freeze_timeout:
                return f"pose not updating: driving forward for {still:.1f} s without a change"
        else:
            self._forward_since = None
        return ""


class IsSafe(AroaBehaviour):
    """SUCCESS while the safety verdict of this tick is empty."""

    KIND = "Condition"
    INPUT_PORTS = {"unsafe_reason": port(str, "why the rover is held stopped, empty when safe", required=False)}

    def update(self) -> Status:
        reason = self.read("unsafe_reason")
        if reason is None:
            reason = "no safety verdict yet"
        self.feedback_message = reason or "safe"
        return Status.FAILURE if reason else Status.SUCCESS


class HoldStop(AroaBehaviour):
    """Asks for STOP; RUNNING for as long as it is ticked."""

    OUTPUT_PORTS = dict(COMMAND_PORT)

    def update(self) -> Status:
        self.request(Command.STOP, why="holding the rover stopped")
        self.feedback_message = "holding the rover stopped"
        return Status.RUNNING


class MissionNotAborted(AroaBehaviour):
    """FAILURE once any behaviour has written a reason to abort the mission."""

    KIND = "Condition"
    INPUT_PORTS = {"abort_reason": port(str, "why the mission must end", required=False)}

    def update(self) -> Status:
        reason = self.read("abort_reason")
        self.feedback_message = reason or ""
        return Status.FAILURE if reason else Status.SUCCESS


class Paused(AroaBehaviour):
    """SUCCESS while the operator has paused the mission."""

    KIND = "Condition"
    INPUT_PORTS = {"paused": port(bool, "the operator paused the mission", required=False)}

    def update(self) -> Status:
        paused = bool(self.read("paused"))
        self.feedback_message = "paused by the operator" if paused else ""
        return Status.SUCCESS if paused else Status.FAILURE
