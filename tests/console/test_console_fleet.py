"""The Fleet panel without ROS 2: it says ROS 2 is off (the rovers on a router: tests/ros2/test_fleet_console.py)."""

from __future__ import annotations

import pytest

from console_kit import mission_file, unwatched

expect = pytest.importorskip("playwright.sync_api", reason="Playwright is in the test extra").expect

pytestmark = pytest.mark.slow


def test_fleet_panel_says_ros2_is_off(console_runs, page, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 1.5]]), hold=unwatched)
    assert cr.view.server.fleet is None
    page.goto(cr.url)
    expect(page.locator("#fleet-note")).to_have_text("ROS 2 is off (aroa run --ros2).")
    assert page.get_by_role("list", name="Rovers on the ROS 2 router").locator("li").count() == 0
