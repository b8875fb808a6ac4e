"""Waiting on what runs on wall-clock time: a link's thread, a pty's peer, simavr, a mission's thread."""

from __future__ import annotations

import time
from typing import Callable


def wait_until(cond: Callable[[], object], timeout: float = 10.0, step: float = 0.01) -> bool:
    """True once ``cond()`` is; False if it is not within ``timeout`` s (generous: a loaded machine
    is slow, and a passing test waits only as long as it has to)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return bool(cond())
