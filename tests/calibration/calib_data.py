"""Where the calibration tests find the shared real data, and the board they render."""

from __future__ import annotations

from pathlib import Path

from aroa_bt.calibration.chessboard import Board

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
OPENCV_BOARDS = DATA / "chessboard_opencv"
KINECT2 = DATA / "kinect2_calibration"

#: The rendered board: 9x6 inner corners, 25 mm squares.
BOARD = Board(9, 6, 0.025)
