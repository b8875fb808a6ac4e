"""Speed of the simulator's Kinect v2 renderer and of a whole simulated run, measured in this run.

    .venv/bin/python bench/bench_render.py [--reps N] [--seconds S]

Prints the median time per 512 x 424 frame of:
  * ``bank``: the simulator's renderer (precomputed floor and noise bank, the faces of boxes
    rasterized, cylinders ray-cast only inside their projected rectangles);
  * ``slab boxes``: the same with boxes ray-cast (slab test) inside their rectangles;
  * ``fresh noise``: the same, with the noise and dropouts drawn fresh each frame
    (217k normals per frame), the baseline for the noise bank;
  * ``full frame``: fresh noise and every pixel ray-cast against every obstacle (no rectangles,
    slab test for boxes);
and then the simulated seconds per wall second of a ``--seconds`` long simulation (default 60)
with the rover driving forward towards a box while every frame is rendered at 30 fps (no
detection), next to the same run without reading the camera.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from aroa_bt.core.clock import ManualClock
from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.drivers.sim.render import DROPOUT, NOISE_BASE, NOISE_QUAD, DepthRenderer
from aroa_bt.drivers.sim.simulation import Simulation
from aroa_bt.drivers.sim.world import World
from aroa_bt.core.params import Params
from aroa_bt.perception.geometry import Mount

WORLD = World.from_mapping({"obstacles": [
    {"type": "box", "center": [0.0, 5.0], "size": [0.6, 0.3], "height": 0.5},
    {"type": "cylinder", "center": [0.8, 3.0], "radius": 0.2, "height": 1.7},
    {"type": "box", "center": [-1.0, 2.5], "size": [0.3, 0.3], "height": 0.4, "yaw": 30},
    {"type": "box", "center": [0.0, 4.0], "size": [1.2, 0.6], "height": 0.05, "base": 0.7},
]})
#: Poses along the approach: the box ahead grows from 4.5 m to 0.6 m away.
POSES = [Pose(0.02 * np.sin(i), 0.6 + 0.4 * i, 2.0 * np.sin(0.7 * i)) for i in range(10)]


class FullFrameRenderer(DepthRenderer):
    """Ray-casts every pixel against every obstacle in front of the camera."""

    def _rect(self, cam):
        if cam[:, 2].max() < 0.02:
            return None
        return 0, self.model.height, 0, self.model.width


def fresh_noise(rend: DepthRenderer, rng: np.random.Generator):
    def render(pose, placed):
        d = rend.render(pose, placed, noisy=False)
        d = d + (NOISE_BASE + NOISE_QUAD * d * d) * rng.standard_normal(d.shape, dtype=np.float32)
        d[rng.random(d.shape, dtype=np.float32) < DROPOUT] = np.nan
        return d
    return render


def time_renderers(reps: int) -> dict[str, float]:
    mount = Mount.from_params(Params())
    bank = DepthRenderer(mount, np.random.default_rng(0))
    slab = DepthRenderer(mount, np.random.default_rng(0), box_method="slab")
    full = FullFrameRenderer(mount, np.random.default_rng(0), box_method="slab")
    rng = np.random.default_rng(1)
    placed = [(ob, ob.position(0.0)) for ob in WORLD.obstacles]
    fns = {
        "bank": lambda pose, k: bank.render(pose, placed, noise_index=k),
        "slab boxes": lambda pose, k: slab.render(pose, placed, noise_index=k),
        "fresh noise": (lambda f: lambda pose, k: f(pose, placed))(fresh_noise(bank, rng)),
        "full frame": (lambda f: lambda pose, k: f(pose, placed))(fresh_noise(full, rng)),
    }
    times: dict[str, list[float]] = {name: [] for name in fns}
    for r in range(reps):
        for i, pose in enumerate(POSES):
            for name, fn in fns.items():  # interleaved, so load changes hit all alike
                t = time.perf_counter()
                fn(pose, r + i)
                times[name].append(time.perf_counter() - t)
    return {name: statistics.median(ts) * 1e3 for name, ts in times.items()}


ROOM = World.from_mapping({"obstacles": [
    {"type": "box", "center": [0.0, 7.0], "size": [0.6, 0.3], "height": 0.5},
    {"type": "box", "center": [-0.8, 3.0], "size": [0.1, 8.0], "height": 1.0},
    {"type": "box", "center": [0.8, 3.0], "size": [0.1, 8.0], "height": 1.0},
]})


def sim_rate(seconds: float, read_frames: bool, world: World) -> tuple[float, int, float]:
    """(sim s per wall s, frames rendered, true y at the end) of a forward run towards a box."""
    clock = ManualClock()
    sim = Simulation(world, clock, Params(), seed=1, start=Pose(0.0, 0.0, 0.0))
    sim.rover.send(Command.FORWARD)
    steps = int(round(seconds * 30))
    t = time.perf_counter()
    for i in range(steps):
        clock.advance(1.0 / 30.0)
        if read_frames:
            sim.camera.latest()
        if i % 15 == 0:
            sim.rover.send(Command.FORWARD)  # as the executive re-sends every 0.5 s
    wall = time.perf_counter() - t
    return seconds / wall, sim.camera.rendered, sim.true_pose.y


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reps", type=int, default=20, help="passes over the 10 poses (default 20)")
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the simulated run (default 60)")
    args = ap.parse_args()
    ms = time_renderers(args.reps)
    base = ms["bank"]
    print(f"render, median per 512x424 frame over {args.reps * len(POSES)} frames, 4 obstacles:")
    for name, v in ms.items():
        print(f"  {name:12s} {v:7.2f} ms   x{v / base:5.1f} of bank")
    box = World(ROOM.obstacles[:1])
    for world, where in ((box, "towards a box"), (ROOM, "down a corridor (walls 0.8 m each side) to a box")):
        for read in (True, False):
            rate, rendered, y = sim_rate(args.seconds, read, world)
            what = "rendering every frame (30 fps)" if read else "frames taken, never read"
            print(f"simulation {args.seconds:g} s forward {where}, {what}: "
                  f"{rate:6.1f} sim s per wall s ({rendered} frames rendered, rover at y = {y:.2f} m)")


if __name__ == "__main__":
    main()
