"""Indoor worlds harder than the thesis's one box, generated from a seed, for tests and benches.

Each kind is a function ``(rng) -> WorldCase`` that draws its sizes and places from ``rng``; a
case is a world (the simulator's YAML mapping), a route and a start. Kinds: a 0.45 m gap, a
corridor with a box, a wall with a door, an L-shaped corridor, a U trap, a field of cylinders, a
box just past a turn of the route, a waypoint inside a box, a detour that lands in a second box,
a person who walks into the way and stops, a person who walks head on and steps aside, a narrow
corridor, two boxes to slalom, the thesis's box, an empty floor, and a BARN-style field of thin
poles between two walls.

``shortest_path`` measures the optimal way (obstacles inflated by half the rover's width, a fine
grid, Dijkstra) for the BARN-style score.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

ROVER_HALF_WIDTH = 0.343 / 2


@dataclass
class WorldCase:
    kind: str
    obstacles: list[dict]
    route: list[tuple[float, float]]
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Route waypoints no rover can reach (inside an obstacle): a run that skips them and reaches
    #: the rest has done what it should.
    unreachable: list[int] = field(default_factory=list)
    description: str = ""

    def write(self, folder: Path, tree: str, seed: int, params: dict | None = None) -> Path:
        """The mission and world files in ``folder``; returns the mission's path."""
        folder.mkdir(parents=True, exist_ok=True)
        world = folder / f"{self.kind}_{seed}_world.yaml"
        world.write_text(yaml.safe_dump(_plain({"description": self.description, "obstacles": self.obstacles})))
        mission = folder / f"{self.kind}_{seed}_{tree}.yaml"
        x, y, h = self.start
        mission.write_text(yaml.safe_dump({
            "name": f"{self.kind} {seed}", "tree": tree, "waypoints": [[float(v) for v in w] for w in self.route],
            "start": {"x": float(x), "y": float(y), "heading": float(h)}, "world": world.name,
            "params": params or {}}))
        return mission


