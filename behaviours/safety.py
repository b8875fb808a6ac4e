"""Safety: unknown is not free. A stale or implausible pose, a link fault, a blind or silent
camera: the rover is stopped and held until it is known again."""

from __future__ import annotations

import math

from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.drivers.rover import Command, Telemetry
from aroa_bt.frames import wrap_deg
from aroa_bt.perception.scan import ObstacleScan
from aroa_bt.record import SAFETY_CLEAR, SAFETY_STOP


class IsSafe(AroaBehaviour):
    """SUCCESS while the pose, the rover link and the camera can be trusted; FAILURE otherwise.

    A pose that jumps or stops changing while the rover drives forward (the thesis's worst
    failure) means localization cannot be trusted again in this mission: the guard writes
    ``abort_reason`` and the mission ends as a safe failure. The other reasons are transient:
    the rover is held stopped until they clear.
    """

    KIND = "Condition"
    INPUT_PORTS = {
        "telemetry": port(Telemetry, "latest telemetry", required=False),
        "scan": port(ObstacleScan, "latest obstacle scan", required=False),
    }
    OUTPUT_PORTS = {
        "abort_reason": port(str, "why the mission must end (localization lost)", required=False),
        "unsafe_reason": port(str, "why the rover is held stopped, empty when safe", required=False),
    }

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        self._last_pose = None
        self._last_pose_seq = -1
        self._pose_changed_at = -math.inf
        self._forward_since: float | None = None
        self._was_safe = True

    def update(self) -> Status:
        reason, fatal = self._check()
        self._set_output("unsafe_reason", reason)
        if fatal:
            self._set_output("abort_reason", reason)
        if reason and self._was_safe:
            self.ctx.record.event(SAFETY_STOP, f"stop: {reason}")
        elif not reason and not self._was_safe:
            self.ctx.record.event(SAFETY_CLEAR, "safe again: resuming")
        self._was_safe = not reason
        self.feedback_message = reason or "pose, link and camera healthy"
        return Status.FAILURE if reason else Status.SUCCESS

    def _check(self) -> tuple[str, bool]:
        p, now = self.ctx.params, self.ctx.clock.now()
        health = self.ctx.rover.health()
        if not health.ok:
            return f"rover link: {health.reason}", False
        tel: Telemetry | None = self.read("telemetry")
        if tel is None:
            return "no telemetry yet", False
        age = now - tel.stamp
        if age > p.pose_timeout:
            return f"pose stale: no telemetry for {age:.2f} s", False
        if not tel.pose_valid:
            return "rover reports no valid pose (encoders)", False
        if tel.faults:
            return "rover faults: " + ", ".join(sorted(tel.faults)), False
        fatal = self._check_pose(tel, now)
        if fatal:
            return fatal, True
        cam = self.ctx.obstacles.health()
        if not cam.ok:
            return f"camera: {cam.reason}", False
        scan: ObstacleScan | None = self.read("scan")
        if scan is None:
            return "no camera frame yet", False
        cam_age = now - scan.stamp
        if cam_age > p.camera_timeout:
            return f"camera silent for {cam_age:.2f} s", False
        if scan.blind:
            return f"camera blind: {scan.valid_fraction:.0%} of the envelope valid", False
        return "", False

    def _check_pose(self, tel: Telemetry, now: float) -> str:
        p = self.ctx.params
        pose = tel.pose
        if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.heading)):
            return f"implausible pose: ({pose.x}, {pose.y}) {pose.heading} deg is not a number"
        forward = self.ctx.rover.last_command == Command.FORWARD
        if tel.seq != self._last_pose_seq:
            if self._last_pose is not None:
                jump = math.hypot(pose.x - self._last_pose.x, pose.y - self._last_pose.y)
                if jump > p.pose_jump_limit:
                    return f"implausible pose: jumped {jump:.2f} m between two reports"
                turned = abs(wrap_deg(pose.heading - self._last_pose.heading))
                # The heading comes from the gyro during turns only (SPEC 5): driving straight it holds.
                if forward and turned > p.heading_jump_limit:
                    return f"implausible pose: heading changed {turned:.1f} deg while driving forward"
                if jump > 1e-4 or turned > 1e-3:
                    self._pose_changed_at = now
            self._last_pose, self._last_pose_seq = pose, tel.seq
        if forward:
            if self._forward_since is None:
                self._forward_since = self.ctx.rover.last_sent_at
            still = now - max(self._pose_changed_at, self._forward_since)
            if still > p.pose_freeze_timeout:
                return f"pose not updating: driving forward for {still:.1f} s without a change"
        else:
            self._forward_since = None
        return ""


class HoldStop(AroaBehaviour):
    """Sends STOP on entry and again every resend period; RUNNING for as long as it is ticked."""

    def initialise(self) -> None:
        self.ctx.rover.stop()

    def update(self) -> Status:
        if self.ctx.clock.now() - self.ctx.rover.last_sent_at >= self.ctx.params.resend_period:
            self.ctx.rover.stop()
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
