"""Shared fixtures of the perception tests: where the real reference data lives."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import pytest

#: ../shared/data from the project root (never copied into the project).
DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


@pytest.fixture
def data_file() -> Callable[..., Path]:
    """``data_file("folder", "name")``: a file of the real reference data, or skip the test."""

    def get(*parts: str) -> Path:
        p = DATA.joinpath(*parts)
        if not p.exists():
            pytest.skip(f"real reference data not found at {p} (../shared/data beside the project)")
        return p

    return get
