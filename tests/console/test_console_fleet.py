"""The Fleet panel in Debian's chromium: ROS 2 off, and the rovers on a Zenoh router (the list itself over the
WebSocket: tests/ros2/test_fleet_console.py)."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
from pathlib import Path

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


def test_fleet_panel_names_the_rovers_on_the_router(page, tmp_path):
    """``aroa run --console --ros2``: the page lists this run (/rover2) and a rover already on the
    router (/rover1, a token of another session), then the other one leaves."""
    zenoh = pytest.importorskip("zenoh", reason="eclipse-zenoh is not installed (the ros2 or test extra)")
    from aroa_bt.app.ros2 import names

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    sessions = []
    for mode, key in (("router", "listen/endpoints"), ("client", "connect/endpoints")):
        c = zenoh.Config()
        c.insert_json5("mode", json.dumps(mode))
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5(key, json.dumps([endpoint]))
        sessions.append(zenoh.open(c))
    other = sessions[1]
    rover1 = other.liveliness().declare_token(names.NodeName(0, str(other.info.zid()), "/rover1", "aroa").token())
    path = mission_file(tmp_path, [[0, 5]])
    path.write_text(path.read_text() + "ros2: {namespace: /rover2, depth_rate: 0}\n")
    proc = subprocess.Popen([str(Path(sys.executable).with_name("aroa")), "run", str(path), "--view", "quiet",
                             "--console", "0", "--ros2", endpoint], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("console: "), (line, proc.stderr.read() if proc.poll() is not None else "")
        page.goto(line.split(" ", 1)[1].strip())
        rovers = page.get_by_role("list", name="Rovers on the ROS 2 router").locator("li")
        expect(rovers).to_have_text(["/rover1", "/rover2 (this run)"], timeout=20000)
        expect(page.locator("#fleet-note")).to_have_text("2 rover(s) on the router.")
        rover1.undeclare()
        expect(rovers).to_have_text(["/rover2 (this run)"], timeout=20000)
    finally:
        proc.send_signal(signal.SIGINT)  # ends the mission: STOP, then the bridge and the console close
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
        for s in reversed(sessions):
            s.close()
