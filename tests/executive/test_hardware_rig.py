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
    # The pre-mission checks refuse this rover (no handshake); skipped, the tree itself holds STOP.
    assert main(["run", str(mission), "--view", "log", "--skip-checks", "--result", str(out)]) == 1
    result = json.loads(out.read_text())
    assert result["reason"] == "time limit: not arrived after 1.5 s"
    assert set(result["commands"]) == {"STOP"} and result["last_command"] == "STOP"
    assert result["final_error_true_m"] is None and result["collisions"] is None


def test_calibration_files_reach_the_detection(tmp_path):
    from aroa_bt.app.mission import load_mission
    from aroa_bt.perception.camera_model import KINECT2_IR, save_camera_model
    from aroa_bt.perception.depth_correction import DepthCorrection
    from aroa_bt.app.rig import build_rig

    frames = tmp_path / "frames"
    frames.mkdir()
    np.save(frames / "0000.npy", np.full((424, 512), 2.0, np.float32))
    cam = KINECT2_IR.__class__(512, 424, 360.0, 361.0, 256.0, 212.0)
    save_camera_model(cam, tmp_path / "ir.yaml")
    DepthCorrection(-0.02375, 0.01, 0.0, 0.0).save(tmp_path / "depth.yaml")
    (tmp_path / "m.yaml").write_text(
        "waypoints: [[0, 1]]\nrover: {driver: arduino, port: 'loop://'}\n"
        "camera: {driver: replay, source: frames, calibration: ir.yaml, depth_correction: depth.yaml}\n")
    rig = build_rig(load_mission(tmp_path / "m.yaml"))
    try:
        det = rig.obstacles.detector
        assert det.camera == cam
        assert det.correction == DepthCorrection(-0.02375, 0.01, 0.0, 0.0)
    finally:
        rig.close()


def test_a_bad_depth_correction_is_found_before_the_kinect_opens(tmp_path, monkeypatch):
    import pytest

    import aroa_bt.drivers.kinect2 as kinect2
    from aroa_bt.core.errors import InputError
    from aroa_bt.app.mission import load_mission
    from aroa_bt.app.rig import build_rig

    opened = []
    monkeypatch.setattr(kinect2, "Kinect2Camera", lambda *a, **k: opened.append(a) or pytest.fail("opened"))
    (tmp_path / "depth.yaml").write_text("model: linear_depth_bias\na: lots\n")
    (tmp_path / "m.yaml").write_text(
        "waypoints: [[0, 1]]\nrover: {driver: arduino, port: 'loop://'}\n"
        "camera: {driver: kinect2, depth_correction: depth.yaml}\n")
    mission = load_mission(tmp_path / "m.yaml")
    with pytest.raises(InputError) as e:
        build_rig(mission)
    assert e.value.key == "a" and opened == []


def test_a_replay_rate_that_is_not_positive_is_an_input_error(tmp_path):
    import pytest

    from aroa_bt.core.errors import InputError
    from aroa_bt.app.mission import load_mission

    for rate in ("0", "-5", ".nan", "fast"):
        (tmp_path / "m.yaml").write_text(
            "waypoints: [[0, 1]]\nrover: {driver: arduino, port: 'loop://'}\n"
            f"camera: {{driver: replay, source: frames, rate: {rate}}}\n")
        with pytest.raises(InputError) as e:
            load_mission(tmp_path / "m.yaml")
        assert e.value.key == "camera.rate" and "Hz" in str(e.value)
