"""The views: the live tree at 80x24 with the rover panel and the map; the event log; the summary."""

from __future__ import annotations

import re

import dataclasses
import io
from pathlib import Path

import py_trees
import pytest
from rich.console import Console

from aroa_bt.drivers.rover import Command
from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.runner import Result, Run
from aroa_bt.app.snapshot import NodeState
from aroa_bt.app.tree import resolve_tree
from aroa_bt.app.view import LiveView, LogView, make_view, summary_lines, tree_lines

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
S = py_trees.common.Status


def small_console() -> Console:
    return Console(file=io.StringIO(), width=80, height=24, force_terminal=True, record=True)


def box_run(tree: str = "aroa") -> Run:
    mission = load_mission(MISSIONS / "box_avoidance.yaml")
    mission = dataclasses.replace(mission, tree=resolve_tree(tree))
    return Run(mission, build_rig(mission, fast=True, seed=1))


def frame(view: LiveView, run: Run) -> list[str]:
    """One frame as the terminal shows it."""
    console = view.console
    console.print(view.render(run))
    lines = console.export_text(clear=True).splitlines()
    return lines


def tick_until(run: Run, cond, limit: int = 3000) -> None:
    for _ in range(limit):
        run.tick()
        if cond(run.snapshot):
            return
        run.clock.sleep(1 / 30)
    raise AssertionError("the condition never held")


def running(snap, name: str) -> bool:
    return any(n.name == name and n.status == S.RUNNING for n in snap.nodes)


def fits(lines: list[str]) -> None:
    assert len(lines) <= 24 and all(len(line) <= 80 for line in lines), "\n".join(lines)


def test_at_80x24_the_running_branch_is_on_screen_while_driving():
    run = box_run()
    view = LiveView(small_console())
    tick_until(run, lambda s: running(s, "DriveForward") and s.sent.command == Command.FORWARD)
    lines = frame(view, run)
    text = "\n".join(lines)
    fits(lines)
    for name in ("* AROA", "* FollowPath", "* Steer", "* DriveForward"):
        assert name in text, text
    assert "idle:" in text  # idle branches folded
    assert f"command FORWARD {run.snapshot.sent.parameter:.2f} m/s" in text  # 0.10, or 0.15 cruising
    # The detour first (at 80 columns the goal after it may be cut off)
    assert re.search(r"route   2 waypoints: \(-?\d\.\d\d, \d\.\d\d[)…]", text), text
    # The rover heading off +y to the side it goes round (↖ or ↗), the box, the detour.
    assert ("↗" in text or "↖" in text) and "#" in text and "*" in text
    run.link.stop()


def test_at_80x24_the_avoidance_shows_with_units():
    run = box_run()
    view = LiveView(small_console())
    tick_until(run, lambda s: running(s, "ConfirmStatic") and s.t > 0.5)
    text = "\n".join(lines := frame(view, run))
    fits(lines)
    assert "* ConfirmStatic" in text and "* Avoidance" in text and "command STOP" in text
    tick_until(run, lambda s: s.sent is not None and s.sent.command in (Command.TURN_LEFT, Command.TURN_RIGHT))
    sent = run.snapshot.sent
    text = "\n".join(frame(view, run))
    assert f"command {sent.command.name} {sent.parameter:.1f} deg" in text
    run.link.stop()


def test_at_80x24_a_tree_without_a_map_draws_the_scan():
    run = box_run("gauss")
    assert run.snapshot is None
    view = LiveView(small_console())
    tick_until(run, lambda s: s.t > 0.5)
    assert run.snapshot.local_map is None
    text = "\n".join(lines := frame(view, run))
    fits(lines)
    assert "scan 0.15 m/char" in text and "#" in text
    run.link.stop()


@pytest.mark.parametrize("tree", ["aroa", "thesis"])
def test_at_80x24_every_running_node_is_on_screen_all_mission_long(tree):
    run = box_run(tree)
    view = LiveView(small_console())
    frames = 0
    for i in range(30 * 40):
        status = run.tick()
        if i % 10 == 0:
            lines = frame(view, run)
            fits(lines)
            text = "\n".join(lines)
            for n in run.snapshot.nodes:
                if n.status == S.RUNNING:
                    assert f"* {n.name}" in text, (n.name, text)
            frames += 1
        if status != S.RUNNING:
            break
        run.clock.sleep(1 / 30)
    assert status == S.SUCCESS and frames > 20
    run.link.stop()


def test_the_final_frame_keeps_the_node_states():
    run = box_run()
    console = small_console()
    result = run.execute(LiveView(console, max_fps=1.0))
    assert result.arrived
    text = console.export_text()
    last = text[text.rindex("╭─ tree"):]
    assert "ARRIVED" in last.splitlines()[0]
    assert "✓ MissionComplete" in last and "✓ AROA" in last
    assert "- MissionComplete" not in last
    assert "ARRIVED: arrived: every waypoint reached" in last
    fits(last[:last.index("ARRIVED: arrived")].splitlines())


