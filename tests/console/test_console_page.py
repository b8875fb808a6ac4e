"""The console page in Debian's chromium against a real mission on the simulator."""

from __future__ import annotations

import math
import os
import re
import threading
import time
from pathlib import Path

import numpy as np
import pytest
expect = pytest.importorskip("playwright.sync_api", reason="Playwright is in the test extra").expect

from aroa_bt.drivers.rover import Command
from console_kit import MISSIONS, mission_file, unwatched

pytestmark = pytest.mark.slow


def wait_until(page, expression: str, timeout: float = 20.0) -> None:
    """Polls a JavaScript expression from here (the page's CSP forbids Playwright's in-page eval)."""
    deadline = time.monotonic() + timeout
    while not page.evaluate(f"Boolean({expression})"):
        assert time.monotonic() < deadline, f"not within {timeout} s: {expression}"
        page.wait_for_timeout(50)


def test_page_shows_the_map_and_the_tree_updating(console_runs, page, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 1.5]]), hold=unwatched)  # in real time once the page is open
    page.goto(cr.url)
    expect(page.get_by_role("button", name="Stop")).to_be_visible()
    expect(page.get_by_role("img", name="Map", exact=False)).to_be_visible()
    tree = page.get_by_role("list", name="Behaviour tree")
    expect(tree.locator("li").first).to_be_visible()
    assert tree.locator("li").count() == len(cr.run.snapshot.nodes)
    # A node running now: the tree shows statuses as they are.
    expect(tree.locator('li[data-status="R"]').first).to_be_visible()
    # The map redraws with each state: at least 8 times a second of the mission's time (states come
    # at 15 Hz of the wall's, at most one per tick), however fast the machine runs the mission.
    draws = lambda: int(page.get_by_role("img", name="Map", exact=False).get_attribute("data-draws"))  # noqa: E731
    mission_t = lambda: page.evaluate("window.aroaConsole.state.clock.t")  # noqa: E731
    draws0, t0 = draws(), mission_t()
    wait_until(page, f"window.aroaConsole.state.clock.t >= {t0 + 1.5}")
    assert (draws() - draws0) / (mission_t() - t0) >= 8
    y0, tree_text = page.evaluate("window.aroaConsole.state.pose[1]"), tree.inner_text()
    wait_until(page, f"window.aroaConsole.state.pose[1] > {y0 + 0.05}")  # the rover drives on the page
    deadline = time.monotonic() + 20
    while tree.inner_text() == tree_text:  # the nodes' feedback follows the ticks
        assert time.monotonic() < deadline, "the tree's text did not change within 20 s"
        page.wait_for_timeout(50)
    wait_until(page, "window.aroaConsole.path.length >= 5")  # the path driven, drawn as it grows
    expect(page.get_by_text("pose", exact=True)).to_be_visible()
    expect(page.locator("#depth")).to_have_attribute("src", re.compile(r"^data:image/jpeg;base64,"))
    wait_until(page, "window.aroaConsole.stats.depths >= 3")


def test_adding_a_waypoint_in_the_form_drives_the_rover_there(console_runs, page, tmp_path):
    # Held at the first tick until the edit is in, then at the tick that applied it until the page
    # shows it: the rover cannot reach its one waypoint (and end the mission) first.
    cr = console_runs(mission_file(tmp_path, [[0, 0.8]]), pace=0.0, hold=lambda cr: True)
    page.goto(cr.url)
    expect(page.get_by_role("list", name="Waypoints ahead").locator("li")).to_have_count(1)
    page.get_by_label("Waypoint x").fill("0.4")
    page.get_by_label("Waypoint y").fill("0.8")
    page.get_by_role("button", name="Add waypoint").click()
    expect(page.locator("#reply")).to_have_text("waypoint (0.4, 0.8) added")
    cr.hold = lambda cr: len(cr.run.route) == 2  # on to the tick that applies the edit
    expect(page.get_by_role("list", name="Waypoints ahead").locator("li")).to_have_count(2)
    cr.release()
    result = cr.wait(90)
    assert result.arrived, result.reason
    assert result.route == [[0.0, 0.8], [0.4, 0.8]]
    true = cr.run.sim.true_pose
    assert math.hypot(true.x - 0.4, true.y - 0.8) <= 0.15
    expect(page.locator("#ended")).to_contain_text("arrived")


