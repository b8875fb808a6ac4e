"""The depth renderer against geometry worked out by hand, and the mount it renders from."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aroa_bt.drivers.rover import Pose
from aroa_bt.drivers.sim import render as render_mod
from aroa_bt.drivers.sim.render import DepthRenderer, Speckle
from aroa_bt.drivers.sim.world import World
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR as K
from aroa_bt.perception.geometry import Mount

MOUNT = Mount.from_params(Params())  # x -0.03, forward -0.10, 0.25 m high, level


def _renderer(mount: Mount = MOUNT, seed: int = 0) -> DepthRenderer:
    return DepthRenderer(mount, np.random.default_rng(seed))


def _placed(*obstacles, t: float = 0.0):
    w = World.from_mapping({"obstacles": list(obstacles)})
    return [(ob, ob.position(t)) for ob in w.obstacles]


def _pixel(x_cam: float, y_cam: float, z_cam: float) -> tuple[int, int]:
    """(row, column) of a camera-frame point, OpenCV convention."""
    return int(round(K.fy * y_cam / z_cam + K.cy)), int(round(K.fx * x_cam / z_cam + K.cx))


# ---------------------------------------------------------------- the mount
def test_mount_level_axes():
    r = Mount().rotation()
    assert r @ [0, 0, 1] == pytest.approx([0, 1, 0])  # camera forward = rover forward
    assert r @ [1, 0, 0] == pytest.approx([1, 0, 0])  # right = right
    assert r @ [0, 1, 0] == pytest.approx([0, 0, -1])  # image down = down
    assert Mount().translation() == pytest.approx([-0.03, -0.10, 0.25])


def test_mount_pitch_looks_down_and_roll_is_clockwise_from_behind():
    p = Mount(pitch=20.0).rotation()
    assert p @ [0, 0, 1] == pytest.approx([0, math.cos(math.radians(20)), -math.sin(math.radians(20))])
    assert np.linalg.det(p) == pytest.approx(1.0)
    r = Mount(roll=10.0).rotation()
    right = r @ [1, 0, 0]
    assert right[2] < 0 and right[0] == pytest.approx(math.cos(math.radians(10)))  # the right side dips
    both = Mount(pitch=20.0, roll=10.0).rotation()
    assert both @ both.T == pytest.approx(np.eye(3))
    # Roll is about the optical axis: the optical axis is the pitched one, whatever the roll.
    assert both @ [0, 0, 1] == pytest.approx(p @ [0, 0, 1])


# ---------------------------------------------------------------- the floor
def test_floor_pixels_match_the_analytic_floor_depth():
    for pitch in (0.0, 15.0):
        mount = Mount(-0.03, -0.10, 0.25, pitch, 0.0)
        rend = _renderer(mount)
        depth = rend.render(Pose(0, 0, 0), [], noisy=False)
        yn = (np.arange(K.height) - K.cy) / K.fy
        p = math.radians(pitch)
        with np.errstate(divide="ignore"):
            analytic = 0.25 / (yn * math.cos(p) + math.sin(p))  # camera z of the floor, per row
        expect = np.where((analytic >= 0.5) & (analytic <= 4.5) & (analytic > 0), analytic, np.nan)
        expect = np.broadcast_to(expect[:, None], depth.shape)
        assert np.array_equal(np.isnan(depth), np.isnan(expect))
        ok = ~np.isnan(depth)
        assert ok.sum() > 10000
        assert np.abs(depth[ok] - expect[ok]).max() < 1e-5


def test_a_rolled_camera_sees_the_floor_nearer_on_its_lower_side():
    roll = 5.0
    rend = _renderer(Mount(-0.03, -0.10, 0.25, 0.0, roll))
    depth = rend.render(Pose(0, 0, 0), [], noisy=False)
    r = math.radians(roll)
    xn = (np.arange(K.width) - K.cx) / K.fx
    yn = (np.arange(K.height) - K.cy) / K.fy
    with np.errstate(divide="ignore"):
        # Rolled clockwise (seen from behind) the image's right side looks lower.
        analytic = 0.25 / (xn[None, :] * math.sin(r) + yn[:, None] * math.cos(r))
    ok = ~np.isnan(depth)
    assert ok.sum() > 10000
    assert np.abs(depth[ok] - analytic[ok]).max() < 1e-5
    row = depth[260]
    assert np.nanmean(row[400:]) < np.nanmean(row[:100])


def test_nothing_beyond_4_5_m_nor_nearer_than_0_5_m():
    rend = _renderer()
    for k in range(rend.bank_size):
        d = rend.render(Pose(0, 0, 0), [], noise_index=k)
        assert np.nanmax(d) <= 4.5 and np.nanmin(d) >= 0.5
    # Above the horizon there is nothing to hit; a box 5 m away is out of range too.
    d = rend.render(Pose(0, 0, 0), _placed({"type": "box", "center": [0, 5.5], "size": [2, 1], "height": 2}))
    assert np.isnan(d[: int(K.cy) - 25]).all()


def test_the_floor_does_not_depend_on_the_pose():
    rend = _renderer()
    a = rend.render(Pose(0, 0, 0), [], noise_index=3)
    b = rend.render(Pose(4.0, -2.0, 123.0), [], noise_index=3)
    assert np.array_equal(a, b, equal_nan=True)


# ---------------------------------------------------------------- obstacles
def test_a_box_straight_ahead_gives_its_camera_depth():
    rend = _renderer()
    # Front face at y = 2.0, the camera sits 0.10 m behind the reference point: camera z = 2.10.
    box = {"type": "box", "center": [0.0, 2.25], "size": [1.0, 0.5], "height": 1.0}
    exact = rend.render(Pose(0, 0, 0), _placed(box), noisy=False)
    noisy = rend.render(Pose(0, 0, 0), _placed(box), noise_index=1)
    # Face pixels: the face spans x in [-0.47, 0.53], heights 0..1 m (camera y 0.25 .. -0.75).
    v0, u0 = _pixel(-0.40, -0.70, 2.1)
    v1, u1 = _pixel(0.45, 0.20, 2.1)
    face = exact[v0:v1, u0:u1]
    assert face.size > 5000
    assert np.abs(face - 2.10).max() < 1e-4
    nf = noisy[v0:v1, u0:u1]
    valid = ~np.isnan(nf)
    assert 0.98 < valid.mean() < 1.0  # dropouts
    sigma = render_mod.NOISE_BASE + render_mod.NOISE_QUAD * 2.1 ** 2
    assert abs(np.median(nf[valid]) - 2.10) < 0.01
    assert np.abs(nf[valid] - 2.10).max() < 6 * sigma
    assert np.std(nf[valid]) == pytest.approx(sigma, rel=0.2)
    # Beside the box: floor, as without it.
    floor = rend.render(Pose(0, 0, 0), [], noisy=False)
    v, u = _pixel(0.9, 0.25, 2.1)  # floor point right of the box, 2.1 m ahead
    assert exact[v, u] == pytest.approx(floor[v, u]) and exact[v, u] == pytest.approx(2.1, abs=0.02)
    # Above the box: nothing.
    v, u = _pixel(0.0, -0.9, 2.1)
    assert np.isnan(exact[v, u])


def test_the_rover_heading_turns_the_view():
    rend = _renderer()
    box = {"type": "box", "center": [2.25, 0.0], "size": [0.5, 1.0], "height": 1.0}  # face at x = 2.0
    d = rend.render(Pose(0, 0, 90.0), _placed(box), noisy=False)
    # Heading 90 (facing +x): the camera is at x = -0.10, so the face is 2.10 ahead; the lever arm
    # -0.03 m (left of the reference point) puts the camera at y = +0.03.
    v, u = _pixel(0.0, 0.0, 2.1)
    assert d[v, u] == pytest.approx(2.10, abs=1e-4)
    v, u = _pixel(-0.45, -0.5, 2.1)  # world y = 0.03 + 0.45 = 0.48 < 0.5: still on the face
    assert d[v, u] == pytest.approx(2.10, abs=1e-4)
    v, u = _pixel(-0.55, -0.5, 2.1)  # world y = 0.58: beyond the face, nothing
    assert np.isnan(d[v, u])


def test_yaw_turns_a_box_clockwise():
    rend = _renderer()
    a = rend.render(Pose(0, 0, 0), _placed({"type": "box", "center": [0.3, 2], "size": [1.0, 0.2], "height": 0.5}),
                    noisy=False)
    b = rend.render(Pose(0, 0, 0), _placed({"type": "box", "center": [0.3, 2], "size": [0.2, 1.0], "height": 0.5,
                                            "yaw": 90}), noisy=False)
    same = np.isnan(a) == np.isnan(b)
    assert same.mean() > 0.999
    both = ~np.isnan(a) & ~np.isnan(b)
    assert np.nanmax(np.abs(a[both] - b[both])) < 1e-3
    # A board turned 30 deg clockwise: its own x axis points right and towards the rover, so its
    # right end is nearer than its left end.
    c = rend.render(Pose(0, 0, 0), _placed({"type": "box", "center": [-0.03, 2], "size": [0.8, 0.05],
                                            "height": 0.5, "yaw": 30}), noisy=False)
    row = c[_pixel(0, 0.1, 2.0)[0]]
    cos, sin = math.cos(math.radians(30)), math.sin(math.radians(30))
    # Its front face relative to the camera: through (x0, z0), along (cos, -sin).
    x0, z0 = -0.025 * sin, 2.10 - 0.025 * cos
    for u in (_pixel(-0.25, 0.1, 2.1)[1], _pixel(0.25, 0.1, 2.1)[1]):
        a = (u - K.cx) / K.fx
        along = (a * z0 - x0) / (cos + a * sin)
        assert row[u] == pytest.approx(z0 - along * sin, abs=2e-3)
    assert row[_pixel(-0.25, 0.1, 2.1)[1]] - row[_pixel(0.25, 0.1, 2.1)[1]] > 0.2


def test_a_cylinder_ahead():
    rend = _renderer()
    d = rend.render(Pose(0, 0, 0), _placed({"type": "cylinder", "center": [-0.03, 2.0], "radius": 0.2,
                                            "height": 1.0}), noisy=False)
    v, u = _pixel(0.0, 0.0, 1.9)
    assert d[v, u] == pytest.approx(1.9, abs=1e-3)  # its front, on the camera's axis
    x = 0.15  # off the axis the surface is farther: z = 2.10 - sqrt(r^2 - x^2) for a ray at x / z
    z = 2.10 - math.sqrt(0.2 ** 2 - x ** 2)
    v, u = _pixel(x, 0.0, z)
    assert d[v, u] == pytest.approx(z, abs=0.01)
    v, u = _pixel(0.0, -0.9, 1.9)  # above its top (1.0 m): nothing
    assert np.isnan(d[v, u])


def test_a_table_top_hides_nothing_below_it():
    rend = _renderer()
    table = {"type": "box", "center": [0.0, 1.8], "size": [1.0, 0.6], "height": 0.05, "base": 0.70}
    d = rend.render(Pose(0, 0, 0), _placed(table), noisy=False)
    floor = rend.render(Pose(0, 0, 0), [], noisy=False)
    v, u = _pixel(0.03, -(0.725 - 0.25), 1.6)  # the table's front edge, 1.6 m from the camera
    assert d[v, u] == pytest.approx(1.6, abs=1e-3)
    v, u = _pixel(0.03, -(0.60 - 0.25), 1.7)  # below the table: its underside, seen from below
    assert d[v, u] > 1.6
    below = slice(int(K.cy) + 1, K.height)
    assert np.array_equal(d[below], floor[below], equal_nan=True)  # nothing below the camera changes


def test_a_wall_partly_behind_the_camera():
    rend = _renderer()
    wall = {"type": "box", "center": [0.5, 0.0], "size": [0.1, 6.0], "height": 1.0}  # from y = -3 to 3
    d = rend.render(Pose(0, 0, 0), _placed(wall), noisy=False)
    # Its left face x = 0.45 is 0.48 m right of the camera; 1.0 m ahead of the camera it is at z = 1.0.
    for z in (0.75, 1.0, 2.0):
        v, u = _pixel(0.48, 0.0, z)
        assert d[v, u] == pytest.approx(z, abs=0.01)
    v, u = _pixel(-0.3, 0.0, 1.0)
    assert np.isnan(d[v, u])


def test_an_obstacle_behind_the_rover_is_not_seen():
    rend = _renderer()
    d = rend.render(Pose(0, 0, 0), _placed({"type": "box", "center": [0.0, -2.0], "size": [1, 1], "height": 1}),
                    noisy=False)
    assert np.array_equal(d, rend.render(Pose(0, 0, 0), [], noisy=False), equal_nan=True)


def test_the_nearer_of_two_obstacles_wins():
    rend = _renderer()
    near = {"type": "box", "center": [0.0, 1.5], "size": [0.2, 0.2], "height": 0.5}
    far = {"type": "box", "center": [0.0, 3.0], "size": [2.0, 0.2], "height": 1.0}
    v, u = _pixel(0.03, 0.0, 1.5)
    for order in ((near, far), (far, near)):
        d = rend.render(Pose(0, 0, 0), _placed(*order), noisy=False)
        assert d[v, u] == pytest.approx(1.5, abs=1e-3)
        vf, uf = _pixel(0.6, 0.0, 3.0)
        assert d[vf, uf] == pytest.approx(3.0, abs=1e-3)


def test_noise_grows_with_distance_and_dropouts_are_about_half_a_percent():
    rend = _renderer(seed=4)
    exact = rend.render(Pose(0, 0, 0), [], noisy=False)
    errs = {}
    drops = []
    for k in range(rend.bank_size):
        d = rend.render(Pose(0, 0, 0), [], noise_index=k)
        inside = ~np.isnan(exact) & (exact > 0.6) & (exact < 4.0)
        drops.append(np.isnan(d[inside]).mean())
        for lo, hi in ((0.9, 1.1), (2.9, 3.1)):
            band = inside & (exact > lo) & (exact < hi) & ~np.isnan(d)
            errs.setdefault(lo, []).append(d[band] - exact[band])
    for lo in errs:
        z = lo + 0.1
        sigma = render_mod.NOISE_BASE + render_mod.NOISE_QUAD * z * z
        assert np.std(np.concatenate(errs[lo])) == pytest.approx(sigma, rel=0.15)
    assert np.mean(drops) == pytest.approx(render_mod.DROPOUT, rel=0.3)


def test_a_speckle_puts_a_few_points_inside_the_region_ahead():
    rend = _renderer()
    clean = rend.render(Pose(0, 0, 0), [], noise_index=2)
    s = Speckle(offset=0.05, forward=1.2, up=0.15)
    d = rend.render(Pose(0, 0, 0), [], noise_index=2, speckle=s)
    changed = ~(np.isclose(d, clean) | (np.isnan(d) & np.isnan(clean)))
    vs, us = np.nonzero(changed)
    assert 1 <= len(vs) <= render_mod.SPECKLE_SIZE ** 2
    # Back to the rover frame: ahead, inside the envelope's width and height.
    z = d[vs, us]
    cam = np.stack([(us - K.cx) * z / K.fx, (vs - K.cy) * z / K.fy, z])
    rover = MOUNT.rotation() @ cam + MOUNT.translation()[:, None]
    assert np.all(np.abs(rover[0] - 0.05) < 0.02)
    assert np.all(np.abs(rover[1] - 1.2) < 0.01)
    assert np.all(np.abs(rover[2] - 0.15) < 0.02)


@pytest.mark.parametrize("pose", [Pose(0, 0, 0), Pose(0.3, 0.5, 35.0), Pose(-0.2, 1.5, -60.0), Pose(0.0, -0.6, 180.0)])
def test_rasterized_box_faces_agree_with_ray_casting(pose):
    scene = _placed(
        {"type": "box", "center": [0.0, 2.0], "size": [0.6, 0.3], "height": 0.5, "yaw": 20},
        {"type": "box", "center": [0.9, 0.0], "size": [0.1, 6.0], "height": 1.0},  # a wall beside, partly behind
        {"type": "box", "center": [-0.5, 3.0], "size": [1.2, 0.6], "height": 0.05, "base": 0.7},  # a table top
        {"type": "box", "center": [-1.0, 1.0], "size": [0.4, 0.4], "height": 0.2, "base": 0.1, "yaw": -40},
        {"type": "cylinder", "center": [0.5, 2.5], "radius": 0.2, "height": 1.7},
    )
    rng = np.random.default_rng(0)
    faces = DepthRenderer(MOUNT, rng, box_method="faces").render(pose, scene, noisy=False)
    slab = DepthRenderer(MOUNT, rng, box_method="slab").render(pose, scene, noisy=False)
    same_nan = np.isnan(faces) == np.isnan(slab)
    both = ~np.isnan(faces) & ~np.isnan(slab)
    close = np.zeros_like(both)
    close[both] = np.abs(faces[both] - slab[both]) < 1e-3
    # They may differ only on the one-pixel fringe of a silhouette.
    agree = (same_nan & ~both) | close
    assert agree.mean() > 0.999
    assert (~np.isnan(slab)).sum() > 20000


def test_obstacles_out_of_view_cost_nothing_and_change_nothing():
    rend = _renderer()
    behind = {"type": "box", "center": [0.0, -2.0], "size": [1, 1], "height": 1}
    aside = {"type": "box", "center": [-3.0, 1.0], "size": [0.5, 0.5], "height": 1}  # 72 deg left of ahead
    above = {"type": "box", "center": [0.0, 1.0], "size": [0.5, 0.5], "height": 0.1, "base": 2.5}
    far = {"type": "cylinder", "center": [0.0, 6.0], "radius": 0.3, "height": 1.7}
    r_wc, c = rend.camera_pose(Pose(0, 0, 0))
    for ob, center in _placed(behind, aside, above, far):
        b, origin, hx, hy = rend._frame_of(ob, center)
        cam = (rend._corners(ob, hx, hy) @ b.T + origin - c) @ r_wc
        assert not rend._in_view(cam)
    near = _placed({"type": "box", "center": [0.5, 1.0], "size": [0.2, 0.2], "height": 0.3})[0]
    b, origin, hx, hy = rend._frame_of(*near)
    assert rend._in_view((rend._corners(near[0], hx, hy) @ b.T + origin - c) @ r_wc)


def test_the_world_culled_at_once_keeps_every_obstacle_the_corners_show():
    """The spheres' cull against the corners' test (``_in_view``) on random crowded worlds from
    random poses, the camera tilted and raised too: nothing it drops is in view, and most of
    what is far or behind is dropped."""
    rng = np.random.default_rng(5)
    dropped = 0
    for k in range(30):
        tilt = float(rng.uniform(-20.0, 20.0))
        rend = DepthRenderer(Mount(height=float(rng.uniform(0.1, 0.6)), pitch=tilt), np.random.default_rng(k))
        obstacles = []
        for _ in range(60):
            center = [float(v) for v in rng.uniform(-7.0, 7.0, 2)]
            base = float(rng.choice([0.0, rng.uniform(0.0, 2.5)]))
            if rng.random() < 0.5:
                obstacles.append({"type": "cylinder", "center": center, "radius": float(rng.uniform(0.02, 0.5)),
                                  "height": float(rng.uniform(0.05, 2.0)), "base": base})
            else:
                obstacles.append({"type": "box", "center": center, "size": [float(v) for v in rng.uniform(0.05, 3.0, 2)],
                                  "height": float(rng.uniform(0.05, 2.0)), "base": base,
                                  "yaw": float(rng.uniform(-180, 180))})
        placed = _placed(*obstacles)
        r_wc, c = rend.camera_pose(Pose(float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-180, 180))))
        kept = {id(ob) for ob, _ in rend._maybe_in_view(placed, r_wc, c)}
        for ob, center in placed:
            b, origin, hx, hy = rend._frame_of(ob, center)
            seen = rend._in_view((rend._corners(ob, hx, hy) @ b.T + origin - c) @ r_wc)
            assert id(ob) in kept or not seen, (k, ob)
        dropped += len(placed) - len(kept)
    assert dropped > 0.5 * 30 * 60

def test_cylinders_rectangles_at_once_are_each_ones_own():
    """The rectangles of all the cylinders in view worked out at once are each one's own test and
    rectangle (``_in_view``, ``_rect``), on random fields round the camera: near it, straddling
    its near plane, behind it and beyond its range, the camera tilted and raised."""
    rng = np.random.default_rng(9)
    clipped = seen = 0
    for k in range(40):
        rend = DepthRenderer(Mount(height=float(rng.uniform(0.1, 0.6)), pitch=float(rng.uniform(-20, 20))),
                             np.random.default_rng(k))
        placed = _placed(*[{"type": "cylinder", "center": [float(v) for v in rng.uniform(-1.5, 1.5, 2) * rng.choice([0.3, 3.0])],
                            "radius": float(rng.uniform(0.02, 0.5)), "height": float(rng.uniform(0.05, 2.0)),
                            "base": float(rng.choice([0.0, rng.uniform(0.0, 1.0)]))} for _ in range(25)])
        r_wc, c = rend.camera_pose(Pose(0.0, 0.0, float(rng.uniform(-180, 180))))
        for (ob, center), rect in zip(placed, rend._cylinder_rects(placed, r_wc, c)):
            b, origin, hx, hy = rend._frame_of(ob, center)
            cam = (rend._corners(ob, hx, hy) @ b.T + origin - c) @ r_wc
            assert rect == (rend._rect(cam) if rend._in_view(cam) else None), (k, ob)
            seen += rect is not None
            clipped += rect is not None and cam[:, 2].min() < render_mod._Z_NEAR
    assert seen > 200 and clipped > 10, (seen, clipped)


def test_faces_and_ray_casting_agree_on_random_scenes_even_with_the_camera_touching_a_box():
    rng = np.random.default_rng(1)
    faces = DepthRenderer(MOUNT, np.random.default_rng(0), box_method="faces")
    slab = DepthRenderer(MOUNT, np.random.default_rng(0), box_method="slab")
    worst = 0.0
    for _ in range(60):
        obs = [{"type": "box", "center": [float(rng.uniform(-2, 2)), float(rng.uniform(-1, 4))],
                "size": [float(rng.uniform(0.02, 2)), float(rng.uniform(0.02, 2))],
                "height": float(rng.uniform(0.02, 1.5)), "base": float(rng.choice([0.0, rng.uniform(0, 1)])),
                "yaw": float(rng.uniform(-180, 180))} for _ in range(int(rng.integers(1, 5)))]
        pose = Pose(0.0, 0.0, float(rng.uniform(-30, 30)))
        scene = _placed(*obs)
        f, s = faces.render(pose, scene, noisy=False), slab.render(pose, scene, noisy=False)
        agree = (np.isnan(f) & np.isnan(s)) | (np.abs(f - s) < 1e-3)
        worst = max(worst, 1.0 - agree.mean())
    assert worst < 0.005


def test_a_surface_just_beyond_the_range_never_shows_one_just_inside_does():
    rend = _renderer()
    for z, valid in ((4.52, False), (4.40, True)):
        wall = {"type": "box", "center": [0.0, z - 0.10 + 0.5], "size": [6.0, 1.0], "height": 2.0}
        v0, u0 = _pixel(-0.5, -0.6, z)
        v1, u1 = _pixel(0.5, 0.2, z)
        for k in range(rend.bank_size):
            face = rend.render(Pose(0, 0, 0), _placed(wall), noise_index=k)[v0:v1, u0:u1]
            if valid:
                assert np.isnan(face).mean() < 0.05  # dropouts and the odd noisy pixel past 4.5 m
            else:
                assert np.isnan(face).all()


def test_a_camera_model_with_distortion_is_refused():
    """The renderer projects with the pinhole model only, while the Detector undistorts: a
    distorted model would give frames the Detector reads at the wrong place."""
    from aroa_bt.perception.camera_model import CameraModel

    distorted = CameraModel(K.width, K.height, K.fx, K.fy, K.cx, K.cy, (0.09, -0.27, 0.001, -0.002, 0.09))
    with pytest.raises(ValueError, match="distortion"):
        DepthRenderer(MOUNT, np.random.default_rng(0), distorted)
    zeros = CameraModel(K.width, K.height, K.fx, K.fy, K.cx, K.cy, (0.0,) * 5)
    DepthRenderer(MOUNT, np.random.default_rng(0), zeros)  # all-zero coefficients are no distortion


@pytest.mark.parametrize("method", ["faces", "slab"])
def test_a_frame_with_no_obstacle_in_view_copies_no_z_buffer(method):
    """Most frames see no obstacle: then the renderer does not copy the full floor image."""
    copies = []

    class Counting(np.ndarray):
        def copy(self, *args, **kwargs):
            copies.append(self.shape)
            return super().copy(*args, **kwargs)

    rend = DepthRenderer(MOUNT, np.random.default_rng(0), box_method=method)
    plain = rend.render(Pose(0, 0, 0), [])
    rend.floor = rend.floor.view(Counting)
    behind = _placed({"type": "box", "center": [0.0, -2.0], "size": [0.5, 0.5], "height": 0.5},
                     {"type": "cylinder", "center": [3.0, -1.0], "radius": 0.2, "height": 1.0})
    np.testing.assert_array_equal(rend.render(Pose(0, 0, 0), behind), plain)
    assert copies == []
    ahead = _placed({"type": "box", "center": [0.0, 2.0], "size": [0.5, 0.5], "height": 0.5})
    d = rend.render(Pose(0, 0, 0), ahead)
    assert copies and np.nanmin(d) < 2.0  # an obstacle in view is still drawn


def test_obstacles_apart_render_as_each_alone():
    """The z-buffer holds only the rectangle the obstacles drew in, grown for each: obstacles in
    different parts of the image (or one inside the other's rectangle) render as each alone."""
    rend = _renderer()
    left = {"type": "box", "center": [-0.8, 2.0], "size": [0.3, 0.3], "height": 0.4}
    right = {"type": "cylinder", "center": [0.9, 2.5], "radius": 0.15, "height": 0.8}
    behind = {"type": "box", "center": [-0.8, 3.5], "size": [1.5, 0.2], "height": 1.2}
    for order in ((left, right, behind), (behind, right, left), (right, behind, left)):
        for noisy in (False, True):
            both = rend.render(Pose(0.1, 0, 3.0), _placed(*order), noise_index=1, noisy=noisy)
            alone = [rend.render(Pose(0.1, 0, 3.0), _placed(ob), noise_index=1, noisy=noisy) for ob in order]
            floor = rend.render(Pose(0.1, 0, 3.0), [], noise_index=1, noisy=noisy)
            # Each pixel is the floor's unless an obstacle alone changed it; then that obstacle's, or
            # where several did (one hides another), the nearest of them.
            changed = np.stack([~((a == floor) | (np.isnan(a) & np.isnan(floor))) for a in alone])
            count = changed.sum(axis=0)
            assert (count == 1).sum() > 3000 and (count > 1).sum() > 100
            same = lambda x, y: np.array_equal(x, y, equal_nan=True)  # noqa: E731
            assert same(both[count == 0], floor[count == 0])
            for a, c in zip(alone, changed):
                assert same(both[c & (count == 1)], a[c & (count == 1)])
            if not noisy:
                near = np.min(np.where(changed, np.stack(alone), np.inf), axis=0)
                known = (count > 1) & np.isfinite(near)
                assert same(both[known], near[known])


def test_frames_are_read_only_and_one_with_nothing_drawn_is_the_bank_frame():
    rend = _renderer()
    empty = rend.render(Pose(0, 0, 0), [], noise_index=3)
    assert not empty.flags.writeable and np.shares_memory(empty, rend.noisy_floor[3])
    behind = rend.render(Pose(0, 0, 0), _placed({"type": "box", "center": [0.0, -2.0], "size": [1, 1], "height": 1}),
                         noise_index=3)
    assert np.shares_memory(behind, rend.noisy_floor)  # out of view: nothing drawn either
    boxed = rend.render(Pose(0, 0, 0), _placed({"type": "box", "center": [0.0, 2.0], "size": [0.5, 0.3],
                                                "height": 0.5}), noise_index=3)
    speck = rend.render(Pose(0, 0, 0), [], noise_index=3, speckle=Speckle(0.0, 1.0, 0.15))
    for d in (boxed, speck):
        assert not d.flags.writeable and not np.shares_memory(d, rend.noisy_floor)
        assert not np.array_equal(d, empty, equal_nan=True)
    with pytest.raises(ValueError):
        empty[0, 0] = 1.0  # the bank stays as it was
    assert rend.render(Pose(0, 0, 0), [], noisy=False).flags.writeable  # the exact depths are the test's
