"""Control messages from the ROS 2 graph, checked as the console checks an operator's input.

Only with ``--ros2-control``. Each sample is decoded with rosbags (a payload that is not the topic's
message is refused whole: nothing of it applies), then checked: a goal is a waypoint as a mission
file's must be, in the ``map`` frame (the mission's); a pose estimate (``initialpose``) is a finite
pose in ``map`` with a unit quaternion, and the localisation starts again from it; a pause is a Bool. Goals and pauses are held to a rate (a
burst of ``BURST``, refilled at ``RATE`` a second); a stop never is, and any sample on
``aroa/stop``, even one that does not decode, stops the mission: stopping is always safe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from aroa_bt.app.operator import check_waypoint
from aroa_bt.app.rate import TokenBucket
from aroa_bt.app.ros2.messages import MAP
from aroa_bt.core.errors import InputError
from aroa_bt.core.frames import wrap_deg

RATE, BURST = 2.0, 5.0
#: Bigger than any control message (a PoseWithCovarianceStamped with a long frame id).
MAX_BYTES = 2048


@dataclass(frozen=True)
class Decision:
    """``op``: stop, pause, resume, add, relocalise (x, y, heading: mission frame, m and deg
    clockwise from +y; sigma: m and deg) or refused (then ``why``)."""

    op: str
    topic: str
    x: float = 0.0
    y: float = 0.0
    why: str = ""
    heading: float = 0.0
    sigma: tuple[float, float] = (0.0, 0.0)

    def as_dict(self) -> dict[str, Any]:
        return {"op": self.op, "topic": self.topic, "x": self.x, "y": self.y, "why": self.why,
                "heading": self.heading, "sigma": list(self.sigma)}


class ControlChecks:
    def __init__(self, typestore: Any) -> None:
        self.ts = typestore
        self._buckets: dict[str, TokenBucket] = {}

    def decide(self, topic: str, type_name: str, payload: bytes) -> Decision:
        if topic == "aroa/stop":
            return Decision("stop", topic)
        if not self._buckets.setdefault(topic, TokenBucket(RATE, BURST)).take():
            return Decision("refused", topic, why=f"too many messages: at most {RATE:g} a second")
        if len(payload) > MAX_BYTES:
            return Decision("refused", topic, why=f"{len(payload)} bytes: not a {type_name}")
        try:
            msg = self.ts.deserialize_cdr(payload, type_name)
        except Exception as e:  # rosbags raises several kinds on a damaged payload
            return Decision("refused", topic, why=f"not a {type_name} ({type(e).__name__})")
        if topic == "aroa/pause":
            if payload[4:5] not in (b"\x00", b"\x01"):  # CDR's bool is one byte, 0 or 1: any other is damage
                return Decision("refused", topic, why=f"not a {type_name} (its byte is {payload[4:5].hex() or 'missing'})")
            return Decision("pause" if msg.data else "resume", topic)
        if topic == "initialpose":
            return self._estimate(topic, msg)
        if topic == "goal_pose":
            return self._goal(topic, msg)
        return Decision("refused", topic, why="not a control topic")

    def _estimate(self, topic: str, msg: Any) -> Decision:
        """RViz2's 2D Pose Estimate: where the rover is, in map, and how sure (its covariance)."""
        frame = msg.header.frame_id
        if frame != MAP:
            return Decision("refused", topic, why=f"frame {frame!r}: expected {MAP} (the mission frame)")
        pose = msg.pose.pose
        p, q = pose.position, pose.orientation
        values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, *msg.pose.covariance)
        if not all(math.isfinite(v) for v in values):
            return Decision("refused", topic, why="the pose or its covariance is not finite")
        norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
        if abs(norm - 1.0) > 0.01:
            return Decision("refused", topic, why=f"the orientation is not a unit quaternion (norm {norm:.3f})")
        try:
            x, y = check_waypoint(p.x, p.y, "initialpose")
        except InputError as e:
            return Decision("refused", topic, why=e.detail)
        yaw = math.degrees(math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)))
        cov = msg.pose.covariance
        sigma_xy = math.sqrt(max(0.0, cov[0], cov[7]))
        sigma_heading = math.degrees(math.sqrt(max(0.0, cov[35])))
        # REP 103's yaw (anticlockwise from x) as the mission's heading (clockwise from y).
        return Decision("relocalise", topic, x=x, y=y, heading=wrap_deg(90.0 - yaw), sigma=(sigma_xy, sigma_heading))

    def _goal(self, topic: str, msg: Any) -> Decision:
        frame = msg.header.frame_id
        if frame != MAP:
            return Decision("refused", topic, why=f"frame {frame!r}: expected {MAP} (the mission frame, "
                            "RViz2's usual fixed frame)")
        p = msg.pose.position
        if not all(math.isfinite(v) for v in (p.x, p.y, p.z)):
            return Decision("refused", topic, why="the position is not finite")
        try:
            x, y = check_waypoint(p.x, p.y, "goal_pose")
        except InputError as e:
            return Decision("refused", topic, why=e.detail)
        return Decision("add", topic, x=x, y=y)
