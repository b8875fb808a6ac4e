"""The rover's ROS 2 topics: one table of names, message types and QoS.

Names are relative: under the rover's namespace (``/aroa/odom``), ``tf`` and ``tf_static`` too, as
Nav2 runs several robots, so two rovers on one router keep their frames apart. Frames (REP 105):
``map`` is the mission frame (x right, y forward, z up, m; where the rover started), ``odom`` the
odometry's (the same until the localisation corrects it: map -> odom on ``tf`` is its correction,
none while it is off), ``base_link`` the rover (x forward, y left, z up, REP 103), ``kinect2_link``
the camera body and ``kinect2_ir_optical_frame`` its optical frame (x right, y down, z forward),
``kinect2_scan`` where the whole-view scan's rays start (on the floor under the camera). The maps,
the plan and the goals taken are in ``map``.
"""

from __future__ import annotations

from dataclasses import dataclass

from aroa_bt.app.ros2 import qos as q


@dataclass(frozen=True)
class Topic:
    name: str
    type: str
    qos: q.QoS
    what: str


PUBLISHED = (
    Topic("odom", "nav_msgs/msg/Odometry", q.DEFAULT, "the odometry's pose and speed in odom, at most 10 a second (view.SEND_PERIOD)"),
    Topic("tf", "tf2_msgs/msg/TFMessage", q.TF, "odom -> base_link and map -> odom, with each odom"),
    Topic("tf_static", "tf2_msgs/msg/TFMessage", q.LATCHED, "base_link -> the camera, from the mount parameters"),
    Topic("scan", "sensor_msgs/msg/LaserScan", q.SENSOR, "the newest whole-view scan as a 2D scan, at most 10 a second"),
    Topic("local_map", "nav_msgs/msg/OccupancyGrid", q.DEFAULT, "the newest rolling local map, at most 10 a second"),
    Topic("map", "nav_msgs/msg/OccupancyGrid", q.LATCHED,
          "the map that lasts the mission, as far as it has seen (at most 1 Hz; late joiners get the last)"),
    Topic("plan", "nav_msgs/msg/Path", q.DEFAULT, "the route ahead, inserted waypoints included, when it changes"),
    Topic("diagnostics", "diagnostic_msgs/msg/DiagnosticArray", q.DEFAULT, "link, camera, IR rangers, once a second"),
    Topic("rosout", "rcl_interfaces/msg/Log", q.ROSOUT, "the run's events"),
    Topic("kinect2/sd/image_depth_rect", "sensor_msgs/msg/Image", q.SENSOR,
          "the depth image (32FC1, m) at the bridge's depth rate, iai_kinect2's name"),
    Topic("kinect2/sd/camera_info", "sensor_msgs/msg/CameraInfo", q.SENSOR, "the depth camera's model, with each image"),
)

#: Taken only with ``--ros2-control``.
CONTROL = (
    Topic("goal_pose", "geometry_msgs/msg/PoseStamped", q.CONTROL, "RViz2's 2D Goal Pose: one more waypoint"),
    Topic("initialpose", "geometry_msgs/msg/PoseWithCovarianceStamped", q.CONTROL,
          "RViz2's 2D Pose Estimate: the localisation starts again from it"),
    Topic("aroa/stop", "std_msgs/msg/Empty", q.CONTROL, "stop the mission (any sample, even a damaged one)"),
    Topic("aroa/pause", "std_msgs/msg/Bool", q.CONTROL, "true pauses, false resumes"),
)

BY_NAME = {t.name: t for t in PUBLISHED + CONTROL}
