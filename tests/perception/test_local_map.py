"""The local obstacle map, built from the simulator's depth frames, the IR rangers and time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aroa_bt.drivers.rover import Pose
from aroa_bt.drivers.sim.render import DepthRenderer, Speckle
from aroa_bt.drivers.sim.world import Box, Cylinder
from aroa_bt.core.frames import advance, mission_to_rover
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR
from aroa_bt.perception.detector import Detector
from aroa_bt.perception.footprint import corridor_nearest
from aroa_bt.perception.geometry import Mount
from aroa_bt.perception.local_map import UNKNOWN, LocalMap

PARAMS = Params()
MOUNT = Mount.from_params(PARAMS)
FRAME = 1.0 / 30.0
NAN2 = (math.nan, math.nan)


@pytest.fixture(scope="module")
def det() -> Detector:
    return Detector.from_params(KINECT2_IR, PARAMS)


@pytest.fixture(scope="module")
def renderer() -> DepthRenderer:
    return DepthRenderer(MOUNT, np.random.default_rng(4))


class Feed:
    """Frames of the simulator's camera into a map, one per 1/30 s."""

    def __init__(self, det, renderer, params: Params = PARAMS) -> None:
        self.det, self.r = det, renderer
        self.map = LocalMap(params)
        self.seq = 0
        self.t = 0.0

    def frame(self, pose: Pose, obstacles=(), speckle=None, ir=()) -> None:
        self.seq += 1
        self.t += FRAME
        d = self.r.render(pose, [(o, o.center) for o in obstacles], noise_index=self.seq, speckle=speckle)
        self.map.update(pose, self.det.scan(d, self.t, self.seq), ir, self.t)

    def occupied_points(self) -> np.ndarray:
        iy, ix = np.nonzero(self.map.occupied())
        return np.array([self.map.center_of(a, b) for a, b in zip(iy, ix)]).reshape(-1, 2)


def _cell_state(m: LocalMap, x: float, y: float) -> float:
    c = m.cell_of(x, y)
    assert c is not None
    return float(m.logodds[c])


