"""Fixtures for tick-by-tick tests of the AROA behaviours and trees against the testing kit."""

from __future__ import annotations

import pytest

from exec_kit import Kit, make_kit


@pytest.fixture
def kit() -> Kit:
    return make_kit()
