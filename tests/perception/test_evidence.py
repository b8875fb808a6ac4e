"""Detection on evidence: k of the last n frames, the rover's own motion taken out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aroa_bt.drivers.rover import Pose
from aroa_bt.drivers.sim.render import DepthRenderer, Speckle
from aroa_bt.drivers.sim.world import Box
from aroa_bt.frames import advance
from aroa_bt.params import Params
from aroa_bt.perception.camera_model import KINECT2_IR
from aroa_bt.perception.detector import Detector
from aroa_bt.perception.evidence import EvidenceFilter
from aroa_bt.perception.geometry import Envelope, Mount
from aroa_bt.perception.scan import ObstacleScan

PARAMS = Params()
OFFSETS = Envelope.from_params(PARAMS).column_offsets()


def _scan(seq: int, hits: dict[int, float] = {}) -> ObstacleScan:
    nearest = np.full(OFFSETS.shape, np.inf)
    for col, d in hits.items():
        nearest[col] = d
    return ObstacleScan(seq / 30.0, seq, OFFSETS, nearest, 1.0, False)


def _confirmed(scan: ObstacleScan) -> np.ndarray:
    return np.flatnonzero(np.isfinite(scan.column_nearest))


def test_params_and_arguments():
    f = EvidenceFilter.from_params(PARAMS)
    assert (f.k, f.n) == (2, 3)
    with pytest.raises(ValueError):
        EvidenceFilter(k=4, n=3)


def test_single_frame_speckles_never_confirm():
    """A speckle in every third frame (far more than the camera's 1.2 %), anywhere, at any
    distance, with the rover driving: a window of three frames never holds two, so none confirms."""
    rng = np.random.default_rng(0)
    f = EvidenceFilter(k=2, n=3)
    for seq in range(3000):
        pose = Pose(0.0, 0.1 * seq / 30.0, 0.0)
        hits = {}
        if seq % 3 == 0:
            c = int(rng.integers(0, OFFSETS.size - 4))
            d = float(rng.uniform(0.5, 4.0))
            hits = {c + i: d + 0.01 * i for i in range(int(rng.integers(1, 5)))}
        out = f.update(_scan(seq, hits), pose)
        assert _confirmed(out).size == 0, seq


def test_real_obstacle_confirms_within_n_frames_while_driving():
    f = EvidenceFilter(k=2, n=3)
    y = 0.0
    for seq in range(5):
        assert _confirmed(f.update(_scan(seq), Pose(0.0, y, 0.0))).size == 0
        y += 0.1 / 30
    box_y = 1.5  # mission y of the obstacle's face
    first = None
    for seq in range(5, 5 + 3):
        out = f.update(_scan(seq, {30: box_y - y, 31: box_y - y + 0.002}), Pose(0.0, y, 0.0))
        if _confirmed(out).size:
            first = seq
            break
        y += 0.1 / 30
    assert first == 6  # k = 2: the second frame that sees it
    np.testing.assert_array_equal(_confirmed(out), [30, 31])
    assert out.column_nearest[30] == pytest.approx(box_y - y)
    assert out.assess(4.5).obstacle and out.seq == 6


def test_the_rovers_own_motion_is_taken_out():
    """Frames far apart in distance (0.15 m per frame): the same obstacle's distance shrinks by
    the rover's advance and still agrees; without the motion it would not."""
    f = EvidenceFilter(k=2, n=3, tolerance=0.05)
    assert _confirmed(f.update(_scan(1, {20: 1.50}), Pose(0.0, 0.00, 0.0))).size == 0
    out = f.update(_scan(2, {20: 1.35}), Pose(0.0, 0.15, 0.0))
    np.testing.assert_array_equal(_confirmed(out), [20])
    # Something that stays at the same distance while the rover advances does not agree.
    g = EvidenceFilter(k=2, n=3, tolerance=0.05)
    g.update(_scan(1, {20: 1.50}), Pose(0.0, 0.00, 0.0))
    assert _confirmed(g.update(_scan(2, {20: 1.50}), Pose(0.0, 0.15, 0.0))).size == 0
    # Along the heading: driving along +x at heading 90 deg.
    h = EvidenceFilter(k=2, n=3, tolerance=0.05)
    h.update(_scan(1, {20: 1.50}), Pose(0.0, 0.0, 90.0))
    assert _confirmed(h.update(_scan(2, {20: 1.35}), Pose(0.15, 0.0, 90.0))).size == 1


def test_neighbouring_columns_and_distance_tolerance():
    f = EvidenceFilter(k=2, n=3, tolerance=0.10, columns=2)
    f.update(_scan(1, {20: 1.0}), Pose(0, 0, 0))
    # 2 columns and 5 cm apart: agreed; each frame's column counts, at its distance now.
    out = f.update(_scan(2, {22: 1.05}), Pose(0, 0, 0))
    np.testing.assert_array_equal(_confirmed(out), [20, 22])
    assert out.column_nearest[22] == 1.05
    g = EvidenceFilter(k=2, n=3, tolerance=0.10, columns=2)
    g.update(_scan(1, {20: 1.0}), Pose(0, 0, 0))
    assert _confirmed(g.update(_scan(2, {23: 1.0}), Pose(0, 0, 0))).size == 0  # 3 columns away
    e = EvidenceFilter(k=2, n=3, tolerance=0.10, columns=2)
    e.update(_scan(1, {20: 1.0}), Pose(0, 0, 0))
    assert _confirmed(e.update(_scan(2, {20: 1.2}), Pose(0, 0, 0))).size == 0  # 20 cm apart


def test_k_of_n_survives_a_missed_frame_and_forgets_after_n():
    f = EvidenceFilter(k=2, n=3)
    f.update(_scan(1, {10: 2.0}), Pose(0, 0, 0))
    f.update(_scan(2, {10: 2.0}), Pose(0, 0, 0))
    assert _confirmed(f.update(_scan(3), Pose(0, 0, 0))).size == 1  # 2 of the last 3
    assert _confirmed(f.update(_scan(4), Pose(0, 0, 0))).size == 0  # 1 of the last 3


def test_a_turn_starts_the_evidence_afresh():
    f = EvidenceFilter(k=2, n=3, heading_tolerance=3.0)
    f.update(_scan(1, {10: 2.0}), Pose(0, 0, 0.0))
    assert _confirmed(f.update(_scan(2, {10: 2.0}), Pose(0, 0, 10.0))).size == 0
    assert _confirmed(f.update(_scan(3, {10: 2.0}), Pose(0, 0, 10.0))).size == 1


def test_same_scan_again_is_not_counted_twice():
    f = EvidenceFilter(k=2, n=3)
    s = _scan(1, {10: 2.0})
    a = f.update(s, Pose(0, 0, 0))
    assert f.update(s, Pose(0, 0, 0)) is a and _confirmed(a).size == 0


def test_k_1_is_the_raw_scan():
    f = EvidenceFilter(k=1, n=1)
    out = f.update(_scan(1, {10: 2.0, 40: 1.0}), Pose(0, 0, 0))
    np.testing.assert_array_equal(_confirmed(out), [10, 40])


def test_simulated_speckles_on_an_empty_floor_make_no_phantoms():
    """False positives as the simulator's camera makes them, at twice the thesis's rate, through
    the real detector, the rover driving at 0.1 m/s over an empty floor for 90 s (9 m): the raw
    scan sees them, the evidence filter never confirms one (goal: <= 0.2 phantom stops per 3 m)."""
    params = PARAMS
    mount = Mount.from_params(params)
    det = Detector(KINECT2_IR, mount, Envelope.from_params(params), wide_bin=None)
    rng = np.random.default_rng(11)
    r = DepthRenderer(mount, rng)
    f = EvidenceFilter.from_params(params)
    raw_hits = phantoms = 0
    for seq in range(2700):
        pose = Pose(*advance(0.0, 0.0, 20.0, 0.1 * seq / 30.0), 20.0)
        speckle = None
        # Twice the thesis's 1.2 %, where the simulator's camera puts them: 0.8 - 2.0 m ahead,
        # within 0.12 m of the centre line, 0.10 - 0.25 m up.
        if rng.random() < 0.024:
            speckle = Speckle(float(rng.uniform(-0.12, 0.12)), float(rng.uniform(0.8, 2.0)),
                              float(rng.uniform(0.10, 0.25)))
        scan = det.scan(r.render(pose, [], noise_index=seq, speckle=speckle), seq / 30.0, seq)
        raw_hits += scan.assess(4.5).obstacle
        phantoms += f.update(scan, pose).assess(4.5).obstacle
    assert raw_hits >= 30
    assert phantoms == 0


def test_simulated_box_confirms_within_100_ms():
    mount = Mount.from_params(PARAMS)
    det = Detector(KINECT2_IR, mount, Envelope.from_params(PARAMS), wide_bin=None)
    r = DepthRenderer(mount, np.random.default_rng(3))
    f = EvidenceFilter.from_params(PARAMS)
    box = Box(center=(0.05, 1.8), height=0.3, size=(0.3, 0.2))
    seen = confirmed = None
    for seq in range(30):
        pose = Pose(0.0, 0.1 * seq / 30.0, 0.0)
        obstacles = [(box, box.center)] if seq >= 10 else []  # it appears at frame 10
        scan = det.scan(r.render(pose, obstacles, noise_index=seq), seq / 30.0, seq)
        if seen is None and scan.assess(4.5).obstacle:
            seen = seq
        if f.update(scan, pose).assess(4.5).obstacle:
            confirmed = seq
            break
    assert seen == 10
    assert confirmed is not None and (confirmed - seen) / 30.0 <= 0.100
    assert math.isclose(f.confirmed.assess(4.5).nearest_m, 1.7 - pose.y, abs_tol=0.03)