def test_geometry_of_cells():
    m = LocalMap(PARAMS)
    m.update(Pose(1.03, -2.0, 0.0), None, (), 0.0)
    n = round(PARAMS.map_size / PARAMS.map_resolution)
    assert m.shape == (n, n) and m.resolution == PARAMS.map_resolution
    iy, ix = m.cell_of(1.03, -2.0)
    assert (iy, ix) == (n // 2, n // 2)  # the rover in the centre cell
    x, y = m.center_of(iy, ix)
    assert abs(x - 1.03) <= m.resolution / 2 and abs(y + 2.0) <= m.resolution / 2
    ox, oy = m.origin
    assert x == pytest.approx(ox + (ix + 0.5) * m.resolution) and y == pytest.approx(oy + (iy + 0.5) * m.resolution)
    assert m.cell_of(ox - 0.001, y) is None and m.cell_of(x, oy + n * m.resolution + 0.001) is None
    assert not m.occupied().any() and not m.free().any()  # unknown is not free


@pytest.mark.parametrize("heading", [0.0, 37.0, -120.0])
def test_static_box_becomes_occupied_at_its_cells(det, renderer, heading):
    pose = Pose(0.5, 0.2, heading)
    # A box 1.2 m ahead of the reference point, across the heading.
    cx, cy = advance(pose.x, pose.y, heading, 1.2 + 0.1)
    box = Box(center=(cx, cy), height=0.4, size=(0.5, 0.2), yaw=heading)
    f = Feed(det, renderer)
    f.frame(pose, [box])
    assert not f.map.occupied().any()  # one frame is never enough
    for _ in range(4):
        f.frame(pose, [box])
    pts = f.occupied_points()
    assert len(pts) >= 8
    # In the rover frame every occupied cell lies on the box's near face (1.2 m ahead, 0.5 m wide).
    fwd, lat = mission_to_rover(pts[:, 0], pts[:, 1], pose.x, pose.y, heading)
    res = PARAMS.map_resolution
    assert np.all(np.abs(fwd - 1.2) <= res * 1.5)
    assert np.all(np.abs(lat) <= 0.25 + res)
    assert lat.max() - lat.min() >= 0.5 - 3 * res  # the whole face
    ahead = corridor_nearest(f.map, pose, 0.22, 3.0, seen_only=True)
    assert ahead is not None and ahead[0] == pytest.approx(1.2, abs=res * 1.5)
    assert corridor_nearest(f.map, pose, 0.22, 1.0, seen_only=True) is None  # beyond the corridor
    # The floor between the rover and the box is free; behind the box unknown.
    assert f.map.free()[f.map.cell_of(*advance(pose.x, pose.y, heading, 0.9))]
    assert not f.map.free()[f.map.cell_of(*advance(pose.x, pose.y, heading, 1.5))]


def test_single_speckle_frame_never_occupies(det, renderer):
    pose = Pose(0.0, 0.0, 0.0)
    f = Feed(det, renderer)
    for _ in range(3):
        f.frame(pose)
    # A false positive cluster 1.2 m ahead, in one frame only (the envelope sees it).
    speckle = Speckle(offset=0.05, forward=1.2, up=0.2)
    d = renderer.render(pose, [], noise_index=99, speckle=speckle)
    assert det.scan(d).assess(4.5).obstacle
    f.seq += 1
    f.t += FRAME
    before = f.map.logodds.copy()
    f.map.update(pose, det.scan(d, f.t, f.seq), (), f.t)
    assert not f.map.occupied().any()
    rise = f.map.logodds - before
    assert rise.max() >= PARAMS.map_hit - 0.05  # it did leave some evidence, at the speckle
    risen = np.array([f.map.center_of(*c) for c in np.argwhere(rise > 0.5)])
    assert len(risen) and np.all(np.hypot(risen[:, 0] - 0.05, risen[:, 1] - 1.2) <= 0.06)
    for _ in range(3):
        f.frame(pose)
    assert not f.map.occupied().any()
    assert f.map.logodds.max() <= 0  # and the next frames took it away


def test_the_same_scan_is_integrated_once(det, renderer):
    pose = Pose(0.0, 0.0, 0.0)
    box = Box(center=(0.0, 1.5), height=0.4, size=(0.4, 0.2))
    d = renderer.render(pose, [(box, box.center)])
    scan = det.scan(d, 0.0, 7)
    m = LocalMap(PARAMS)
    for _ in range(5):
        m.update(pose, scan, (), 0.0)  # the tree ticks faster than the camera
    assert not m.occupied().any()
    m.update(pose, det.scan(d, FRAME, 8), (), FRAME)
    assert m.occupied().any()


def test_person_who_walks_away_leaves_the_map(det, renderer):
    pose = Pose(0.0, 0.0, 0.0)
    person = Cylinder(center=(0.3, 1.6), height=1.7, radius=0.2)
    f = Feed(det, renderer)
    for _ in range(30):
        f.frame(pose, [person])
    assert f.occupied_points().size
    # In view: the free rays through where the person stood clear it within a few frames.
    for _ in range(6):
        f.frame(pose)
    assert not f.map.occupied().any()

    # Out of view (the camera sees nothing there, e.g. the person stood beside the rover): the
    # evidence fades to unknown within (max - occupied) / decay seconds.
    f = Feed(det, renderer)
    for _ in range(30):
        f.frame(pose, [person])
    assert float(f.map.logodds.max()) == pytest.approx(PARAMS.map_logodds_max)
    stated = (PARAMS.map_logodds_max - PARAMS.map_occupied) / PARAMS.map_decay
    t0 = f.t
    f.map.update(pose, None, (), t0 + 0.9 * stated)
    assert f.map.occupied().any()  # a static obstacle out of view is remembered meanwhile
    f.map.update(pose, None, (), t0 + stated + 1e-3)
    assert not f.map.occupied().any()
    f.map.update(pose, None, (), t0 + max(PARAMS.map_logodds_max, -PARAMS.map_logodds_min) / PARAMS.map_decay + 1.0)
    assert not f.map.free().any() and np.all(f.map.logodds == 0)  # all unknown again


def test_free_rays_clear_but_not_the_blind_zone(det, renderer):
    pose = Pose(0.0, 0.0, 0.0)
    f = Feed(det, renderer)
    for _ in range(3):
        f.frame(pose)
    free = f.map.free()
    m = f.map
    # Ahead, from about the minimum range to the map's edge: free.
    for d in (0.7, 1.0, 2.0):
        assert free[m.cell_of(*advance(0, 0, 0, d))]
    # Nearer than the camera measures: not cleared by the camera (unknown, not free).
    assert not free[m.cell_of(0.0, 0.2)]
    # Behind the rover and outside the field of view: unknown.
    assert not free[m.cell_of(0.0, -1.0)] and not free[m.cell_of(-1.5, 0.3)]


def test_obstacle_seen_while_approaching_stays_when_too_near_to_measure(det, renderer):
    box = Box(center=(0.0, 1.6), height=0.3, size=(0.6, 0.2))
    f = Feed(det, renderer)
    y = 0.0
    while True:  # drive towards it at 0.1 m/s until it is under the camera's minimum range
        pose = Pose(0.0, y, 0.0)
        f.frame(pose, [box])
        if box.center[1] - 0.1 - (y + MOUNT.offset_y) < PARAMS.min_range - 0.1:
            break
        y += 0.1 * FRAME
    scan = det.scan(renderer.render(pose, [(box, box.center)]))
    assert not scan.assess(4.5).obstacle  # the camera no longer sees it...
    for _ in range(5):
        f.frame(pose, [box])
    ahead = corridor_nearest(f.map, pose, 0.22, 1.0, seen_only=True)
    assert ahead is not None and ahead[0] == pytest.approx(1.5 - y, abs=0.06)  # ...the map still does


def test_ir_rangers_cover_the_blind_zone():
    m = LocalMap(PARAMS)
    pose = Pose(0.0, 0.0, 90.0)  # facing +x
    # The right ranger in the mission frame (heading 90: forward is +x, right is -y).
    right_corner = (PARAMS.robot_length / 2, -(PARAMS.robot_width / 2 - PARAMS.ir_inset))
    m.update(pose, None, (0.30, math.nan), 0.0)
    assert not m.occupied().any()
    m.update(pose, None, (0.30, math.nan), 0.0)
    hit = (right_corner[0] + 0.30, right_corner[1])
    assert m.occupied()[m.cell_of(*hit)]
    assert m.occupied().sum() <= 2
    # Along the right beam before the hit, and all along the left beam to 0.80 m: free.
    for _ in range(4):
        m.update(pose, None, (0.30, math.nan), 0.0)
    assert m.free()[m.cell_of(right_corner[0] + 0.2, right_corner[1])]
    assert m.free()[m.cell_of(right_corner[0] + 0.7, -right_corner[1])]
    assert not m.free()[m.cell_of(right_corner[0] + 0.9, -right_corner[1])]
    assert not m.free()[m.cell_of(right_corner[0] + 0.04, -right_corner[1])]  # under its minimum
    ahead = corridor_nearest(m, pose, 0.22, 1.0, seen_only=True)
    assert ahead is not None and ahead[0] == pytest.approx(PARAMS.robot_length / 2 + 0.30, abs=0.04)
    # It leaves: the beam clears the cell.
    for _ in range(12):
        m.update(pose, None, NAN2, 0.0)
    assert not m.occupied().any()


def test_recentring_keeps_world_fixed_cells_in_place(det, renderer):
    pose = Pose(0.0, 0.0, 0.0)
    box = Box(center=(0.4, 1.5), height=0.4, size=(0.3, 0.2))
    f = Feed(det, renderer)
    for _ in range(5):
        f.frame(pose, [box])
    before = {tuple(p) for p in np.round(f.occupied_points(), 6)}
    evidence = _cell_state(f.map, 0.4, 1.41)
    origin = f.map.origin
    # The rover drives 0.9 m forward and 0.3 m right without new frames (same time: no decay).
    moved = Pose(0.3, 0.9, 0.0)
    f.map.update(moved, None, (), f.t)
    assert f.map.origin != origin
    res = PARAMS.map_resolution
    shift = np.subtract(f.map.origin, origin) / res
    np.testing.assert_allclose(shift, np.round(shift), atol=1e-9)  # by whole cells
    cx, cy = f.map.center_of(f.map.shape[0] // 2, f.map.shape[1] // 2)
    assert abs(cx - moved.x) <= res and abs(cy - moved.y) <= res
    after = {tuple(p) for p in np.round(f.occupied_points(), 6)}
    assert after == before
    assert _cell_state(f.map, 0.4, 1.41) == evidence
    # What came in at the new edge is unknown: no evidence wraps around.
    n = f.map.shape[0]
    assert np.all(f.map.logodds[-round(shift[1]):, :] == 0)
    assert np.all(f.map.logodds[:, n - round(shift[0]):] == 0)
    # A jump beyond the map clears it.
    f.map.update(Pose(50.0, 50.0, 0.0), None, (), f.t)
    assert np.all(f.map.logodds == 0)


@pytest.mark.parametrize("seed", range(12))
def test_inflated_is_every_cell_within_the_radius_of_an_occupied_one(seed):
    """Random clusters, at the map's edges too: the same cells as the distance says."""
    rng = np.random.default_rng(seed)
    m = LocalMap(PARAMS)
    m.update(Pose(0.0, 0.0, 0.0), None, (), 0.0)
    n = m.shape[0]
    for _ in range(int(rng.integers(0, 4))):
        y0, x0 = rng.integers(-3, n, size=2)
        m._l[max(0, y0):y0 + int(rng.integers(1, 6)), max(0, x0):x0 + int(rng.integers(1, 6))] = PARAMS.map_logodds_max
    m.changed()
    radius = float(rng.choice([0.04, 0.1, 0.12, 0.25]))
    iy, ix = np.nonzero(m.occupied())
    yy, xx = np.mgrid[:n, :n]
    want = np.zeros((n, n), bool)
    for cy, cx in zip(iy, ix):
        want |= np.hypot(yy - cy, xx - cx) * m.resolution <= radius + 1e-9
    np.testing.assert_array_equal(m.inflated(radius), want)


def test_inflated_is_a_disc():
    m = LocalMap(PARAMS)
    m.update(Pose(0.0, 0.0, 0.0), None, (), 0.0)
    for _ in range(3):
        m.update(Pose(0.0, 0.0, 0.0), None, (0.30, math.nan), 0.0)
    (iy, ix), = zip(*np.nonzero(m.occupied()))
    res = m.resolution
    inf = m.inflated(0.2)
    yy, xx = np.mgrid[:m.shape[0], :m.shape[1]]
    dist = np.hypot(yy - iy, xx - ix) * res
    np.testing.assert_array_equal(inf, dist <= 0.2 + 1e-9)
    np.testing.assert_array_equal(m.inflated(0.0), m.occupied())


def test_snapshot(det, renderer):
    pose = Pose(0.0, 0.0, 0.0)
    box = Box(center=(0.0, 1.5), height=0.4, size=(0.4, 0.2))
    f = Feed(det, renderer)
    for _ in range(8):
        f.frame(pose, [box])
    snap = f.map.snapshot()
    assert snap.grid.dtype == np.uint8 and snap.grid.shape == f.map.shape
    assert snap.origin == f.map.origin and snap.resolution == f.map.resolution and snap.stamp == f.t
    occ, free = f.map.occupied(), f.map.free()
    assert np.all(snap.grid[occ] > UNKNOWN) and np.all(snap.grid[free] < UNKNOWN)
    assert np.all(snap.grid[f.map.logodds == 0] == UNKNOWN)
    assert snap.grid.max() == 255 and snap.grid.min() == 0
    with pytest.raises(ValueError):
        f.map.logodds[0, 0] = 1.0  # read-only


def test_a_camera_hit_outweighs_a_free_ir_beam_in_the_same_frame(det, renderer):
    # A box face 0.75 m ahead, across the right IR beam; the ranger reads nothing (the face is
    # lower than its beam, say): where the camera hits, the hit stands.
    pose = Pose(0.0, 0.0, 0.0)
    box = Box(center=(0.0, 0.85), height=0.3, size=(0.6, 0.2))
    with_ir, without = Feed(det, renderer), Feed(det, renderer)
    for _ in range(2):
        with_ir.frame(pose, [box], ir=NAN2)
        without.frame(pose, [box])
    beam_x = PARAMS.robot_width / 2 - PARAMS.ir_inset
    assert without.map.occupied()[without.map.cell_of(beam_x, 0.74)]
    np.testing.assert_array_equal(with_ir.map.occupied(), without.map.occupied())


def test_solid_goes_on_behind_a_face_as_it_was_seen_not_in_front_of_it():
    """Walls have depth the camera does not see: the unknown cells just behind a face count as
    solid. The unknown cells just in front of it (here nearer than the camera measures) are only
    not yet seen: nothing is assumed there, or a corridor whose floor is still out of view
    would look too narrow to enter."""
    from aroa_bt.testing import ManualClock, ScriptedObstacles
    from aroa_bt.testing.maps import centred_map, wide_face, with_wide

    pose = Pose(0.0, 0.0, 0.0)
    clock = ManualClock()
    obstacles = ScriptedObstacles(clock)
    m = centred_map(PARAMS, pose)
    for _ in range(3):
        clock.advance(FRAME)
        scan = with_wide(obstacles.clear(), wide_face(PARAMS, 0.0, 0, 0.62, -0.2, 0.2, near=0.66))
        m.update(pose, scan, (), clock.now())
    thick = PARAMS.obstacle_thickness
    solid = m.solid(thick)
    face = [m.center_of(int(a), int(b)) for a, b in zip(*np.nonzero(m.occupied()))]
    assert face and all(abs(y - 0.62) <= 0.06 for _, y in face)
    behind, in_front = m.cell_of(0.0, 0.62 + 0.08), m.cell_of(0.0, 0.62 - 0.10)
    free = m.free()
    assert not free[behind] and not m.occupied()[behind] and solid[behind]
    assert not free[in_front] and not m.occupied()[in_front] and not solid[in_front]
    # Beside the face, level with it (no ray went behind there): not solid either.
    beside = m.cell_of(0.33, 0.62)
    assert not m.occupied()[beside] and not solid[beside]


def test_a_free_ir_beam_does_not_clear_what_the_camera_made_solid():
    """A door jamb's corner in a cell the right ranger's beam passes through, beside the corner:
    the beam sees nothing, and the camera saw the jamb there. It stays solid (it was cleared in a
    few ticks, and the rover drove on into the jamb)."""
    from aroa_bt.perception.scan import ObstacleScan
    from aroa_bt.testing.maps import wide_face

    p = PARAMS
    side = p.robot_width / 2 - p.ir_inset  # the right ranger's offset
    m = LocalMap(p)
    pose = Pose(0.0, 0.0, 0.0)
    for seq in (1, 2):
        wide = wide_face(p, 0.0, seq, 0.55, left=side - 0.06, right=side + 0.06)
        m.update(pose, ObstacleScan(0.0, seq, np.zeros(0), np.zeros(0), 1.0, False, wide), NAN2, 0.0)
    cell = m.cell_of(side, 0.54)
    assert m.occupied()[cell]
    for k in range(30):  # a second of free beams, no new frame
        m.update(pose, None, NAN2, k / 30.0)
    assert m.occupied()[cell]
    assert m.solid(p.obstacle_thickness)[m.cell_of(side, 0.58)]  # and the jamb's depth behind it
    # The beam still clears what only a ranger saw (test_ir_rangers_cover_the_blind_zone), and
    # the camera's own free rays clear the jamb when it has gone.
    for seq in range(3, 12):
        wide = wide_face(p, 0.0, seq, None)
        m.update(pose, ObstacleScan(0.0, seq, np.zeros(0), np.zeros(0), 1.0, False, wide), NAN2, 0.0)
    assert not m.occupied()[cell]


def test_the_remembered_map_keeps_the_floor_and_walls_that_faded_and_what_changed_since(det, renderer):
    """What a saved map holds (``remembered``): a wall and the floor before it, seen, then left
    out of view long enough to fade to unknown in the window (a long mission's first room), are
    still a wall and floor; a box put on that floor and seen, then faded, is a box; a wall taken
    away and seen through is floor. ``lasting`` itself has faded."""
    wall = Box(center=(0.0, 2.5), height=1.0, size=(3.0, 0.1))
    pose = Pose(0.0, 0.0, 0.0)
    f = Feed(det, renderer)
    for _ in range(15):
        f.frame(pose, [wall])
    cell0, shape = f.map.lasting_extent()
    occ0 = f.map.logodds >= PARAMS.map_occupied
    free0 = f.map.logodds <= PARAMS.map_free
    assert occ0.sum() > 20 and free0.sum() > 500
    faded = f.t + max(PARAMS.map_logodds_max, -PARAMS.map_logodds_min) / PARAMS.map_decay + 1.0
    f.map.update(pose, None, (), faded)
    assert np.all(f.map.lasting(cell0, shape) == 0)  # all unknown again
    remembered = f.map.remembered(cell0, shape)
    assert np.all(remembered[occ0] >= PARAMS.map_occupied)
    assert np.all(remembered[free0] <= PARAMS.map_free)

    # A box on the floor seen, and the wall gone and seen through; then all faded again.
    box = Box(center=(0.0, 1.2), height=0.5, size=(0.4, 0.3))
    for _ in range(15):
        f.frame(pose, [box])
    occ1 = f.map.logodds >= PARAMS.map_occupied
    gone = occ0 & (f.map.logodds <= PARAMS.map_free)
    assert (occ1 & free0).sum() > 5 and gone.sum() > 10
    f.map.update(pose, None, (), f.t + faded)
    remembered = f.map.remembered(cell0, shape)
    assert np.all(remembered[occ1 & free0] >= PARAMS.map_occupied)
    assert np.all(remembered[gone] <= PARAMS.map_free)
