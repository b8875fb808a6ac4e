"""Drivers behind small interfaces: the rover link, the depth camera, and the simulator of both.

``rover.RoverDriver`` and ``aroa_bt.perception.depth_camera.DepthCamera`` (beside the frames and
the health it describes) are the interfaces; the simulator, the test kit's mocks and the hardware
drivers implement them interchangeably.
"""