def test_a_waypoint_added_in_the_form_with_a_heading_and_a_snapshot(console_runs, page, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 0.8]]), pace=0.0, hold=lambda cr: True)
    page.goto(cr.url)
    page.get_by_label("Waypoint x").fill("0.4")
    page.get_by_label("Waypoint y").fill("0.8")
    page.get_by_label("Heading on arrival").fill("-90")
    page.get_by_label("Action").select_option("snapshot")
    page.get_by_role("button", name="Add waypoint").click()
    expect(page.locator("#reply")).to_have_text("waypoint (0.4, 0.8) added")
    cr.hold = lambda cr: len(cr.run.route) == 2
    expect(page.get_by_role("list", name="Waypoints ahead").locator("li").nth(1)).to_have_text(
        "(0.40, 0.80): heading -90\u00b0, snapshot")
    w = cr.run.route.points[1]
    assert (w.heading, w.wait, w.actions) == (-90.0, 0.0, ("snapshot",))


def test_an_edit_during_an_avoidance_applies_after_it(console_runs, page, tmp_path):
    # Held from the first tick of the avoidance until the edit is in: the page asks during it.
    cr = console_runs(MISSIONS / "box_avoidance.yaml", pace=0.0, hold=lambda cr: cr.run.avoiding)
    page.goto(cr.url)
    wait_until(page, "window.aroaConsole.state.flags && window.aroaConsole.state.flags.avoiding", timeout=60)
    page.get_by_label("Waypoint x").fill("0")
    page.get_by_label("Waypoint y").fill("2.3")
    page.get_by_role("button", name="Add waypoint").click()
    expect(page.locator("#reply")).to_have_text("waypoint (0, 2.3) added (applies after the avoidance under way)")
    cr.release()
    result = cr.wait(90)
    assert result.arrived, result.reason
    assert result.route == [[0.0, 2.0], [0.0, 2.3]] and result.inserted_waypoints
    edits = [e for e in cr.run.record.events if e.kind == "route_edit"]
    inserted = next(e for e in cr.run.record.events if e.kind == "waypoint_inserted")
    assert len(edits) == 1 and edits[0].t >= inserted.t  # applied once the avoidance had made its detour


def test_a_waypoint_clicked_on_the_map_is_added(console_runs, page, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 1.0]]), paused=True)
    page.goto(cr.url)
    expect(page.get_by_role("button", name="Resume")).to_be_visible()  # paused from the start
    box = page.locator("#map").bounding_box()
    # Where on the screen the point (0.5, 0.5) is drawn.
    px, py = page.evaluate("""() => { const c = document.getElementById('map'); const k = c.getBoundingClientRect().width / c.width;
                                      const [a, b] = window.aroaConsole.toPx(0.5, 0.5); return [a * k, b * k]; }""")
    page.mouse.click(box["x"] + px, box["y"] + py)
    assert float(page.get_by_label("Waypoint x").input_value()) == pytest.approx(0.5, abs=0.03)
    assert float(page.get_by_label("Waypoint y").input_value()) == pytest.approx(0.5, abs=0.03)
    page.get_by_role("button", name="Add waypoint").click()
    expect(page.get_by_role("list", name="Waypoints ahead").locator("li")).to_have_count(2)
    # Move the first one, delete the second: the route follows.
    page.get_by_label("Waypoint to change").select_option("0")
    page.get_by_label("Waypoint x").fill("0.2")
    page.get_by_label("Waypoint y").fill("0.9")
    page.get_by_role("button", name="Move waypoint").click()
    expect(page.get_by_role("list", name="Waypoints ahead").locator("li").first).to_have_text("(0.20, 0.90)")
    page.get_by_label("Waypoint to change").select_option("1")
    page.get_by_role("button", name="Delete waypoint").click()
    expect(page.get_by_role("list", name="Waypoints ahead").locator("li")).to_have_count(1)
    assert [(w.x, w.y) for w in cr.run.route.points] == [(0.2, 0.9)]


def test_a_bad_waypoint_is_refused_with_a_message_and_nothing_moves(console_runs, page, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 1.0]]), paused=True)
    page.goto(cr.url)
    expect(page.get_by_role("button", name="Resume")).to_be_visible()
    page.get_by_label("Waypoint x").fill("20000")
    page.get_by_label("Waypoint y").fill("1")
    page.get_by_role("button", name="Add waypoint").click()
    expect(page.get_by_role("alert")).to_contain_text("expected two numbers [x, y] within")
    page.wait_for_timeout(300)
    assert [(w.x, w.y) for w in cr.run.route.points] == [(0.0, 1.0)]
    assert not [c for c in cr.run.sim.rover.commands if c[1] != Command.STOP]  # paused: nothing moved


