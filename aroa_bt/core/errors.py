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
        # An argument given on the command line has no file: the key (e.g. --depth) says where.
        where = ": ".join(x for x in (self.file, key) if x)
        super().__init__(f"{where}: {message}" if where else message)


class Interrupted(KeyboardInterrupt):
    """An end of the mission asked for from outside, like Ctrl-C but saying what it was (SIGTERM,
    SIGHUP, the output closed). A KeyboardInterrupt, so every path that stops the rover on Ctrl-C
    stops it on these too."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class DeviceError(Exception):
    """A device the mission needs cannot be used: a serial port that does not open, for example.

    The message names the device and the cause. Raised before anything has moved, while the
    drivers are opened; the runner reports it and ends with exit 1.
    """

    def __init__(self, device: str, message: str) -> None:
        self.device = device
        self.detail = message
        super().__init__(f"{device}: {message}")
