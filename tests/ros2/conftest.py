"""The ROS 2 tests' fixtures: a Zenoh router in the test's process, and a listener on it."""

from __future__ import annotations

import pytest

from ros2_kit import Listener, free_port, session


@pytest.fixture
def router():
    """The endpoint of a Zenoh router (Python's eclipse-zenoh opens one in mode "router")."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    r = session("router", endpoint)
    yield endpoint
    r.close()


@pytest.fixture
def listener(router):
    lst = Listener(router)
    yield lst
    lst.close()
