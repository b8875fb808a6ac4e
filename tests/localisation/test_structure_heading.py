"""The heading from the lines of the building (structure_heading) and the filter's use of it."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from localisation_synth import Room, corridor, living_room

from aroa_bt.core.frames import wrap_deg
from aroa_bt.core.params import Params
from aroa_bt.perception.pose_filter import PoseFilter
from aroa_bt.perception.structure_heading import StructureHeading, scan_lines, wrap90

PARAMS = Params()


def pose(x, y, h):
    return SimpleNamespace(x=x, y=y, heading=h)


def test_the_lines_of_a_furnished_room_give_the_heading_modulo_90():
    """Anywhere in a furnished room or a corridor, facing anywhere: where the scan holds enough
    straight runs, they lie at minus the heading, modulo 90 (the rooms are square to the mission
    frame), within half a degree; and most views do."""
    said = 0
    for seed in range(60):
        rng = np.random.default_rng(seed)
        room = living_room() if seed % 2 else corridor()
        while True:  # a place on the floor, 0.3 m clear of the furniture
            x, y = (rng.uniform(-2.5, 2.5), rng.uniform(-1.5, 2.5)) if seed % 2 else (rng.uniform(-0.5, 0.5), rng.uniform(-8, 8))
            if not any(x0 - 0.3 <= x <= x1 + 0.3 and y0 - 0.3 <= y <= y1 + 0.3 for x0, y0, x1, y1 in room.rects):
                break
        h = rng.uniform(-180.0, 180.0)
        off, fwd = room.cast(x, y, h, noise=0.003, rng=rng)
        lines = scan_lines(off, fwd)
        if lines is None or lines.length < PARAMS.loc_structure_min_length:
            continue
        said += 1
        assert abs(wrap90(lines.direction + h)) < 0.5, (seed, x, y, h, lines)
    assert said >= 45


def test_a_round_pillar_and_scattered_points_give_no_lines():
    b = np.radians(np.arange(-35.0, 35.0, 1.0))
    # A pillar of 0.6 m radius 1.5 m ahead, seen from the front.
    t = np.linspace(-1.2, 1.2, 60)
    off, fwd = 0.6 * np.sin(t), 1.5 - 0.6 * np.cos(t)
    lines = scan_lines(off, fwd)
    assert lines is None or lines.length < PARAMS.loc_structure_min_length
    rng = np.random.default_rng(3)
    r = rng.uniform(0.5, 4.5, b.size)
    lines = scan_lines(np.sin(b) * r, np.cos(b) * r)
    assert lines is None or lines.length < PARAMS.loc_structure_min_length
    assert scan_lines(np.zeros(2), np.ones(2)) is None


@pytest.mark.parametrize("rotation", [0.0, 17.0, -31.0, 44.0])
def test_the_reference_is_learnt_at_the_start_then_each_scan_measures_the_heading(rotation):
    """A room at any angle to the mission frame: the lines' direction is learnt while the heading
    is the start's, then a scan 100 deg later, with the estimate 1.5 deg off, says the true
    heading. The room turned by ``rotation`` is the same as the rover turned by -rotation in it."""
    room = living_room()
    sh = StructureHeading(PARAMS)
    h0 = 10.0  # mission frame
    for k in range(5):
        sh.moved(0.0, 0.02 * k, h0)
        off, fwd = room.cast(0.0, 0.02 * k, h0 - rotation)
        assert sh.observe(scan_lines(off, fwd), h0) is None  # learning: nothing said yet
    assert sh.reference is None and sh.learning
    sh.moved(0.0, 0.1, h0 + PARAMS.loc_structure_learn_turn + 5.0)  # turned: learning ends
    assert not sh.learning
    assert abs(wrap90(sh.reference - rotation)) < 0.3
    true = 110.0
    off, fwd = room.cast(-1.0, 0.5, true - rotation)
    said = sh.observe(scan_lines(off, fwd), true + 1.5)
    assert said is not None
    heading, sigma = said
    assert abs(wrap_deg(heading - true)) < 0.3
    assert sigma >= PARAMS.loc_structure_sigma


def test_nothing_is_learnt_or_said_when_switched_off():
    sh = StructureHeading(PARAMS.with_overrides(loc_structure="off"))
    room = living_room()
    off, fwd = room.cast(0.0, 0.0, 0.0)
    sh.moved(0.0, 0.0, 0.0)
    assert sh.observe(scan_lines(off, fwd), 0.0) is None
    sh.moved(0.0, 0.0, 90.0)
    assert sh.reference is None and sh.observe(scan_lines(off, fwd), 0.0) is None


def test_the_filter_takes_a_heading_within_the_gate_and_not_a_table_at_an_angle():
    f = PoseFilter(pose(0.0, 0.0, 0.0), PARAMS)
    assert not f.update_heading(30.0, 0.3)  # a table at 30 deg: not the building's lines
    assert f.pose.heading == 0.0
    before = f.heading_sigma
    assert f.update_heading(2.0, 0.3)
    assert 0.0 < f.pose.heading < 2.0
    assert f.heading_sigma < before


def test_a_lost_filter_takes_no_heading():
    f = PoseFilter(pose(0.0, 0.0, 0.0), PARAMS, uncertain=True)
    assert not f.update_heading(1.0, 0.3)


def test_a_relocalisation_before_anything_was_learnt_starts_learning_again():
    sh = StructureHeading(PARAMS)
    sh.moved(0.0, 0.0, 0.0)
    sh.moved(0.0, 5.0, 90.0)  # far past the start's window, nothing learnt (lost all along)
    assert not sh.learning and sh.reference is None
    sh.restart()
    assert sh.learning
    room = living_room()
    off, fwd = room.cast(0.0, 0.0, 90.0)
    sh.observe(scan_lines(off, fwd), 90.0)
    sh.moved(0.0, 0.0, 90.0 + PARAMS.loc_structure_learn_turn + 1.0)
    assert sh.reference is not None and abs(sh.reference) < 0.3
