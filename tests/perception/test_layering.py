"""The camera's descriptions have one home, in perception, below the drivers that produce them
(tests/board/test_layers.py holds that imports point down)."""

from __future__ import annotations


def test_camera_descriptions_have_one_home():
    from aroa_bt.drivers import kinect2, replay
    from aroa_bt.drivers.sim import camera as sim_camera
    from aroa_bt.perception import depth_camera

    for mod in (kinect2, replay, sim_camera):
        assert mod.DepthFrame is depth_camera.DepthFrame and mod.CameraHealth is depth_camera.CameraHealth
