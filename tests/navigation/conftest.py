"""Fixtures for the navigation tests: the testing kit with an empty blackboard."""

from __future__ import annotations

import pytest

from aroa_bt.core.params import Params
from aroa_bt.testing.kit import Kit, make_kit


@pytest.fixture
def kit() -> Kit:
    # A waypoint that looks unreachable is given up at once here, and a turn starts as soon as the
    # rover reports STOP; the wait and the rest have tests of their own.
    return make_kit(Params(unreachable_confirm=0.0, turn_rest=0.0))
