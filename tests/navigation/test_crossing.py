"""Issue 19, defect 3: a person crossing the way must not become a wall.

The thesis's dynamic-obstacle test: a person walks across the path 1.8 m ahead at 0.6 m/s; the
thesis stopped and resumed without avoidance 10 of 10. Here: the map clears the trail as soon as
the camera sees the floor there again (frame by frame, from the simulator's depth renderer), and
the crossing as a mission ends with no static verdict and no detour.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from aroa_bt.drivers.rover import Pose
from aroa_bt.drivers.sim.render import DepthRenderer
from aroa_bt.drivers.sim.world import Cylinder
from aroa_bt.core.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR
from aroa_bt.perception.detector import Detector
from aroa_bt.perception.geometry import Mount
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.core.record import SIDE_CHOSEN, STATIC, WAYPOINT_INSERTED

PARAMS = Params()
FRAME = 1.0 / 30.0
MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@pytest.fixture(scope="module")
def det() -> Detector:
    return Detector.from_params(KINECT2_IR, PARAMS)


@pytest.fixture(scope="module")
def renderer() -> DepthRenderer:
    return DepthRenderer(Mount.from_params(PARAMS), np.random.default_rng(4))


def _corridor_solid(m: LocalMap, pose: Pose, half_width: float, y0: float, y1: float) -> int:
    """Solid cells (what the planner and the tracking keep off) in the strip ahead."""
    x, y = m.solid_centres(PARAMS.obstacle_thickness)
    inside = (np.abs(x - pose.x) <= half_width) & (y >= y0) & (y <= y1)
    return int(np.count_nonzero(inside))


def test_the_trail_of_a_person_crossing_in_view_clears_within_two_frames(det, renderer):
    """A person (0.4 m cylinder) walks across 1.0 m ahead at 0.6 m/s while the rover stands and
    watches. Once the person has left the corridor ahead, what the camera sees free there must be
    free again within two frames: the cells where they stood are floor (it took ten, a third of
    a second: the tracking called the trail a static obstacle)."""
    pose = Pose(0.0, 0.0, 0.0)
    m = LocalMap(PARAMS)
    half = PARAMS.robot_width / 2.0 + PARAMS.plan_margin
    person_y, radius, speed = 1.0 + 0.2, 0.2, 0.6
    t, seq = 0.0, 0
    x = -1.0
    left_at = None
    while x < 1.2:
        seq += 1
        t += FRAME
        x = -1.0 + speed * t
        body = Cylinder(center=(x, person_y), height=1.7, radius=radius)
        d = renderer.render(pose, [(body, body.center)], noise_index=seq)
        m.update(pose, det.scan(d, t, seq), (), t)
        if x - radius > half + 2 * PARAMS.map_resolution and left_at is None:
            left_at = seq  # its near edge is two cells past the corridor's edge
        if left_at is not None and seq >= left_at + 2:
            assert _corridor_solid(m, pose, half, 0.8, 1.5) == 0, f"trail still solid {seq - left_at} frames on"
    assert left_at is not None


def test_a_static_obstacle_seen_in_view_stays_while_the_camera_watches(det, renderer):
    """What clears the trail must not thin out what is there: a thin pole watched for two seconds
    stays solid, every frame, from its first two frames on."""
    pose = Pose(0.0, 0.0, 0.0)
    m = LocalMap(PARAMS)
    pole = Cylinder(center=(0.05, 1.2), height=0.8, radius=0.06)
    d0 = None
    for seq in range(1, 61):
        d = renderer.render(pose, [(pole, pole.center)], noise_index=seq)
        m.update(pose, det.scan(d, seq * FRAME, seq), (), seq * FRAME)
        if seq >= 2:
            c = m.cell_of(0.05, 1.2 - 0.06 + 0.02)  # the pole's near face
            assert m.solid(PARAMS.obstacle_thickness)[c], f"frame {seq}"
            assert _corridor_solid(m, pose, 0.2, 1.0, 1.4) >= 2


def test_poles_swept_by_the_edge_of_the_view_stay_on_the_map(det, renderer):
    """The rover turns back and forth among thin poles: the edge of the view sweeps past them.
    The edge bins' free rays run inside the view (the mean bearing of their pixels), so a pole
    just out of view is never cleared by a ray no pixel looked along (the bin's centre, up to
    half a degree outside the view, went through poles). What is left is the grid's: a ray
    passing a pole a few cm off crosses the 4 cm cell of its flank, and twice in a row clears
    it. Over six fields of 14 poles, 150 frames each: the scan's nearest pixels, with rays on
    the bins' centres, lost a pole 18 times (11 in one field); now it is 6."""
    lost = 0
    for field in range(1, 7):
        rng = np.random.default_rng(field)
        poles = [Cylinder(center=(float(x), float(y)), height=0.8, radius=0.06)
                 for x, y in zip(rng.uniform(-1.5, 1.5, 14), rng.uniform(0.6, 2.4, 14))]
        m = LocalMap(PARAMS)
        on_map = [False] * len(poles)
        for seq in range(1, 150):
            pose = Pose(0.0, 0.002 * seq, 20 * math.sin(seq / 20))
            d = renderer.render(pose, [(p, p.center) for p in poles], noise_index=seq)
            m.update(pose, det.scan(d, seq * FRAME, seq), (), seq * FRAME)
            sx, sy = m.solid_centres(PARAMS.obstacle_thickness)
            for i, p in enumerate(poles):
                near = bool(np.any(np.hypot(sx - p.center[0], sy - p.center[1]) <= p.radius + 0.03))
                lost += on_map[i] and not near
                on_map[i] = near
        assert sum(on_map) >= 10, f"field {field}: {sum(on_map)} of 14 poles on the map at the end"
    assert lost <= 9, f"{lost} poles lost from the map"


