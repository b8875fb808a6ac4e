"""What the behaviours are given: the clock, the parameters, the rover link, the obstacle sensor,
the mission record, and what the mission knows before it starts (a loaded map, how sure the start
pose is). The tree loader injects one ``Context`` into every AROA behaviour; only the sense nodes
and ``Actuate`` use the link and the sensor."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aroa_bt.drivers.link import RoverLink
from aroa_bt.drivers.rover import Pose, RoverDriver

from aroa_bt.core.clock import Clock
from aroa_bt.core.home import Home
from aroa_bt.core.zones import Zone
from aroa_bt.perception.keepout import Keepout
from aroa_bt.perception.local_map import LocalMap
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
    #: A loaded map on the mission frame's cell grid: log-odds [iy, ix] and the integer cell
    #: (ix, iy) of its corner (``MapFileContents.on_grid``); None without one.
    prior_map: tuple[np.ndarray, tuple[int, int]] | None = None
    #: The start pose is only roughly known: the localisation searches round it before moving.
    start_uncertain: bool = False
    #: Where the waypoints' snapshots go (beside the result); None: nowhere to save them.
    snapshot_dir: Path | None = None
    #: Home and the way there (None: no home, the rover never turns for it).
    home: Home | None = None
    #: The mission's zones, and its keepout zones against the rover (None: none).
    zones: tuple[Zone, ...] = ()
    keepout: Keepout | None = None

    def keepout_mask(self, m: LocalMap, pose: Pose) -> np.ndarray | None:
        """The keepout zones that count with the rover at ``pose``, on ``m``'s cells (the
        planner's mask); None without any."""
        return self.keepout.mask(m, pose.x, pose.y) if self.keepout is not None else None


def make_context(clock: Clock, rover: RoverDriver, obstacles: ObstacleSensor, params: Params | None = None) -> Context:
    """A context on these drivers, with a rover link and a fresh mission record."""
    params = params or Params()
    return Context(clock=clock, params=params, link=RoverLink(rover, clock, params.resend_period),
                   obstacles=obstacles, record=MissionRecord(clock))
