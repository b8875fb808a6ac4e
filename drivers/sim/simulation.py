"""The simulation: a world, the simulated rover and camera, stepped by a manual clock, and the truth.

``Simulation`` registers itself on the clock: every ``advance`` / ``sleep`` of the runner runs
the rover (10 ms physics, its firmware's own timing, 20 Hz telemetry), takes camera frames every
1/30 s of sim time, checks contacts every 10 ms and samples the true and estimated paths at
10 Hz.

Scoring: the true footprint (``robot_length`` x ``robot_width`` from the parameters, centred on
the reference point, turned with the true heading) against each obstacle's outline at its
current position, for the obstacles whose heights [base, base + height] overlap the rover's
[0, robot_height] (a table top above the rover does not count). ``collisions`` counts contact
events (each obstacle entering contact); ``min_clearance`` is the smallest footprint-to-obstacle
distance of the run (0 in contact, inf with nothing to hit).

One seed makes a run repeatable: every random draw comes from generators spawned from it.
"""

from __future__ import annotations

import math

import numpy as np

from aroa_bt.clock import ManualClock
from aroa_bt.drivers.rover import Pose
from aroa_bt.params import Params
from aroa_bt.perception.geometry import Mount

from .camera import FRAME_PERIOD, SimCamera
from .contact import rect_circle_distance, rect_distance
from .rover import SimRover
from .world import Box, Cylinder, World

CONTACT_PERIOD = 0.01  # s
PATH_PERIOD = 0.1  # s
_EPS = 1e-9


