"""The views: the live tree with statuses and the rover panel; the event log."""

from __future__ import annotations

import io
from pathlib import Path

from rich.console import Console

from aroa_bt.mission import load_mission
from aroa_bt.rig import build_rig
from aroa_bt.runner import Run
from aroa_bt.view import LiveView, LogView, make_view

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def test_live_view_draws_the_running_branch_and_the_rover():
    mission = load_mission(MISSIONS / "box_avoidance.yaml")
    run = Run(mission, build_rig(mission, fast=True, seed=1))
    console = Console(file=io.StringIO(), width=200, force_terminal=True, record=True)
    view = LiveView(console, max_fps=1e9)
    view.start(run)
    for _ in range(90):  # 3 s: stopped at the box, confirming
        run.tick()
        view.update(run)
        run.clock.sleep(1 / 30)
    text = console.export_text()
    assert "* ConfirmStatic" in text and "✓ ObstacleAhead" in text and "- InsertWaypoint" in text
    assert "pose true" in text and "route" in text and "obstacle at 0.89 m" in text
    assert "command   STOP" in text
    run.link.stop()


def test_log_view_prints_events_and_the_summary():
    mission = load_mission(MISSIONS / "box_avoidance.yaml")
    run = Run(mission, build_rig(mission, fast=True, seed=1))
    out = io.StringIO()
    result = run.execute(LogView(out))
    lines = out.getvalue().splitlines()
    assert lines[0] == "mission Box avoidance: tree aroa.xml, 1 waypoints"
    assert any("static: avoiding right" in line for line in lines)
    assert any(line.startswith("[") and "new waypoint (" in line for line in lines)
    assert lines[-4].startswith("ARRIVED") and result.arrived


def test_log_is_the_default_off_a_terminal():
    assert isinstance(make_view(None, Console(file=io.StringIO())), LogView)
    assert isinstance(make_view(None, Console(file=io.StringIO(), force_terminal=True)), LiveView)
