"""Camera calibration without ROS: intrinsics, stereo extrinsics, depth bias and mount, with OpenCV."""
