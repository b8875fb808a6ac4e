"""The frames stated once (``aroa_bt.core.frames``): the rover frame and the mission frame both ways."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, strategies as st

from aroa_bt.core.frames import mission_to_rover, rover_to_mission

coord = st.floats(-20.0, 20.0)


@given(coord, coord, st.floats(-180.0, 180.0), coord, coord)
def test_mission_to_rover_undoes_rover_to_mission(x, y, heading, offset, forward):
    px, py = rover_to_mission(x, y, heading, offset, forward)
    f, o = mission_to_rover(px, py, x, y, heading)
    assert math.isclose(f, forward, abs_tol=1e-9) and math.isclose(o, offset, abs_tol=1e-9)


def test_mission_to_rover_works_on_arrays_and_is_clockwise():
    # Heading 90: the rover faces +x, so +x is ahead and -y is to its right.
    f, o = mission_to_rover(np.array([2.0, 1.0]), np.array([1.0, 0.0]), 1.0, 1.0, 90.0)
    assert np.allclose(f, [1.0, 0.0]) and np.allclose(o, [0.0, 1.0])
