"""Sensing: the latest telemetry and obstacle scan onto the blackboard, once per tick."""

from __future__ import annotations

from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.drivers.rover import Pose, Telemetry
from aroa_bt.perception.scan import ObstacleScan


class SenseRover(AroaBehaviour):
    """Publishes the rover's latest telemetry and pose. Always SUCCESS: judging them is the guard's job."""

    OUTPUT_PORTS = {
        "pose": port(Pose, "estimated pose, mission frame"),
        "telemetry": port(Telemetry, "the latest telemetry as received"),
    }

    def update(self) -> Status:
        tel = self.ctx.rover.telemetry()
        if tel is not None:
            self._set_output("telemetry", tel)
            self._set_output("pose", tel.pose)
            self.feedback_message = f"({tel.pose.x:.2f}, {tel.pose.y:.2f}) {tel.pose.heading:.1f} deg {tel.state.name}"
        else:
            self.feedback_message = "no telemetry yet"
        return Status.SUCCESS


class SenseObstacles(AroaBehaviour):
    """Publishes the obstacle scan of the newest depth frame (detection runs once per frame)."""

    OUTPUT_PORTS = {"scan": port(ObstacleScan, "obstacle scan of the newest frame")}

    def update(self) -> Status:
        scan = self.ctx.obstacles.latest_scan()
        if scan is not None:
            self._set_output("scan", scan)
            self.feedback_message = (f"frame {scan.seq}: valid {scan.valid_fraction:.0%}"
                                     + (" BLIND" if scan.blind else f", nearest {scan.nearest:.2f} m"))
        else:
            self.feedback_message = "no frame yet"
        return Status.SUCCESS