def test_stop_sends_stop_and_ends_the_mission(console_runs, page, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 2.0]]), hold=unwatched)
    page.goto(cr.url)
    wait_until(page, "window.aroaConsole.state.command && window.aroaConsole.state.command.sent.startsWith('FORWARD')")
    moving = len(cr.run.sim.rover.commands)
    assert cr.run.link.sent.command == Command.FORWARD
    page.get_by_role("button", name="Stop").click()
    result = cr.wait(10)
    assert "operator" in result.reason and not result.arrived
    assert result.last_command == "STOP"
    assert cr.run.link.sent.command == Command.STOP
    assert cr.run.sim.rover.commands[-1][1] == Command.STOP and len(cr.run.sim.rover.commands) > moving
    expect(page.locator("#ended")).to_contain_text("stopped by the operator")


def test_go_home_brings_the_rover_back_and_the_zones_are_drawn(console_runs, page, tmp_path):
    path = mission_file(tmp_path, [[0, 2.0]])
    path.write_text(path.read_text() + "zones: [{type: slow, polygon: [[1, 0], [2, 0], [2, 1]], speed: 0.05}]\n")
    # Held once 0.3 m out until the operator has asked: at full speed the rover would otherwise reach
    # its waypoint, and the mission end, before the page's click lands on a machine under load.
    cr = console_runs(path, pace=0.0, hold=lambda cr: unwatched(cr) or (
        cr.run.sim.true_pose.y > 0.3 and not cr.run.operator.home_asked))
    page.goto(cr.url)
    wait_until(page, "document.getElementById('map').dataset.zones === '1'")
    wait_until(page, "window.aroaConsole.state.pose && window.aroaConsole.state.pose[1] > 0.3")
    page.get_by_role("button", name="Go home").click()
    result = cr.wait(60)
    assert result.reason == "failed safely: the operator asked; back home" and result.home["reached"]
    assert result.last_command == "STOP" and math.hypot(cr.run.sim.true_pose.x, cr.run.sim.true_pose.y) < 0.3


def test_the_page_shows_what_each_waypoint_asks_and_the_lap(console_runs, page, tmp_path):
    path = mission_file(tmp_path, "[[0, 1.0], {x: 0, y: 1.5, heading: 90, wait: 2, action: snapshot}]")
    path.write_text(path.read_text() + "repeat: 3\n")
    cr = console_runs(path, paused=True, hold=unwatched)
    page.goto(cr.url)
    items = page.get_by_role("list", name="Waypoints ahead").locator("li")
    expect(items).to_have_count(2)
    expect(items.nth(1)).to_have_text("(0.00, 1.50): heading 90\u00b0, wait 2 s, snapshot")
    expect(page.get_by_text("lap 1 of 3, 0 done")).to_be_visible()


def test_pause_and_resume(console_runs, page, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 2.0]]), hold=unwatched)
    page.goto(cr.url)
    page.get_by_role("button", name="Pause").click()
    expect(page.get_by_role("button", name="Resume")).to_be_visible()
    assert cr.run.operator.paused
    page.get_by_role("button", name="Resume").click()
    expect(page.get_by_role("button", name="Pause")).to_be_visible()
    assert not cr.run.operator.paused


def test_read_only_page_has_no_controls(console_runs, page, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 1.0]]), read_only=True)
    page.goto(cr.url)
    expect(page.get_by_text("watch only")).to_be_visible()
    expect(page.get_by_role("button", name="Stop")).to_be_hidden()
    expect(page.get_by_role("button", name="Add waypoint")).to_be_hidden()
    assert page.get_by_role("list", name="Behaviour tree").locator("li").count() > 3


def test_a_browser_that_goes_away_changes_nothing(console_runs, browser, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 0.6]]), pace=0.5, hold=unwatched)
    ctx = browser.new_context()
    p = ctx.new_page()
    p.goto(cr.url)
    wait_until(p, "window.aroaConsole.stats.states > 3")
    ctx.close()
    result = cr.wait(60)
    assert result.arrived, result.reason


def test_the_page_without_token_asks_for_it(console_runs, page, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 1.0]]), paused=True)
    base = cr.url.split("?")[0]
    response = page.goto(base)
    assert response.status == 401
    expect(page.get_by_role("button", name="Stop")).to_have_count(0)
    page.get_by_label("Token").fill(cr.view.server.token)
    page.get_by_role("button", name="Open the console").click()
    expect(page.get_by_role("button", name="Stop")).to_be_visible()


