"""What the behaviours are given: the clock, the parameters, the rover link, the obstacle sensor
and the mission record. The tree loader injects one ``Context`` into every AROA behaviour; only
the sense nodes and ``Actuate`` use the link and the sensor."""

from __future__ import annotations

from dataclasses import dataclass

from aroa_bt.clock import Clock
from aroa_bt.link import RoverLink
from aroa_bt.params import Params
from aroa_bt.perception.sensor import ObstacleSensor
from aroa_bt.record import MissionRecord


@dataclass
class Context:
    clock: Clock
    params: Params
    link: RoverLink
    obstacles: ObstacleSensor
    record: MissionRecord
