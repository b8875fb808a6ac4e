"""Fixtures for tick-by-tick tests of the AROA behaviours and trees against the testing kit."""

from __future__ import annotations

import pytest

from aroa_bt.core.params import Params
from aroa_bt.testing.kit import Kit, make_kit


@pytest.fixture
def kit() -> Kit:
    # A turn starts as soon as the rover reports STOP here; the rest before it has tests of its own.
    return make_kit(Params(turn_rest=0.0))