class Simulation:
    """A world with a rover and its camera on ``clock``; ``.rover`` and ``.camera`` are the drivers.

    ``Simulation(world, clock, params=Params(), seed=0, start=Pose(0, 0, 0))``: the rover starts
    at ``start`` (true and estimated pose alike), still, in STOP, with one telemetry report and
    one camera frame already taken at the clock's current time; times in the world (obstacle
    motion, fault windows) count from then. ``params`` gives the camera mount and the footprint.
    Read ``true_pose``, ``collisions``, ``min_clearance``, ``true_path`` and ``estimated_path``
    ((t, x, y) at 10 Hz; the estimate is the pose the rover reports), ``path_length``,
    ``collision_events`` / ``collision_points`` and ``summary()``.
    """

    def __init__(self, world: World, clock: ManualClock, params: Params | None = None, seed: int = 0,
                 start: Pose = Pose(0.0, 0.0, 0.0)) -> None:
        self.world = world
        self.clock = clock
        self.params = params or Params()
        self.seed = seed
        seeds = np.random.SeedSequence(seed).spawn(4)
        rover_rng, rover_faults, cam_rng, cam_faults = (np.random.default_rng(s) for s in seeds)
        self._t0 = self._t = clock.now()
        self.rover = SimRover(start, self._t0, rover_rng, rover_faults, world.faults)
        self.camera = SimCamera(Mount.from_params(self.params), cam_rng, cam_faults, world.faults, t0=self._t0)
        self.true_path: list[tuple[float, float, float]] = []
        self.estimated_path: list[tuple[float, float, float]] = []
        self.collisions = 0
        self.collision_events: list[tuple[float, int]] = []  # (time, obstacle index)
        self.collision_points: list[tuple[float, float]] = []  # true rover (x, y) at each event
        self.min_clearance = math.inf
        self._solid = [i for i, ob in enumerate(world.obstacles)
                       if ob.overlaps_heights(0.0, self.params.robot_height)]
        self._touching = [False] * len(world.obstacles)
        self._checked_pose: Pose | None = None
        self._moving_obstacles = any(world.obstacles[i].moves for i in self._solid)
        self._k_frame = self._k_contact = self._k_path = 1
        self._sample(self._t0)
        self._check_contacts(self._t0)
        self.camera.capture(self._t0, self.rover.true_pose, self._placed(self._t0))
        self.rover.report()
        clock.on_advance(self._on_advance)

    # ------------------------------------------------------------------ what a run reads
    @property
    def time(self) -> float:
        return self._t

    @property
    def true_pose(self) -> Pose:
        return self.rover.true_pose

    @property
    def path_length(self) -> float:
        """True distance travelled over the floor, m."""
        return self.rover.true_distance

    def summary(self) -> dict[str, float | int]:
        tp, ep = self.rover.true_pose, self.rover.reported_pose
        return {
            "sim_time": self._t - self._t0,
            "collisions": self.collisions,
            "min_clearance": self.min_clearance,
            "path_length": self.path_length,
            "true_x": tp.x, "true_y": tp.y, "true_heading": tp.heading,
            "estimated_x": ep.x, "estimated_y": ep.y, "estimated_heading": ep.heading,
            "position_error": math.hypot(tp.x - ep.x, tp.y - ep.y),
            "frames": self.camera.frames, "frames_rendered": self.camera.rendered,
            "commands": len(self.rover.commands),
        }

    # ------------------------------------------------------------------ stepping
    def _on_advance(self, t0: float, t1: float) -> None:
        while True:
            t_frame = self._t0 + self._k_frame * FRAME_PERIOD
            t_contact = self._t0 + self._k_contact * CONTACT_PERIOD
            t_path = self._t0 + self._k_path * PATH_PERIOD
            te = min(t_frame, t_contact, t_path)
            if te > t1 + _EPS:
                break
            stamp = min(te, t1)  # an event due within rounding of t1 happens at t1, not after it
            self.rover.advance(stamp)
            if t_contact <= te + _EPS:
                self._k_contact += 1
                self._check_contacts(stamp)
            if t_path <= te + _EPS:
                self._k_path += 1
                self._sample(stamp)
            if t_frame <= te + _EPS:
                self._k_frame += 1
                self.camera.capture(stamp, self.rover.true_pose, self._placed(stamp), nominal=t_frame)
        self.rover.advance(t1)
        self._t = t1

    def _placed(self, t: float):
        # Motion times in a world count from the start of the run.
        return tuple((ob, ob.position(t - self._t0)) for ob in self.world.obstacles)

    def _sample(self, t: float) -> None:
        tp, ep = self.rover.true_pose, self.rover.reported_pose
        self.true_path.append((t, tp.x, tp.y))
        self.estimated_path.append((t, ep.x, ep.y))

    def _check_contacts(self, t: float) -> None:
        if not self._solid:
            return
        p = self.rover.true_pose
        if p == self._checked_pose and not self._moving_obstacles:
            return  # nothing moved since the last check
        self._checked_pose = p
        hx, hy = self.params.robot_width / 2.0, self.params.robot_length / 2.0
        reach = math.hypot(hx, hy)
        footprint = (p.x, p.y, hx, hy, p.heading)
        for i in self._solid:
            ob = self.world.obstacles[i]
            ox, oy = ob.position(t - self._t0)
            if isinstance(ob, Box):
                ob_reach = math.hypot(*ob.size) / 2.0
            elif isinstance(ob, Cylinder):
                ob_reach = ob.radius
            else:
                continue
            bound = math.hypot(ox - p.x, oy - p.y) - reach - ob_reach
            if bound > 0 and bound >= self.min_clearance:
                self._touching[i] = False
                continue  # cannot touch nor come nearer than already seen
            if isinstance(ob, Cylinder):
                d = rect_circle_distance(p.x, p.y, hx, hy, p.heading, ox, oy, ob.radius)
            else:
                d = rect_distance(footprint, (ox, oy, ob.size[0] / 2.0, ob.size[1] / 2.0, ob.yaw))
            self.min_clearance = min(self.min_clearance, d)
            touching = d <= 0.0
            if touching and not self._touching[i]:
                self.collisions += 1
                self.collision_events.append((t, i))
                self.collision_points.append((p.x, p.y))
            self._touching[i] = touching