def test_the_edge_bins_free_rays_lie_inside_the_view(det):
    w = det.wide
    lo, hi = float(w._bearing.min()), float(w._bearing.max())
    assert np.all((w.ray_bearings >= lo) & (w.ray_bearings <= hi))
    assert w.ray_bearings[0] > w.bearings[0] and w.ray_bearings[-1] < w.bearings[-1]  # the partial edge bins
    inner = slice(2, -2)
    # Inside, the pixels' columns (every second, some 0.3 deg apart) put the mean within a column
    # step of the bin's centre.
    np.testing.assert_allclose(w.ray_bearings[inner], w.bearings[inner], atol=0.2)


@pytest.mark.slow
@pytest.mark.parametrize("seed", (1, 2))
def test_the_thesis_crossing_ends_with_no_static_verdict_and_no_avoidance(seed):
    """The crossing as a mission (--fast): the rover stops for the person, sees them gone and goes
    on; the trail they leave is never confirmed static, so no side is chosen and no avoidance
    detour is inserted (seed 1 confirmed the trail "static over 30 frames" and went round it)."""
    from aroa_bt.app.mission import load_mission
    from aroa_bt.app.rig import build_rig
    from aroa_bt.app.runner import Run

    mission = load_mission(MISSIONS / "person_crossing_thesis.yaml")
    run = Run(mission, build_rig(mission, fast=True, seed=seed))
    result = run.execute()
    assert result.arrived and result.collisions == 0, result.reason
    assert result.stops >= 1  # it did stop for the person
    assert result.static_confirmations == 0, [e.text for e in run.record.events if e.kind == STATIC]
    assert not [e for e in run.record.events if e.kind == SIDE_CHOSEN]


@pytest.mark.slow
@pytest.mark.parametrize("seed", (1, 2, 3))
def test_the_thesis_crossing_inserts_no_waypoint(seed):
    """The thesis's criterion for a crossing person: no avoidance at all. Nothing the person
    leaves on the way, while they approach or as they walk off after the "dynamic" verdict, is
    planned round (every seed replanned "way ahead blocked" and drove corners round empty floor
    after they had gone); the rover waits for them and arrives straight."""
    from aroa_bt.app.mission import load_mission
    from aroa_bt.app.rig import build_rig
    from aroa_bt.app.runner import Run

    mission = load_mission(MISSIONS / "person_crossing_thesis.yaml")
    run = Run(mission, build_rig(mission, fast=True, seed=seed))
    result = run.execute()
    assert result.arrived and result.collisions == 0, result.reason
    assert [e.text for e in run.record.events if e.kind == WAYPOINT_INSERTED] == []
