"""Fixtures for the navigation tests: the testing kit with an empty blackboard."""

from __future__ import annotations

import pytest

from aroa_bt.params import Params
from nav_kit import Kit, make_kit


@pytest.fixture
def kit() -> Kit:
    # A waypoint that looks unreachable is given up at once here; the wait has a test of its own.
    return make_kit(Params(unreachable_confirm=0.0))
