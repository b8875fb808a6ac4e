"""What the behaviours are given: the clock, the parameters, the rover link, the obstacle sensor
and the mission record. The tree loader injects one ``Context`` into every AROA behaviour; only
the sense nodes and ``Actuate`` use the link and the sensor."""

from __future__ import annotations

from dataclasses import dataclass

from aroa_bt.drivers.link import RoverLink
from aroa_bt.drivers.rover import RoverDriver

from aroa_bt.core.clock import Clock
from aroa_bt.core.params import Params
from aroa_bt.core.record import MissionRecord
from aroa_bt.perception.sensor import ObstacleSensor


@dataclass
class Context:
    clock: Clock
    params: Params
    link: RoverLink
    obstacles: ObstacleSensor
    record: MissionRecord


def make_context(clock: Clock, rover: RoverDriver, obstacles: ObstacleSensor, params: Params | None = None) -> Context:
    """A context on these drivers, with a rover link and a fresh mission record."""
    params = params or Params()
    return Context(clock=clock, params=params, link=RoverLink(rover, clock, params.resend_period),
                   obstacles=obstacles, record=MissionRecord(clock))
