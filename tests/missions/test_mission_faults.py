"""The simulator's faults against the whole executive: each ends in STOP, and in a safe failure
when the rover's pose can no longer be trusted."""

from __future__ import annotations

from pathlib import Path

import pytest

from aroa_bt.drivers.rover import Command
from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.runner import Run

pytestmark = pytest.mark.slow


def fly(tmp_path: Path, faults: str, waypoints: str = "[[0, 2]]", params: str = "{}"):
    (tmp_path / "w.yaml").write_text(f"obstacles: []\nfaults: {faults}\n")
    (tmp_path / "m.yaml").write_text(f"waypoints: {waypoints}\nworld: w.yaml\nparams: {params}\n")
    mission = load_mission(tmp_path / "m.yaml")
    rig = build_rig(mission, fast=True, seed=3)
    run = Run(mission, rig)
    return run.execute(), run, rig.sim


def stopped_after(sim, t: float) -> bool:
    """The first command the rover got at or after ``t`` was STOP."""
    later = [c for ts, c, _ in sim.rover.commands if ts >= t]
    return bool(later) and later[0] == Command.STOP


def test_pose_freeze_after_a_turn_ends_the_mission_safely(tmp_path):
    result, run, sim = fly(tmp_path, "{pose_freeze_after_turn: {turn: 1}}", "[[1, 1], [1, 2]]")
    assert not result.arrived and result.reason.startswith("failed safely: pose not updating")
    assert result.last_command == "STOP" and result.collisions == 0


def test_telemetry_dropout_holds_stop_then_resumes(tmp_path):
    result, run, sim = fly(tmp_path, "{telemetry_dropout: {start: 5, duration: 2}}")
    assert result.arrived
    stops = [e for e in run.record.events if e.text.startswith("stop: pose stale")]
    assert stops and 5.45 <= stops[0].t <= 5.6  # the last report before 5 s, plus the 0.5 s timeout
    assert stopped_after(sim, stops[0].t)
    assert any(e.text == "safe again: resuming" and e.t >= 6.99 for e in run.record.events)


def test_blind_camera_holds_stop_then_resumes(tmp_path):
    result, run, sim = fly(tmp_path, "{camera_blind: {start: 4, duration: 3}}")
    assert result.arrived
    # Every pixel invalid: the camera's own judgement ("no valid depth") holds the rover.
    stop = next(e for e in run.record.events if e.text.startswith("stop: camera"))
    assert 3.99 <= stop.t <= 4.1 and stopped_after(sim, stop.t)


def test_link_fault_holds_stop(tmp_path):
    result, run, sim = fly(tmp_path, "{link_fault: {start: 4, duration: 2}}")
    assert result.arrived
    stop = next(e for e in run.record.events if e.text.startswith("stop: rover link"))
    assert 3.99 <= stop.t <= 4.1 and stopped_after(sim, stop.t)


def test_camera_drops_and_encoder_glitches_still_arrive(tmp_path):
    result, run, sim = fly(tmp_path, "{camera_drop: {rate: 0.2}, encoder_glitch: {rate: 0.05}}")
    assert result.arrived and result.collisions == 0 and result.final_error_est_m <= 0.1


def test_blind_for_good_fails_safely_without_moving(tmp_path):
    # Held stopped past hold_timeout (10 s), well before the time limit: a safe failure saying why.
    result, run, sim = fly(tmp_path, "{camera_blind: {start: 0}}", params="{time_limit: 60}")
    assert not result.arrived and result.reason.startswith("failed safely: held stopped for 10 s: camera")
    assert result.sim_time_s < 12
    assert {c for _, c, _ in sim.rover.commands} == {Command.STOP}
