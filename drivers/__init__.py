"""Drivers behind small interfaces: the rover link, the depth camera, and the simulator of both.

``rover.RoverDriver`` and ``camera.DepthCamera`` are the interfaces; the simulator, the test kit's
mocks and the hardware drivers implement them interchangeably.
"""
