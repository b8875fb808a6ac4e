"""Errors a person can act on: which file, which key, what was expected."""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """A mission, tree, world, waypoints or parameter input that cannot be used.

    The message names the file, the key (or line or node) and what was expected, so the user can
    fix it without reading code. Nothing moves when one is raised: the runner checks all inputs
    before it opens a driver.
    """

    def __init__(self, file: str | Path | None, key: str | None, message: str) -> None:
        self.file = str(file) if file is not None else None
        self.key = key
        self.detail = message
        where = self.file or "<input>"
        if key:
            where += f": {key}"
        super().__init__(f"{where}: {message}")
