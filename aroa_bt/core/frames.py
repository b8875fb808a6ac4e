"""Frames and units, stated once for the whole project.

Mission frame
    Origin where the rover starts, **y forward, x to the right**, metres. Heading in degrees,
    0 along +y, **clockwise positive** (turning right increases it), wrapped to (-180, 180].
    Moving a distance d along heading h: ``x += d sin(h)``, ``y += d cos(h)``. Waypoint files
    and the firmware use this frame; the firmware reports heading in radians, the executive
    converts once on reception.

Rover frame
    Origin at the rover's reference point (its centre on the floor), x to the right, y forward,
    z up, metres. Obstacle scans are expressed here: ``forward`` is the distance ahead of the
    reference point, ``offset`` the lateral distance, + to the right.

Camera frame (Kinect / OpenCV)
    x right, y down, z forward, metres. A pixel (u, v) with depth z back-projects to
    ``x = (u - cx) z / fx``, ``y = (v - cy) z / fy``: the OpenCV / PCL convention, where the
    centre of the top-left pixel is (0, 0). libfreenect2 uses (u + 0.5, v + 0.5); calibrations
    from it are converted on loading (see ``aroa_bt.perception.camera_model``).

Mount
    The camera sits at ``camera_offset_x`` (right) and ``camera_offset_y`` (forward) from the
    reference point, ``camera_height`` above the floor, pitched down by ``camera_pitch`` and
    rolled clockwise (seen from behind) by ``camera_roll``, in degrees.
"""

from __future__ import annotations

import math


def wrap_deg(angle: float) -> float:
    """Wrap degrees to (-180, 180]."""
    a = math.fmod(angle, 360.0)
    if a <= -180.0:
        a += 360.0
    elif a > 180.0:
        a -= 360.0
    return a


def bearing_deg(x: float, y: float, to_x: float, to_y: float) -> float:
    """Heading (mission frame, degrees) from (x, y) towards (to_x, to_y)."""
    return math.degrees(math.atan2(to_x - x, to_y - y))


def advance(x: float, y: float, heading_deg: float, distance: float) -> tuple[float, float]:
    """The point ``distance`` metres from (x, y) along ``heading_deg``."""
    h = math.radians(heading_deg)
    return x + distance * math.sin(h), y + distance * math.cos(h)


def rover_to_mission(x: float, y: float, heading_deg: float, offset, forward):
    """Rover-frame points (offset right, forward; floats or numpy arrays) of the rover at
    (x, y, heading) in the mission frame. The inverse of ``mission_to_rover``."""
    h = math.radians(heading_deg)
    c, s = math.cos(h), math.sin(h)
    return x + forward * s + offset * c, y + forward * c - offset * s


def mission_to_rover(px, py, x: float, y: float, heading_deg: float):
    """Mission-frame points (floats or numpy arrays) in the rover frame at (x, y, heading):
    (forward, offset), offset + to the right. The inverse of ``rover_to_mission``."""
    h = math.radians(heading_deg)
    s, c = math.sin(h), math.cos(h)
    dx, dy = px - x, py - y
    return dx * s + dy * c, dx * c - dy * s
