"""The built-in simulator of the rover, its camera and its world.

``Simulation(world, clock, params, seed, start)`` owns a :class:`SimRover` (a ``RoverDriver``
that behaves as the rover's firmware) and a :class:`SimCamera` (a ``DepthCamera`` rendering
Kinect v2 depth frames), steps both on a ``ManualClock`` and keeps the truth (true path,
collisions, clearance). Worlds are YAML files (``load_world``); faults, the sensors' flaws and the
platform's are set in them.
"""

from .camera import SimCamera
from .faults import Faults
from .rover import SimRover
from .settings import PlatformSettings, SensorSettings
from .simulation import Simulation
from .world import Box, Cylinder, Motion, Obstacle, World, load_world

__all__ = ["Box", "Cylinder", "Faults", "Motion", "Obstacle", "PlatformSettings", "SensorSettings", "SimCamera",
           "SimRover", "Simulation", "World", "load_world"]
