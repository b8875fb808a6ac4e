"""The formats tests need the formats extra (mcap, rosbags): without it they skip, saying so."""

from __future__ import annotations

import pytest

pytest.importorskip("mcap", reason="the formats extra is not installed: pip install -e '.[formats]'")
pytest.importorskip("rosbags", reason="the formats extra is not installed: pip install -e '.[formats]'")
