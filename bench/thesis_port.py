"""A literal Python port of the thesis's obstacle detection (main.cpp ``Point_Cloud_Callback``).

The baseline the detector is measured against, not product code: it walks every point of the
organized PointCloud2 buffer as the C++ did (memcpy of x, y, z at row_step/point_step/field
offsets), keeps points with a number in X, Zmin < Z < Zmax and Ymax < Y < Ymin (camera frame,
y down), rounds X and Z to centimetres, sorts by X, keeps the nearest Z per X value (the 2D
vector), then runs the "security area" loop: points within Xdetection_min..max and up to the
detection depth, the side weights about the turn centre and the most relevant (nearest) point.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass


@dataclass(frozen=True)
class ThesisLimits:
    """The thesis's numbers (camera frame, m)."""

    z_min: float = 0.5
    z_max: float = 4.5
    y_min: float = 0.10    # 10 cm below the camera centre (y down)
    y_max: float = -0.20   # 20 cm above it
    x_detection_min: float = -0.18
    x_detection_max: float = 0.13
    centre_turn_criteria: float = -0.025


def point_cloud_callback(fields: list, point_step: int, row_step: int, height: int, width: int,
                         data: bytes, z_detection_max: float, lim: ThesisLimits = ThesisLimits()):
    """(obstacle_detected, most_relevant (x, z), turn_left weight, turn_right weight, vector)."""
    kinect_matrix = []
    off_x, off_y, off_z = fields[0].offset, fields[1].offset, fields[2].offset
    unpack = struct.unpack_from
    for v in range(height):
        for u in range(width):
            pos = v * row_step + u * point_step
            X = unpack("<f", data, pos + off_x)[0]
            Y = unpack("<f", data, pos + off_y)[0]
            Z = unpack("<f", data, pos + off_z)[0]
            if not math.isnan(X) and Z < lim.z_max and Z > lim.z_min:
                if Y < lim.y_min and Y > lim.y_max:
                    # roundf(X * 100) / 100: halves away from zero, like C.
                    kinect_matrix.append((math.copysign(math.floor(abs(X) * 100 + 0.5), X) / 100,
                                          math.copysign(math.floor(abs(Z) * 100 + 0.5), Z) / 100))
    if not kinect_matrix:
        return False, None, 0.0, 0.0, []
    kinect_matrix.sort(key=lambda p: p[0])
    vector = [kinect_matrix[0]]
    prev = (math.nan, math.nan)
    for point in kinect_matrix:
        if point[0] == prev[0]:
            if point[1] < prev[1]:
                vector.pop()
                vector.append(point)
                prev = point
        else:
            vector.append(point)
            prev = point
    detected = False
    turn_left = turn_right = 0.0
    # The C++ starts from the last point the sorting loop saw (the farthest right).
    most_relevant = kinect_matrix[-1]
    for point in vector:
        if lim.x_detection_min <= point[0] <= lim.x_detection_max and point[1] <= z_detection_max:
            detected = True
            if point[0] <= lim.centre_turn_criteria:
                turn_right += 1 / point[1]
            else:
                turn_left += 1 / point[1]
            if point[1] < most_relevant[1]:
                most_relevant = point
    return detected, most_relevant if detected else None, turn_left, turn_right, vector
