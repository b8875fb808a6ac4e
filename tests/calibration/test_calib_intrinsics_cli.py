"""``aroa calibrate intrinsics`` end to end: report, JSON, camera files, coverage plot, bad input."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from aroa_bt.perception.camera_model import load_camera_model
from calib_cli import run

BASE = ["calibrate", "intrinsics"]
BOARD_ARGS = ["--board", "9x6", "--square", "0.025"]


def test_json_report_camera_file_and_plot(opencv_images, tmp_path, capsys):
    out, plot = tmp_path / "cam.yaml", tmp_path / "coverage.png"
    code = run(BASE + [str(p) for p in opencv_images] + BOARD_ARGS
               + ["--fix-aspect", "--json", "--out", str(out), "--plot", str(plot)])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert {"fx", "fy", "cx", "cy", "dist", "rms", "used", "rejected"} <= set(report)
    assert report["used"] == [p.name for p in opencv_images] and report["rejected"] == []
    assert len(report["dist"]) == 5 and report["rms"] < 0.45
    model = load_camera_model(out)
    assert model.fx == pytest.approx(report["fx"]) and model.cy == pytest.approx(report["cy"])
    assert (model.width, model.height) == (640, 480)
    assert model.dist == pytest.approx(tuple(report["dist"]))
    picture = cv2.imread(str(plot))
    assert picture is not None and picture.shape == (480, 640, 3)
    # The middle of the image, where every view has corners, is drawn green; a corner of the
    # image, where none has, red (BGR).
    mid, corner = picture[240 + 30, 320 + 30], picture[470, 630]
    assert mid[1] > mid[2] and corner[2] > corner[1]


def test_iai_camera_file(synthetic_views, true_camera, tmp_path, capsys):
    out = tmp_path / "calib_ir.yaml"
    paths = [str(p) for p in synthetic_views[0][:12]]
    assert run(BASE + paths + BOARD_ARGS + ["--terms", "4", "--out", str(out), "--format", "iai"]) == 0
    assert out.read_text().startswith("%YAML:1.0")
    model = load_camera_model(out)
    assert abs(model.fx / true_camera.model.fx - 1) < 0.005
    assert model.dist[4] == 0.0
    text = capsys.readouterr().out
    assert "RMS reprojection error" in text and "view00.png" in text


def test_rejections_are_reported(synthetic_views, tmp_path, capsys):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    paths = [str(p) for p in synthetic_views[0][:4]] + [str(blank)]
    assert run(BASE + paths + BOARD_ARGS + ["--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["rejected"] == ["blank.png"]
    assert "no 9x6 board found" in report["rejected_reasons"]["blank.png"]


def test_no_board_in_any_image_writes_nothing(tmp_path, capsys):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    out, plot = tmp_path / "cam.yaml", tmp_path / "cov.png"
    assert run(BASE + [str(blank)] * 3 + BOARD_ARGS + ["--out", str(out), "--plot", str(plot)]) == 2
    err = capsys.readouterr().err
    assert "no chessboard found in any image" in err and "blank.png" in err
    assert not out.exists() and not plot.exists()


def test_images_of_different_sizes_write_nothing(synthetic_views, tmp_path, capsys):
    a = synthetic_views[0][0]
    b = tmp_path / "big.png"
    cv2.imwrite(str(b), cv2.resize(cv2.imread(str(a)), (800, 600)))
    out = tmp_path / "cam.yaml"
    assert run(BASE + [str(a), str(b)] + BOARD_ARGS + ["--out", str(out)]) == 2
    assert "different sizes: 640x480 (1), 800x600 (1)" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (["--board", "9-6", "--square", "0.025"], "--board: expected COLSxROWS"),
    (["--board", "9x6", "--square", "-1"], "--square: expected a square size > 0"),
])
def test_bad_options(synthetic_views, capsys, args, message):
    assert run(BASE + [str(synthetic_views[0][0])] + args) == 2
    assert message in capsys.readouterr().err


def test_an_output_folder_that_does_not_exist(synthetic_views, tmp_path, capsys):
    out = tmp_path / "missing" / "cam.yaml"
    assert run(BASE + [str(p) for p in synthetic_views[0][:3]] + BOARD_ARGS + ["--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err
