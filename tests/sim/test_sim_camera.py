"""The simulated Kinect's own flaws and its health: flying pixels at depth edges, noise that a world
scales, the range from the parameters, false positives, and the shared health judgement."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from aroa_bt.drivers.rover import Pose
from aroa_bt.drivers.sim import render as render_mod
from aroa_bt.drivers.sim.render import DepthRenderer
from aroa_bt.drivers.sim.settings import FALSE_POSITIVE_RATE
from aroa_bt.drivers.sim.world import World
from aroa_bt.core.params import Params
from aroa_bt.perception.geometry import Mount

from simkit import make_sim, run_for

MOUNT = Mount.from_params(Params())
BOX = {"type": "box", "center": [0.0, 1.6], "size": [0.4, 0.2], "height": 0.6}  # face at 1.6 m from the camera


def _placed(*obstacles):
    w = World.from_mapping({"obstacles": list(obstacles)})
    return [(ob, ob.position(0.0)) for ob in w.obstacles]


def test_flying_pixels_mix_depths_along_the_edges_only():
    plain = DepthRenderer(MOUNT, np.random.default_rng(3))
    flying = DepthRenderer(MOUNT, np.random.default_rng(3), flying_pixels=True)
    exact = plain.render(Pose(0, 0, 0), _placed(BOX), noisy=False)
    box = np.abs(exact - 1.6) < 1e-3  # the box's face
    a = plain.render(Pose(0, 0, 0), _placed(BOX), noise_index=2)
    b = flying.render(Pose(0, 0, 0), _placed(BOX), noise_index=2)
    changed = ~((a == b) | (np.isnan(a) & np.isnan(b)))
    assert changed.sum() > 100
    # Only next to the silhouette, outside it, and between the box and what lies behind.
    beside = cv2.dilate(box.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~box
    assert not (changed & ~beside).any()
    mixed = b[changed & ~np.isnan(b)]
    sigma = render_mod.NOISE_BASE + render_mod.NOISE_QUAD * 4.5 ** 2
    assert mixed.min() > 1.6 - 4 * sigma and mixed.max() < flying.max_range + 1e-6
    assert (mixed > 1.7).mean() > 0.3  # spread out behind the edge, not stuck to it
    # About FLY_PROB of the pixels along the edge fly (edges against the floor, the top, the sides).
    edge = beside & (np.isnan(exact) | (exact > 1.6 + render_mod.FLY_JUMP + render_mod.FLY_JUMP_REL * 1.6))
    assert changed.sum() / edge.sum() == pytest.approx(render_mod.FLY_PROB, abs=0.15)
    # A frame with nothing in view has no edges to fly: the same as without.
    assert np.array_equal(plain.render(Pose(0, 0, 0), [], noise_index=2),
                          flying.render(Pose(0, 0, 0), [], noise_index=2), equal_nan=True)


def test_flying_pixels_are_on_by_default_and_a_world_switches_them_off():
    sim, _ = make_sim([BOX])
    assert sim.camera.renderer.flying_pixels
    off, _ = make_sim([BOX], sensors={"flying_pixels": False})
    assert not off.camera.renderer.flying_pixels and off.camera.renderer.mix is None


def test_a_world_scales_the_depth_noise_which_grows_with_distance():
    spreads = {}
    for scale in (0.0, 1.0, 2.0):
        rend = DepthRenderer(MOUNT, np.random.default_rng(4), depth_noise=scale)
        exact = rend.render(Pose(0, 0, 0), [], noisy=False)
        for lo in (0.9, 2.9):
            errs = []
            for k in range(rend.bank_size):
                d = rend.render(Pose(0, 0, 0), [], noise_index=k)
                band = (exact > lo) & (exact < lo + 0.2) & ~np.isnan(d)
                errs.append(d[band] - exact[band])
            spreads[scale, lo] = float(np.std(np.concatenate(errs)))
    assert spreads[0.0, 0.9] == 0.0 and spreads[0.0, 2.9] == 0.0
    for lo in (0.9, 2.9):
        z = lo + 0.1
        assert spreads[1.0, lo] == pytest.approx(render_mod.NOISE_BASE + render_mod.NOISE_QUAD * z * z, rel=0.15)
        assert spreads[2.0, lo] == pytest.approx(2 * spreads[1.0, lo], rel=0.05)
    assert spreads[1.0, 2.9] > 3 * spreads[1.0, 0.9]
    sim, _ = make_sim(sensors={"depth_noise": 2.0})
    assert sim.camera.renderer.noise_quad == 2 * render_mod.NOISE_QUAD


def test_the_range_comes_from_the_parameters():
    rend = DepthRenderer(MOUNT, np.random.default_rng(5))
    assert (rend.min_range, rend.max_range) == (Params().min_range, Params().max_range)
    sim, clock = make_sim([BOX], params=Params(min_range=1.0, max_range=3.0))
    run_for(clock, 0.1)
    d = sim.camera.latest().depth
    valid = d[~np.isnan(d)]
    assert valid.min() >= 1.0 and valid.max() <= 3.0
    assert (np.abs(valid - 1.6) < 0.05).sum() > 1000  # the box is still there


def test_false_positives_by_default_in_at_least_the_thesis_share_of_frames_and_world_settable():
    assert FALSE_POSITIVE_RATE >= 0.012
    sim, clock = make_sim(seed=6)
    assert sim.camera.false_positive_rate == FALSE_POSITIVE_RATE
    run_for(clock, 200.0, dt=0.5)  # 6000 frames, none rendered
    assert len(sim.camera.false_positives) / sim.camera.frames == pytest.approx(FALSE_POSITIVE_RATE, rel=0.3)
    none, clock = make_sim(seed=6, sensors={"false_positive_rate": 0.0})
    run_for(clock, 50.0, dt=0.5)
    assert none.camera.false_positives == []
    many, clock = make_sim(seed=6, sensors={"false_positive_rate": 0.5})
    run_for(clock, 50.0, dt=0.5)
    assert len(many.camera.false_positives) / many.camera.frames == pytest.approx(0.5, abs=0.05)


# ---------------------------------------------------------------- health: the shared judgement
def test_a_blind_frame_is_judged_as_having_no_valid_depth():
    sim, clock = make_sim(faults={"camera_blind": {"start": 1.0, "duration": 1.0}})
    run_for(clock, 0.5)
    assert sim.camera.health().ok
    run_for(clock, 1.0)
    h = sim.camera.health()
    assert not h.ok and h.reason == f"frame {sim.camera.latest().seq} has no valid depth"
    run_for(clock, 1.0)
    assert sim.camera.health().ok


def test_a_camera_that_stops_delivering_is_judged_stalled_on_the_clock():
    sim, clock = make_sim(faults={"camera_drop": {"rate": 1.0, "start": 1.0}})
    run_for(clock, 1.0 + Params().camera_timeout - 0.1)
    assert sim.camera.health().ok
    run_for(clock, 0.2)
    h = sim.camera.health()
    assert not h.ok and h.reason.startswith("no new frame for") and f"timeout {Params().camera_timeout:g} s" in h.reason


def test_a_closed_camera_says_so():
    sim, clock = make_sim()
    sim.camera.close()
    h = sim.camera.health()
    assert not h.ok and h.reason == "camera closed"


def test_a_view_filled_by_something_too_near_has_no_valid_depth():
    wall = {"type": "box", "center": [0.0, 0.35], "size": [6.0, 0.2], "height": 2.0}  # 0.15 m before the lens
    sim, clock = make_sim([wall], sensors={"false_positive_rate": 0.0})
    run_for(clock, 0.1)
    h = sim.camera.health()
    assert not h.ok and h.reason.endswith("has no valid depth")
