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

Contact (the world's ``platform.contact``): with ``stop`` the rover's true motion is checked
against the same outlines at each of its steps; a step that would bring the footprint into
contact with an obstacle is not made (the wheels spin: the encoders count, the true pose stays)
unless it moves the rover's centre away from an obstacle it already touches (one that walked
into it). Such a contact counts as a collision like any other, once until the rover leaves it.
With ``pass`` the rover drives through.

One seed makes a run repeatable: every random draw comes from generators spawned from it.
"""

from __future__ import annotations

import math

import numpy as np
from aroa_bt.drivers.rover import Pose

from aroa_bt.core.clock import ManualClock
from aroa_bt.core.frames import wrap_deg
from aroa_bt.core.params import Params
from aroa_bt.perception.geometry import Mount

from .battery import SimBattery
from .camera import FRAME_PERIOD, SimCamera
from .contact import point_rect_distance, rect_circle_distance, rect_distance
from .ir import IrRangers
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
        seeds = np.random.SeedSequence(seed).spawn(6)  # spawning more keeps the first ones the same
        rover_rng, rover_faults, cam_rng, cam_faults, ir_rng, battery_rng = (np.random.default_rng(s) for s in seeds)
        self._t0 = self._t = clock.now()
        p = self.params
        self._half = (p.robot_width / 2.0, p.robot_length / 2.0)
        self._reach = math.hypot(*self._half)
        # Each box's yaw as (cos, sin), for the contact checks' bound (cylinders: unused).
        self._yaw_trig = [(math.cos(math.radians(ob.yaw)), math.sin(math.radians(ob.yaw))) if isinstance(ob, Box)
                          else (1.0, 0.0) for ob in world.obstacles]
        ir = None
        if world.sensors.ir:
            ir = IrRangers(p.robot_length, p.robot_width, lambda: self._placed(self.rover.time), ir_rng).read
        contact = self._blocks if world.platform.contact == "stop" else None
        self.rover = SimRover(start, self._t0, rover_rng, rover_faults, world.faults,
                              turn_slip=world.platform.turn_slip, contact=contact, ir=ir,
                              battery=SimBattery(world.battery, battery_rng))
        # Truly put down off the start the mission gives; the odometry starts from the mission's.
        dx, dy, dh = world.start_offset
        r = self.rover
        r.true_x, r.true_y, r.true_heading = r.true_x + dx, r.true_y + dy, wrap_deg(r.true_heading + dh)
        self.camera = SimCamera(Mount.from_params(p), cam_rng, cam_faults, world.faults, t0=self._t0,
                                params=p, sensors=world.sensors, clock=clock)
        self.true_path: list[tuple[float, float, float]] = []
        self.estimated_path: list[tuple[float, float, float]] = []
        self.collisions = 0
        self.collision_events: list[tuple[float, int]] = []  # (time, obstacle index)
        self.collision_points: list[tuple[float, float]] = []  # true rover (x, y) at each event
        self.min_clearance = math.inf
        self._solid = [i for i, ob in enumerate(world.obstacles)
                       if ob.overlaps_heights(0.0, self.params.robot_height)]
        self._touching = [False] * len(world.obstacles)
        self._pressed_at = [-math.inf] * len(world.obstacles)  # last time the rover pushed against it
        self._free: tuple[float, float, float, float] | None = None  # pose and clearance to static obstacles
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
        for i in self._solid:
            ob = self.world.obstacles[i]
            ox, oy = ob.position(t - self._t0)
            bound = self._centre_gap(i, p.x, p.y, ox, oy)
            if bound > 0 and bound >= self.min_clearance:
                self._touching[i] = False
                continue  # cannot touch nor come nearer than already seen
            d = self._footprint_distance(i, p.x, p.y, p.heading, ox, oy)
            self.min_clearance = min(self.min_clearance, d)
            # Pushing against it the rover stays just outside: still in contact.
            touching = d <= 0.0 or self._pressed_at[i] >= t - 2.0 * CONTACT_PERIOD
            if touching and not self._touching[i]:
                self.collisions += 1
                self.collision_events.append((t, i))
                self.collision_points.append((p.x, p.y))
            self._touching[i] = touching

    def _centre_gap(self, i: int, x: float, y: float, ox: float, oy: float) -> float:
        """A lower bound of ``_footprint_distance``: the rover's centre's distance to the outline
        less the footprint's reach (a long wall's enclosing circle would hold the whole room)."""
        ob = self.world.obstacles[i]
        if isinstance(ob, Cylinder):
            return math.hypot(ox - x, oy - y) - ob.radius - self._reach
        c, s = self._yaw_trig[i]
        return point_rect_distance(x, y, ox, oy, ob.size[0] / 2.0, ob.size[1] / 2.0, c, s) - self._reach

    def _footprint_distance(self, i: int, x: float, y: float, heading: float, ox: float, oy: float) -> float:
        ob = self.world.obstacles[i]
        hx, hy = self._half
        if isinstance(ob, Cylinder):
            return rect_circle_distance(x, y, hx, hy, heading, ox, oy, ob.radius)
        return rect_distance((x, y, hx, hy, heading), (ox, oy, ob.size[0] / 2.0, ob.size[1] / 2.0, ob.yaw))

    def _blocks(self, x0: float, y0: float, h0: float, x1: float, y1: float, h1: float) -> bool:
        """The rover's contact check (contact ``stop``): True when its true move from (x0, y0, h0)
        to (x1, y1, h1) would push the footprint into an obstacle; counts that contact.

        Static obstacles are looked at only once the footprint may have moved (translation plus
        the reach times the turn) as far as their clearance at the last full look."""
        t = self.rover.time
        free = self._free
        static_clear = False
        if free is not None:
            fx, fy, fh, clearance = free
            moved = math.hypot(x1 - fx, y1 - fy) + self._reach * math.radians(abs(wrap_deg(h1 - fh)))
            static_clear = moved < clearance
        nearest = math.inf
        for i in self._solid:
            ob = self.world.obstacles[i]
            if static_clear and not ob.moves:
                continue
            ox, oy = ob.position(t - self._t0)
            gap = self._centre_gap(i, x1, y1, ox, oy)
            if gap > 0.0:
                if not ob.moves:
                    nearest = min(nearest, gap)
                continue
            d = self._footprint_distance(i, x1, y1, h1, ox, oy)
            if d > 0.0:
                if not ob.moves:
                    nearest = min(nearest, d)
                continue
            if (self._footprint_distance(i, x0, y0, h0, ox, oy) <= 0.0
                    and math.hypot(ox - x1, oy - y1) > math.hypot(ox - x0, oy - y0)):
                continue  # it came into the rover, which moves away from it
            self._free = None
            self.min_clearance = 0.0
            if not self._touching[i]:
                self.collisions += 1
                self.collision_events.append((t, i))
                self.collision_points.append((x0, y0))
            self._touching[i] = True
            self._pressed_at[i] = t
            return True
        if not static_clear:
            self._free = (x1, y1, h1, nearest)
        return False
