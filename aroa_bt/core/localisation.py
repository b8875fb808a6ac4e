"""How well the rover knows where it is: the localisation's state, as every view shows it.

The rover's odometry (encoders and gyro, on the Arduino) drifts with the distance driven. The
localisation matches each scan against the map that lasts the mission and corrects it: the
mission-frame pose is the odometry's pose carried by ``correction``, the pose of the odometry's
frame in the mission frame (ROS's map -> odom).

States:

* ``tracking``: scans match the map; the pose is corrected.
* ``degraded``: nothing to match (open floor, a blind camera, a featureless corridor along the
  heading) or matches refused; the pose is odometry since the last good match, its uncertainty
  growing with the distance driven. The rover drives on: nothing says it is elsewhere.
* ``lost``: the scans agree on a pose far from the odometry's (the rover was moved), or an
  uncertain start not yet found on the map: the safety judge holds the rover until it is found
  again, and ``hold_timeout`` ends the mission if it is not.
* ``off``: the localisation is switched off (parameter ``localisation: off``): odometry alone.
"""

from __future__ import annotations

from dataclasses import dataclass

TRACKING, DEGRADED, LOST, OFF = "tracking", "degraded", "lost", "off"
STATES = (TRACKING, DEGRADED, LOST, OFF)


@dataclass(frozen=True)
class Localisation:
    """The localisation after a tick. Frames and units as ``aroa_bt.core.frames``: m, deg."""

    state: str = OFF
    #: The odometry frame's pose in the mission frame: x, y (m), heading (deg, clockwise).
    correction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: One standard deviation of the mission-frame pose: x, y (m), heading (deg).
    sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Why the state is what it is (shown in the views), e.g. "no walls in view".
    reason: str = ""
    #: Score (0..1) of the last match taken, None before one.
    score: float | None = None
    #: Matches taken into the pose, and refused, so far.
    accepted: int = 0
    rejected: int = 0
    #: Time the last match took, ms (None before one), and the last build of the field it was
    #: scored on (made again only as the rover moves on).
    match_ms: float | None = None
    field_ms: float | None = None

    @property
    def summary(self) -> str:
        """One line for the views."""
        x, y, h = self.correction
        text = f"{self.state}"
        if self.state != OFF:
            text += (f" (correction {x:+.2f}, {y:+.2f} m {h:+.1f} deg; sigma {max(self.sigma[:2]):.2f} m "
                     f"{self.sigma[2]:.1f} deg)")
        return text + (f": {self.reason}" if self.reason else "")


@dataclass(frozen=True)
class PoseEstimate:
    """An operator's word on where the rover is (RViz2's 2D Pose Estimate): the ``seq``-th so far,
    at (x, y) m with its ``heading`` deg (mission frame), within ``sigma`` (m, deg; 0: the
    localisation's own start uncertainty). The localisation starts again from it."""

    seq: int
    x: float
    y: float
    heading: float
    sigma: tuple[float, float] = (0.0, 0.0)
