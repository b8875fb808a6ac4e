"""Fixtures for the navigation tests: the testing kit with an empty blackboard."""

from __future__ import annotations

import pytest

from nav_kit import Kit, make_kit


@pytest.fixture
def kit() -> Kit:
    return make_kit()
