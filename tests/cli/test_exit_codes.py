"""``aroa run``'s exit code for an exception nothing handles: 70 (EX_SOFTWARE), after STOP was sent;
never 1, the code of a mission that failed safely (the service does not start that one again)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from aroa_bt.behaviours import path
from aroa_bt.cli import EXIT_SOFTWARE, main

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "nothing_in_front.yaml"

pytestmark = pytest.mark.slow


def test_an_unexpected_error_in_a_behaviour_exits_70_after_stop(tmp_path, monkeypatch, capsys):
    calls = {"n": 0}
    update = path.WaypointReached.update

    def failing_update(self):  # a bug that shows 2 s into the run, the rover driving by then
        calls["n"] += 1
        if calls["n"] > 60:
            raise ZeroDivisionError("a bug in a behaviour")
        return update(self)

    monkeypatch.setattr(path.WaypointReached, "update", failing_update)
    result = tmp_path / "r.json"
    code = main(["run", str(MISSION), "--fast", "--view", "quiet", "--result", str(result)])
    err = capsys.readouterr().err
    r = json.loads(result.read_text())
    assert code == EXIT_SOFTWARE == 70, err
    assert r["error"] and not r["arrived"] and "ZeroDivisionError: a bug in a behaviour" in r["reason"]
    assert r["commands"].get("FORWARD", 0) >= 1  # it was moving ...
    assert r["last_command"] == "STOP"  # ... and the last word to the rover was STOP


def test_an_unexpected_error_outside_the_tick_exits_70(tmp_path, monkeypatch, capsys):
    import aroa_bt.app.rig

    def broken(*args, **kwargs):
        raise AttributeError("a bug before the run")

    monkeypatch.setattr(aroa_bt.app.rig, "build_rig", broken)
    assert main(["run", str(MISSION), "--fast", "--view", "quiet"]) == EXIT_SOFTWARE
    err = capsys.readouterr().err
    assert "AttributeError: a bug before the run" in err and "unexpected error" in err