def test_folding_keeps_every_running_node_within_the_lines():
    # A chain 1 (running) with 40 idle leaves and a deep running branch at the end.
    nodes = [NodeState(1, "Root", "Sequence", S.RUNNING, "", 0)]
    nodes += [NodeState(len(nodes) + 1, f"Leaf{i}", "Action", S.SUCCESS, "", 1) for i in range(40)]
    for d in range(1, 9):
        nodes.append(NodeState(len(nodes) + 1, f"Deep{d}", "Sequence", S.RUNNING, "", d))
    for n in (22, 10):
        lines = [t.plain for t in tree_lines(nodes, n)]
        assert len(lines) <= n and lines[0] == "* Root"
        assert all(f"* Deep{d}" in "\n".join(lines) for d in range(1, 9)), lines
    assert [t.plain for t in tree_lines(nodes, 10)][1].strip().startswith("✓✓✓")  # the leaves share a line
    # Fewer lines than running nodes: the root and the deepest ones
    lines = [t.plain.strip() for t in tree_lines(nodes, 5)]
    assert lines == ["* Root", "⋮ 6 lines more", "* Deep6", "* Deep7", "* Deep8"]
    assert len(tree_lines(nodes)) == len(nodes)  # no limit: the whole tree


def test_log_view_prints_events_and_the_summary():
    mission = load_mission(MISSIONS / "box_avoidance.yaml")
    run = Run(mission, build_rig(mission, fast=True, seed=1))
    out = io.StringIO()
    result = run.execute(LogView(out))
    lines = out.getvalue().splitlines()
    assert lines[0] == "mission Box avoidance: tree aroa.xml, 1 waypoint"
    assert any(re.search(r"static: avoiding (left|right)", line) for line in lines)
    assert any(line.startswith("[") and "new waypoint" in line for line in lines)
    assert lines[-4].startswith("ARRIVED") and result.arrived
    assert "None" not in "\n".join(lines[-4:])


def test_the_summary_says_what_is_not_known():
    r = Result(arrived=False, reason="failed safely: no pose", sim_time_s=1.0, wall_time_s=1.0, ticks=3,
               path_length_m=0.0, final_error_est_m=None, final_error_true_m=None, collisions=None,
               min_clearance_m=None, inserted_waypoints=[[0.5, 1.2]], stops=0, static_confirmations=0,
               commands={"STOP": 2})
    text = "\n".join(summary_lines(r))
    assert "None" not in text and "estimated not known" in text
    assert "inserted 1 (0.50, 1.20), commands 2 (STOP 2)" in text


def test_log_is_the_default_off_a_terminal():
    assert isinstance(make_view(None, Console(file=io.StringIO())), LogView)
    assert isinstance(make_view(None, Console(file=io.StringIO(), force_terminal=True)), LiveView)


def test_the_live_view_draws_only_from_the_snapshot():
    """The true pose and the events come from the snapshot, not from the simulator or the record
    (which the tick thread changes while the view draws on its own thread)."""
    from aroa_bt.drivers.rover import Pose
    from aroa_bt.core.record import Event

    run = box_run()
    view = LiveView(small_console())
    tick_until(run, lambda s: s.t > 0.3)
    run.snapshot = dataclasses.replace(run.snapshot, true_pose=Pose(1.23, -0.45, 67.0),
                                       events=(Event(0.2, "static", "only in the snapshot"),))
    run.record.event("static", "an event the snapshot does not hold")
    text = "\n".join(frame(view, run))
    assert "true    +1.23, -0.45 m +67.0 deg" in text, text
    assert "only in the snapshot" in text and "does not hold" not in text
    run.link.stop()


def test_the_terminal_map_draws_what_the_map_that_lasts_holds_beyond_the_window():
    import numpy as np

    from aroa_bt.app.view import map_lines
    from aroa_bt.perception.local_map import MapSnapshot

    run = box_run()
    tick_until(run, lambda s: s.t > 0.5)
    snap = run.snapshot
    assert snap.lasting_map is not None  # the default tree keeps one
    res = 0.04
    grid = np.full((100, 100), 128, np.uint8)
    grid[60:62, 40:60] = 255  # a wall 0.4-0.48 m beyond y = 2, across x = -0.4..0.4
    grid[:60, 40:60] = 0
    lasting = MapSnapshot(grid, (-2.0, 0.0), res, 0.0)
    lines = [line.plain for line in map_lines(dataclasses.replace(snap, local_map=None, lasting_map=lasting),
                                              run.params, 30, 12, 0.15)]
    assert any("#" in line for line in lines) and any("." in line for line in lines), "\n".join(lines)
    run.link.stop()
