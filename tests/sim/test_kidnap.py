"""The kidnap fault: the rover is lifted and put down elsewhere, and its odometry does not see it."""

from __future__ import annotations

import math

import pytest

from aroa_bt.core.errors import InputError
from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.drivers.sim.world import World

from simkit import make_sim, run_for

KIDNAP = {"kidnap": {"at": 2.0, "dx": 0.5, "dy": -0.3, "dheading": 20.0}}


def test_a_kidnap_moves_the_true_pose_and_not_the_reported_one():
    sim, clock = make_sim(seed=4, faults=KIDNAP, start=Pose(1.0, 2.0, 90.0))
    run_for(clock, 1.9)
    before_true, before_tel = sim.true_pose, sim.rover.telemetry()
    assert before_true == Pose(1.0, 2.0, 90.0)  # standing still until then
    run_for(clock, 0.3)
    after = sim.true_pose
    assert (after.x, after.y, after.heading) == pytest.approx((1.5, 1.7, 110.0), abs=1e-9)
    tel = sim.rover.telemetry()
    assert tel.stamp > 2.0 and tel.seq > before_tel.seq
    assert tel.pose == before_tel.pose and tel.pose_valid  # the wheels and the gyro felt nothing
    assert sim.path_length == 0.0  # it did not drive there


def test_after_a_kidnap_the_odometry_carries_on_from_where_it_was():
    clean, clock0 = make_sim(seed=7)
    sim, clock = make_sim(seed=7, faults={"kidnap": {"at": 1.0, "dx": -0.4, "dy": 0.2, "dheading": -15.0}})
    for s, c in ((clean, clock0), (sim, clock)):
        s.rover.send(Command.FORWARD)
        run_for(c, 4.0)
        s.rover.send(Command.STOP)
        run_for(c, 0.5)
    # The reported pose is the clean run's: the same wheels, the same gyro, the same draws.
    assert sim.rover.telemetry().pose == clean.rover.telemetry().pose
    assert sim.rover.telemetry().pose.y > 0.3
    # The truth drove the same distance from the new place, along the new heading.
    assert sim.path_length == pytest.approx(clean.path_length, rel=1e-6)
    t, c = sim.true_pose, clean.true_pose
    assert wrap(t.heading - c.heading) == pytest.approx(-15.0, abs=0.5)
    error = math.hypot(t.x - sim.rover.telemetry().pose.x, t.y - sim.rover.telemetry().pose.y)
    assert error > 0.4  # at least the move, give or take what it turned by


def test_a_kidnap_happens_once_at_its_time():
    sim, clock = make_sim(faults={"kidnap": {"at": 0.5, "dy": 1.0}})
    poses = []
    run_for(clock, 2.0, each=lambda: poses.append((clock.now(), sim.true_pose.y)))
    assert [y for t, y in poses if t < 0.5 - 1e-6] == [0.0] * len([t for t, _ in poses if t < 0.5 - 1e-6])
    assert all(y == 1.0 for t, y in poses if t >= 0.5 + 1e-6)


def wrap(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0


@pytest.mark.parametrize("fault,key", [
    ({"dx": 0.5}, "faults.kidnap.at"),
    ({"at": -1, "dx": 0.5}, "faults.kidnap.at"),
    ({"at": "soon"}, "faults.kidnap.at"),
    ({"at": 1, "dx": "far"}, "faults.kidnap.dx"),
    ({"at": 1, "dy": 1e9}, "faults.kidnap.dy"),
    ({"at": 1, "dheading": 400}, "faults.kidnap.dheading"),
    ({"at": 1, "dz": 0.2}, "faults.kidnap.dz"),
    ([1, 0.5], "faults.kidnap"),
])
def test_a_bad_kidnap_names_the_key(fault, key):
    with pytest.raises(InputError) as e:
        World.from_mapping({"faults": {"kidnap": fault}}, "worlds/bad.yaml")
    assert e.value.file == "worlds/bad.yaml" and e.value.key == key and "expected" in e.value.detail


def test_a_kidnap_is_read_from_a_world():
    f = World.from_mapping({"faults": KIDNAP}, "w.yaml").faults
    assert (f.kidnap.at, f.kidnap.dx, f.kidnap.dy, f.kidnap.dheading) == (2.0, 0.5, -0.3, 20.0)
    assert f.names() == ["kidnap"]
