"""A mission on the hardware drivers: the Arduino link and recorded frames, on the wall clock.

A rover that never answers the handshake is never trusted: the executive holds STOP and the mission
ends as a safe failure at its time limit.
"""

from __future__ import annotations

import json

import numpy as np

from aroa_bt.cli import main


def test_silent_rover_is_never_moved(tmp_path):
    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(3):
        np.save(frames / f"{i:04d}.npy", np.full((424, 512), 2.0, np.float32))
    mission = tmp_path / "m.yaml"
    mission.write_text(
        "waypoints: [[0, 1]]\n"
        "rover: {driver: arduino, port: 'loop://', baud: 57600}\n"
        "camera: {driver: replay, source: frames, loop: true}\n"
        "params: {time_limit: 1.5}\n")
    out = tmp_path / "r.json"
    assert main(["run", str(mission), "--view", "log", "--result", str(out)]) == 1
    result = json.loads(out.read_text())
    assert result["reason"] == "time limit: not arrived after 1.5 s"
    assert set(result["commands"]) == {"STOP"} and result["last_command"] == "STOP"
    assert result["final_error_true_m"] is None and result["collisions"] is None
