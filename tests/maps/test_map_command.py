"""``aroa map show``: what a map holds, drawn in the terminal and as a PNG; a bad map file is exit 2
with the file and the key in the message."""

from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import pytest

from aroa_bt.cli import EXIT_BAD_INPUT, main
from aroa_bt.perception.map_file import write_map


@pytest.fixture
def office(tmp_path):
    """A 2 x 1.2 m map from (-1, -0.4) at 0.04 m: free floor below y = 0, a wall along y = 0 .. 0.04
    across the whole map, unknown above it, one occupied cell in the corner (the origin's)."""
    l = np.zeros((30, 50), np.float32)
    l[:10] = -2.0
    l[10] = 3.0
    l[0, 0] = 3.0
    path = tmp_path / "office.yaml"
    write_map(path, l, (-1.0, -0.4), 0.04)
    return path


def test_show_prints_size_resolution_origin_and_fractions(office, capsys):
    assert main(["map", "show", str(office)]) == 0
    out = capsys.readouterr().out
    assert f"{office}: image office.pgm, mode trinary" in out
    assert "50 x 30 cells of 0.04 m: 2.00 m along x, 1.20 m along y" in out
    assert "origin (lower-left corner): x -1.000 m, y -0.400 m" in out
    assert "spans x -1.00 .. 1.00 m, y -0.40 .. 0.80 m" in out
    # 499 free (10 rows but the corner), 51 occupied, 950 unknown of 1500 cells.
    assert "known 36.7 %: free 33.3 %, occupied 3.4 %" in out and "unknown 63.3 %" in out


def test_show_draws_the_map_with_y_up(office, capsys):
    main(["map", "show", str(office)])
    lines = capsys.readouterr().out.splitlines()
    drawing = [ln for ln in lines if ln and set(ln) <= set("#.+ ")]
    # 50 x 30 cells fit one character per cell across and two up: 15 rows of 50.
    assert len(drawing) == 15 and all(len(ln) == 50 for ln in drawing)
    assert drawing[-1] == "#" + "." * 49  # the bottom row: the corner's obstacle, then floor
    assert drawing[-5] == "." * 50  # rows iy 0..9 are free
    wall = drawing[-6]  # iy 10 (and 11, unknown): the wall, with the mission origin on it
    assert wall == "#" * 25 + "+" + "#" * 24
    assert all(set(ln) == {" "} for ln in drawing[:-6])  # unknown above the wall
    assert "# occupied, . free, blank unknown, + the origin (0, 0)" in "\n".join(lines)


def test_a_big_map_fits_the_terminal(tmp_path, capsys):
    l = np.full((700, 1300), -2.0, np.float32)
    write_map(tmp_path / "big.yaml", l, (0.0, 0.0), 0.04)
    main(["map", "show", str(tmp_path / "big.yaml")])
    drawing = [ln for ln in capsys.readouterr().out.splitlines() if ln and set(ln) <= set(".")]
    assert 0 < len(drawing) <= 32 and all(len(ln) <= 78 for ln in drawing)


def test_plot_writes_a_png_with_the_map_on_it(office, tmp_path, capsys):
    png = tmp_path / "map.png"
    assert main(["map", "show", str(office), "--plot", str(png)]) == 0
    assert f"wrote {png}" in capsys.readouterr().out
    img = cv2.imread(str(png))
    assert img is not None and img.shape == (800, 800, 3)
    colours = {tuple(int(c) for c in px) for px in img.reshape(-1, 3)[::7]}
    assert {(0, 0, 0), (254, 254, 254), (205, 205, 205)} <= colours  # occupied, free, unknown


def test_plot_path_is_checked_before_the_map_is_read(office, tmp_path, capsys):
    code = main(["map", "show", str(office), "--plot", str(tmp_path / "no" / "map.png")])
    assert code == EXIT_BAD_INPUT
    assert "the folder" in capsys.readouterr().err


def test_a_bad_map_is_exit_2_with_the_file_and_the_key(office, capsys):
    office.write_text(office.read_text().replace("free_thresh: 0.196", "free_thresh: 1.2"))
    assert main(["map", "show", str(office)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"aroa: error: {office}: free_thresh: expected a probability 0..1, got 1.2" in err


def test_a_truncated_image_is_exit_2_naming_the_image(office, capsys):
    pgm = office.with_suffix(".pgm")
    pgm.write_bytes(pgm.read_bytes()[:-10])
    assert main(["map", "show", str(office)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"{office}: image: {pgm}: truncated" in err


def test_the_installed_command(office):
    r = subprocess.run([sys.executable, "-m", "aroa_bt.cli", "map", "show", str(office)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and "50 x 30 cells" in r.stdout, r.stderr
    r = subprocess.run([sys.executable, "-m", "aroa_bt.cli", "map", "show", str(office.with_name("gone.yaml"))],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "gone.yaml: map file not found" in r.stderr


def test_help_imports_no_opencv(tmp_path):
    code = ("import sys\nfrom aroa_bt.cli import main\ntry:\n    main(['map', 'show', '--help'])\n"
            "except SystemExit:\n    pass\nprint([m for m in ('cv2', 'numpy') if m in sys.modules], file=sys.stderr)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.stderr.strip().splitlines()[-1] == "[]" and "YAML" in r.stdout
