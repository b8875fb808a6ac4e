"""How a scan is judged: the side to turn, ties included (SPEC 7.1)."""

from __future__ import annotations

import numpy as np

from aroa_bt.perception.scan import ObstacleScan, Side


def _scan(offsets, nearest) -> ObstacleScan:
    return ObstacleScan(0.0, 0, np.asarray(offsets, float), np.asarray(nearest, float), 1.0, False)


def test_equal_weights_turn_left():
    # Mirror-image obstacles beyond the near threshold: the weights tie exactly; the thesis's
    # code then turns left.
    a = _scan([-0.1, 0.1], [1.2, 1.2]).assess(4.5)
    assert a.weight_left == a.weight_right
    assert a.turn is Side.LEFT


def test_heavier_side_is_avoided():
    assert _scan([-0.1, 0.1], [1.2, 1.1]).assess(4.5).turn is Side.LEFT    # right is heavier
    assert _scan([-0.1, 0.1], [1.1, 1.2]).assess(4.5).turn is Side.RIGHT


def test_near_obstacle_on_the_split_line_turns_right():
    # Within the near threshold the nearest point's side decides; on the split line it counts as left.
    assert _scan([-0.1, 0.0, 0.1], [np.inf, 0.6, np.inf]).assess(4.5).turn is Side.RIGHT
    assert _scan([-0.1, 0.0, 0.1], [np.inf, np.inf, 0.6]).assess(4.5).turn is Side.LEFT
    assert _scan([-0.1, 0.0, 0.1], [0.6, np.inf, np.inf]).assess(4.5).turn is Side.RIGHT


def test_obstacle_exactly_at_the_detection_depth_counts():
    a = _scan([0.0], [1.0]).assess(1.0)
    assert a.obstacle and a.nearest_m == 1.0
    assert not _scan([0.0], [1.0]).assess(0.999).obstacle
