"""Pinhole camera model of a depth camera, in the OpenCV / PCL pixel convention.

The centre of the top-left pixel is (0, 0): ``x = (u - cx) z / fx``. libfreenect2 back-projects
with ``u + 0.5``; a model read from libfreenect2 is converted by subtracting 0.5 from cx and cy
(see ``CameraModel.from_libfreenect2``).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class CameraModel:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    #: Brown-Conrady k1 k2 p1 p2 k3 (OpenCV order); empty when the image is already undistorted.
    dist: tuple[float, ...] = field(default=())

    @classmethod
    def from_libfreenect2(cls, width: int, height: int, fx: float, fy: float, cx: float, cy: float,
                          dist: tuple[float, ...] = ()) -> "CameraModel":
        """libfreenect2's (c + 0.5 - cx) becomes OpenCV's (c - (cx - 0.5))."""
        return cls(width, height, fx, fy, cx - 0.5, cy - 0.5, tuple(dist))

    def without_distortion(self) -> "CameraModel":
        return CameraModel(self.width, self.height, self.fx, self.fy, self.cx, self.cy, ())


#: The depth (IR) camera of one real Kinect v2 as calibrated by iai_kinect2 (serial 001530565347):
#: the simulator renders with it and it is the default when a mission names no calibration.
KINECT2_IR = CameraModel(
    width=512, height=424, fx=364.967, fy=365.517, cx=257.188, cy=210.766,
)