def _plain(v):
    """Numpy scalars as Python numbers, for YAML."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v.item() if isinstance(v, np.generic) else v


def box(cx, cy, sx, sy, height=0.5, yaw=0.0, **extra) -> dict:
    return {"type": "box", "center": [float(cx), float(cy)], "size": [float(sx), float(sy)],
            "height": float(height), "yaw": float(yaw), **extra}


def wall(x0, y0, x1, y1, thickness=0.10) -> dict:
    """A wall from (x0, y0) to (x1, y1) (axis-aligned or not), 0.6 m high."""
    length = math.hypot(x1 - x0, y1 - y0)
    yaw = -math.degrees(math.atan2(y1 - y0, x1 - x0))  # box x along the wall; yaw clockwise
    return box((x0 + x1) / 2, (y0 + y1) / 2, length, thickness, 0.6, yaw)


def cyl(cx, cy, r, height=0.8, motion=None) -> dict:
    d = {"type": "cylinder", "center": [float(cx), float(cy)], "radius": float(r), "height": float(height)}
    if motion:
        d["motion"] = motion
    return d


def gap(rng) -> WorldCase:
    y = rng.uniform(1.0, 1.6)
    cx = rng.uniform(-0.4, 0.4)
    w = 0.45
    obs = [wall(-2.5, y, cx - w / 2, y), wall(cx + w / 2, y, 2.5, y)]
    return WorldCase("gap_045", obs, [(rng.uniform(-0.5, 0.5), y + rng.uniform(1.0, 1.6))],
                     description=f"a wall with a 0.45 m gap at x={cx:.2f}")


def corridor_box(rng) -> WorldCase:
    half = rng.uniform(0.55, 0.7)
    length = 4.5
    by = rng.uniform(1.2, 2.2)
    bx = rng.uniform(-0.15, 0.15)
    obs = [wall(-half, -0.5, -half, length), wall(half, -0.5, half, length),
           box(bx, by, rng.uniform(0.3, 0.4), rng.uniform(0.2, 0.3), 0.4)]
    return WorldCase("corridor_box", obs, [(0.0, length - 0.8)], description="a corridor with a box in it")


def wall_door(rng) -> WorldCase:
    y = rng.uniform(1.2, 1.8)
    door = rng.uniform(0.7, 0.9)
    dx = rng.choice([-1, 1]) * rng.uniform(0.6, 1.2)
    obs = [wall(-3.0, y, dx - door / 2, y), wall(dx + door / 2, y, 3.0, y)]
    return WorldCase("wall_door", obs, [(rng.uniform(-0.3, 0.3), y + rng.uniform(1.0, 1.5))],
                     description=f"a wall with a {door:.2f} m door at x={dx:.2f}")


def l_corridor(rng) -> WorldCase:
    half = rng.uniform(0.5, 0.65)
    turn_y = rng.uniform(2.0, 2.6)
    side = rng.choice([-1, 1])
    ox = side * 2.5
    obs = [wall(-half * side, -0.5, -half * side, turn_y + half),          # outer wall of the first leg
           wall(half * side, -0.5, half * side, turn_y - half),            # inner wall
           wall(-half * side, turn_y + half, ox, turn_y + half),          # outer wall of the second leg
           wall(half * side, turn_y - half, ox, turn_y - half)]           # inner wall of the second leg
    return WorldCase("l_corridor", obs, [(0.0, turn_y), (side * 2.0, turn_y)],
                     description="an L-shaped corridor")


def u_trap(rng) -> WorldCase:
    y = rng.uniform(1.2, 1.6)
    w = rng.uniform(0.9, 1.2)
    depth = rng.uniform(0.5, 0.7)
    cx = rng.uniform(-0.15, 0.15)
    obs = [wall(cx - w / 2, y, cx + w / 2, y),
           wall(cx - w / 2, y - depth, cx - w / 2, y), wall(cx + w / 2, y - depth, cx + w / 2, y)]
    return WorldCase("u_trap", obs, [(0.0, y + rng.uniform(0.8, 1.2))], description="a U trap open towards the rover")


def cylinders(rng) -> WorldCase:
    obs = []
    for _ in range(int(rng.integers(6, 10))):
        for _ in range(50):
            x, y = rng.uniform(-1.2, 1.2), rng.uniform(0.8, 3.2)
            r = rng.uniform(0.06, 0.15)
            if all(math.hypot(x - o["center"][0], y - o["center"][1]) > r + o["radius"] + 0.55 for o in obs):
                obs.append(cyl(x, y, r))
                break
    return WorldCase("cylinders", obs, [(rng.uniform(-0.3, 0.3), 4.0)], description="a field of cylinders")


def box_past_turn(rng) -> WorldCase:
    side = rng.choice([-1, 1])
    corner = (0.0, rng.uniform(1.0, 1.4))
    bx = side * rng.uniform(0.7, 1.0)
    obs = [box(bx, corner[1] + rng.uniform(-0.05, 0.05), 0.25, 0.35, 0.4)]
    return WorldCase("box_past_turn", obs, [corner, (side * 2.0, corner[1])], description="a box just past a turn")


def waypoint_in_box(rng) -> WorldCase:
    by = rng.uniform(1.2, 1.6)
    obs = [box(0.0, by, rng.uniform(0.45, 0.6), rng.uniform(0.45, 0.6), 0.5)]
    return WorldCase("waypoint_in_box", obs, [(0.0, by), (rng.uniform(-1.0, 1.0), by + 1.2)], unreachable=[0],
                     description="the first waypoint inside a box")


def detour_into_box(rng) -> WorldCase:
    y = rng.uniform(1.0, 1.3)
    side = rng.choice([-1, 1])
    obs = [box(0.0, y, 0.4, 0.25, 0.4), box(side * rng.uniform(0.55, 0.7), y + rng.uniform(0.3, 0.5), 0.35, 0.3, 0.4)]
    return WorldCase("detour_into_box", obs, [(0.0, y + 1.2)], description="a detour that lands in a second box")


def person_stops(rng) -> WorldCase:
    y = rng.uniform(1.6, 2.2)
    side = rng.choice([-1, 1])
    person = cyl(side * 1.5, y, 0.2, 1.7, {"waypoints": [[rng.uniform(-0.05, 0.05), y]], "speed": 0.6,
                                             "start": float(rng.uniform(1.0, 3.0))})
    return WorldCase("person_stops", [person], [(0.0, y + 1.2)], description="a person walks into the way and stops")


def person_head_on(rng) -> WorldCase:
    side = rng.choice([-1, 1])
    start_y = rng.uniform(3.5, 4.0)
    aside = rng.uniform(1.4, 1.8)
    person = cyl(0.0, start_y, 0.2, 1.7, {"waypoints": [[0.0, aside], [side * 0.9, aside - 0.4], [side * 0.9, -1.0]],
                                           "speed": 0.5, "start": 1.0})
    return WorldCase("person_head_on", [person], [(0.0, 3.0)], description="a person walks head on and steps aside")


def narrow_corridor(rng) -> WorldCase:
    half = rng.uniform(0.30, 0.34)
    obs = [wall(-half - 0.05, 0.6, -half - 0.05, 3.0), wall(half + 0.05, 0.6, half + 0.05, 3.0)]
    return WorldCase("narrow_corridor", obs, [(0.0, 3.5)], description=f"a corridor {2 * half:.2f} m wide")


def slalom(rng) -> WorldCase:
    side = rng.choice([-1, 1])
    obs = [box(side * 0.15, rng.uniform(1.0, 1.2), 0.4, 0.25, 0.4),
           box(-side * 0.15, rng.uniform(2.2, 2.5), 0.4, 0.25, 0.4)]
    return WorldCase("slalom", obs, [(0.0, 3.4)], description="two boxes to slalom")


def thesis_box(rng) -> WorldCase:
    return WorldCase("thesis_box", [box(0.0, 1.0, 0.3, 0.2, 0.4)], [(0.0, 2.0)], description="the thesis's box")


def empty_floor(rng) -> WorldCase:
    return WorldCase("empty_floor", [], [(0.0, 3.0)], description="nothing: phantom stops only")


#: The pole field: its width between the walls' faces, where it starts and ends (m, forward of the
#: start), the goal's distance, the poles' radius, the grid their centres lie on, and the
#: narrowest gap between two poles (or a pole and a wall): a little over the rover's width.
POLE_FIELD_WIDTH, POLE_FIELD_Y, POLE_GOAL_Y = 3.6, (1.0, 7.0), 8.0
POLE_RADIUS, POLE_GRID, POLE_MIN_GAP = 0.06, 0.12, 0.42


def poles(rng) -> WorldCase:
    """BARN-style: thin poles at random points of a grid across the whole width between two
    walls, none nearer another (or a wall) than ``POLE_MIN_GAP`` surface to surface, so some way
    through always exists; the density varies from seed to seed."""
    half = POLE_FIELD_WIDTH / 2
    reach = half - POLE_RADIUS - POLE_MIN_GAP  # keeps the gap to the walls' faces too
    xs = np.arange(-math.floor(reach / POLE_GRID), math.floor(reach / POLE_GRID) + 1) * POLE_GRID
    ys = np.arange(math.ceil(POLE_FIELD_Y[0] / POLE_GRID), math.floor(POLE_FIELD_Y[1] / POLE_GRID) + 1) * POLE_GRID
    spacing = 2 * POLE_RADIUS + POLE_MIN_GAP
    centres: list[tuple[float, float]] = []
    for _ in range(int(rng.integers(60, 400))):
        x, y = float(rng.choice(xs)), float(rng.choice(ys))
        if all(math.hypot(x - a, y - b) >= spacing - 1e-9 for a, b in centres):
            centres.append((x, y))
    wall_x = half + 0.05  # the walls' centre lines: 0.10 m thick, faces at +-half
    obs = [wall(-wall_x, -0.6, -wall_x, POLE_GOAL_Y + 0.6), wall(wall_x, -0.6, wall_x, POLE_GOAL_Y + 0.6)]
    obs += [cyl(x, y, POLE_RADIUS, 0.8) for x, y in centres]
    return WorldCase("poles", obs, [(0.0, POLE_GOAL_Y)],
                     description=f"{len(centres)} poles of {POLE_RADIUS:g} m radius, gaps of {POLE_MIN_GAP:g} m at least")


KINDS: dict[str, Callable] = {f.__name__: f for f in (
    gap, corridor_box, wall_door, l_corridor, u_trap, cylinders, box_past_turn, waypoint_in_box,
    detour_into_box, person_stops, person_head_on, narrow_corridor, slalom, thesis_box, empty_floor, poles)}


def make(kind: str, seed: int) -> WorldCase:
    return KINDS[kind](np.random.default_rng([seed, list(KINDS).index(kind)]))


# ---------------------------------------------------------------------------------- scoring
def _occupancy(obstacles: list[dict], x0: float, y0: float, nx: int, ny: int, res: float, inflate: float) -> np.ndarray:
    xs = x0 + (np.arange(nx) + 0.5) * res
    ys = y0 + (np.arange(ny) + 0.5) * res
    X, Y = np.meshgrid(xs, ys)
    occ = np.zeros((ny, nx), dtype=bool)
    for o in obstacles:
        if o.get("motion") or o.get("base", 0.0) > 0.30:
            continue  # people move; a table top is passed under
        cx, cy = o["center"]
        if o["type"] == "cylinder":
            occ |= np.hypot(X - cx, Y - cy) <= o["radius"] + inflate
        else:
            h = math.radians(o.get("yaw", 0.0))
            c, s = math.cos(h), math.sin(h)
            dx, dy = X - cx, Y - cy
            lx, ly = dx * c - dy * s, dx * s + dy * c
            ex = np.maximum(np.abs(lx) - o["size"][0] / 2, 0)
            ey = np.maximum(np.abs(ly) - o["size"][1] / 2, 0)
            occ |= np.hypot(ex, ey) <= inflate
    return occ


def shortest_path(case: WorldCase, res: float = 0.03, inflate: float = ROVER_HALF_WIDTH) -> float | None:
    """Length (m) of the shortest free way along the route (unreachable waypoints left out),
    obstacles inflated by ``inflate`` (half the rover's width); None if there is none."""
    pts = [case.start[:2]] + [w for i, w in enumerate(case.route) if i not in case.unreachable]
    xs = [p[0] for p in pts] + [c for o in case.obstacles for c in (o["center"][0],)]
    ys = [p[1] for p in pts] + [o["center"][1] for o in case.obstacles]
    x0, y0 = min(xs) - 1.5, min(ys) - 1.5
    nx, ny = int((max(xs) + 1.5 - x0) / res) + 1, int((max(ys) + 1.5 - y0) / res) + 1
    occ = _occupancy(case.obstacles, x0, y0, nx, ny, res, inflate)
    total = 0.0
    for a, b in zip(pts, pts[1:]):
        d = _dijkstra(occ, (int((a[1] - y0) / res), int((a[0] - x0) / res)), (int((b[1] - y0) / res), int((b[0] - x0) / res)))
        if d is None:
            return None
        total += d * res
    return total


def _dijkstra(occ: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> float | None:
    h, w = occ.shape
    free = (~occ).ravel().tolist()
    si, gi = s[0] * w + s[1], g[0] * w + g[1]
    free[si] = free[gi] = True
    dist = {si: 0.0}
    heap = [(math.hypot(s[0] - g[0], s[1] - g[1]), 0.0, si)]
    r2 = math.sqrt(2)
    steps = ((-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0), (-1, -1, r2), (-1, 1, r2), (1, -1, r2), (1, 1, r2))
    gy, gx = g
    done = set()
    while heap:
        f, d, i = heapq.heappop(heap)
        if i == gi:
            return d
        if i in done:
            continue
        done.add(i)
        iy, ix = divmod(i, w)
        for dy, dx, c in steps:
            ny, nx = iy + dy, ix + dx
            if 0 <= ny < h and 0 <= nx < w:
                j = ny * w + nx
                if free[j] and j not in done:
                    nd = d + c
                    if nd < dist.get(j, math.inf):
                        dist[j] = nd
                        heapq.heappush(heap, (nd + math.hypot(ny - gy, nx - gx), nd, j))
    return None


def barn_score(arrived: bool, t: float, t_opt: float) -> float:
    """arrived x t_opt / clip(t, 2 t_opt, 8 t_opt): best 0.5 for a stop-and-go rover at 0.1 m/s."""
    if not arrived or t_opt <= 0:
        return 0.0
    return t_opt / min(max(t, 2 * t_opt), 8 * t_opt)