def test_map_layer_draws_the_local_map(page):
    """The local map, when the tree keeps one, lies under the route where the mission frame says."""
    from dataclasses import replace

    from aroa_bt.app.console.server import ConsoleServer
    from aroa_bt.app.console.auth import new_token
    from aroa_bt.perception.local_map import MapSnapshot
    from aroa_bt.app.mission import load_mission
    from aroa_bt.app.rig import build_rig
    from aroa_bt.app.runner import Run

    mission = load_mission(MISSIONS / "u_circuit.yaml")
    run = Run(mission, build_rig(mission, fast=True))
    run.tick()
    grid = np.full((50, 50), 128, np.uint8)  # 2 x 2 m at 0.04 m from (-1, -0.5)
    grid[:, :] = 0
    iy, ix = int((1.0 + 0.5) / 0.04), int((0.5 + 1.0) / 0.04)  # the cell holding (0.5, 1.0)
    grid[iy - 2:iy + 3, ix - 2:ix + 3] = 255
    snap = replace(run.snapshot, local_map=MapSnapshot(grid, (-1.0, -0.5), 0.04, 1.0))
    server = ConsoleServer("127.0.0.1", 0, new_token())
    server.start()
    done = threading.Event()

    def keep_publishing() -> None:  # as the runner does every tick, whenever the page connects
        while not done.is_set():
            server.publish(snap)
            done.wait(0.1)

    publisher = threading.Thread(target=keep_publishing, daemon=True)
    try:
        server.run = run
        publisher.start()
        page.goto(server.url)
        # The map image decodes on its own time: wait for a drawing that has it in.
        wait_until(page, "document.getElementById('map').dataset.mapStamp === '1'")

        def shade(x: float, y: float) -> int:
            return page.evaluate(f"""() => {{ const c = document.getElementById('map');
                const [a, b] = window.aroaConsole.toPx({x}, {y});
                return c.getContext('2d').getImageData(Math.round(a), Math.round(b), 1, 1).data[0]; }}""")

        assert shade(0.5, 1.0) < 40  # occupied: black
        assert shade(0.8, 0.3) > 200  # free: white
    finally:
        done.set()
        publisher.join(2.0)
        server.finish(None, linger_s=0.1)
        run.rig.close()


@pytest.mark.skipif(not os.environ.get("AROA_CONSOLE_SCREENSHOT"), reason="set AROA_CONSOLE_SCREENSHOT=PNG to save one")
def test_screenshot_mid_avoidance(console_runs, page):
    """Two pictures: the avoidance deciding (the box in the depth image), then the detour driven."""
    out = Path(os.environ["AROA_CONSOLE_SCREENSHOT"])
    cr = console_runs(MISSIONS / "box_avoidance.yaml")
    page.goto(cr.url)
    wait_until(page, "window.aroaConsole.state.flags && window.aroaConsole.state.flags.avoiding "
                     "&& window.aroaConsole.state.clock.t > 1.3", timeout=60)
    page.wait_for_timeout(150)
    page.screenshot(path=str(out), full_page=True)
    # On the detour: an inserted waypoint ahead and the rover beside the box.
    wait_until(page, "window.aroaConsole.state.route && window.aroaConsole.state.route.points.some(p => p[2]) "
                     "&& Math.abs(window.aroaConsole.state.pose[0]) > 0.3", timeout=60)
    expect(page.get_by_role("list", name="Waypoints ahead")).to_contain_text("inserted by the avoidance")
    page.screenshot(path=str(out.with_name(out.stem + "_detour" + out.suffix)), full_page=True)


def test_the_page_fits_a_phone(console_runs, browser, tmp_path):
    cr = console_runs(mission_file(tmp_path, [[0, 1.0]]), paused=True)
    ctx = browser.new_context(viewport={"width": 390, "height": 844}, device_scale_factor=3, is_mobile=True,
                              has_touch=True)
    p = ctx.new_page()
    try:
        p.goto(cr.url)
        wait_until(p, "window.aroaConsole.stats.states > 2")
        assert p.evaluate("document.documentElement.scrollWidth") <= 390  # nothing wider than the screen
        p.mouse.wheel(0, 1500)
        p.wait_for_timeout(200)
        stop = p.get_by_role("button", name="Stop").bounding_box()
        assert stop is not None and 0 <= stop["y"] and stop["y"] + stop["height"] <= 844  # still on screen
        assert p.locator("#map").bounding_box()["width"] >= 300
    finally:
        ctx.close()
