"""A real mission on the simulator with the console attached (helpers the console tests import)."""

from __future__ import annotations

import io
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from aroa_bt.app.console.auth import new_token
from aroa_bt.app.console.view import ConsoleView
from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.runner import Result, Run
from aroa_bt.testing.waiting import wait_until

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


@dataclass
class ConsoleRun:
    """A mission running on its own thread with the console serving it."""

    run: Run
    view: ConsoleView
    thread: threading.Thread
    result: Result | None = None
    error: BaseException | None = None
    out: io.StringIO = field(default_factory=io.StringIO)
    #: While this says so, simulated time stands still (see ``held``); None: the mission runs on.
    hold: Callable[[ConsoleRun], bool] | None = None

    @property
    def url(self) -> str:
        return self.view.url

    def held(self, t0: float, t1: float) -> None:
        """The clock's listener, on the mission's thread: while ``hold`` says so it waits there,
        after the tick's snapshot went to the console, so the page shows that tick's state for as
        long as the test needs it, however slowly the machine runs the browser."""
        waited = False
        while (hold := self.hold) is not None and hold(self):
            time.sleep(0.005)
            waited = True
        if waited:
            self.run.clock.pace = self.run.clock.pace  # at its pace from here, not caught up in a burst

    def release(self) -> None:
        self.hold = None

    def wait(self, timeout: float = 60.0) -> Result:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the mission did not end"
        if self.error is not None:
            raise self.error
        return self.result


def mission_file(tmp_path: Path, waypoints, world: str = "empty", time_limit: float = 120.0) -> Path:
    path = tmp_path / "mission.yaml"
    path.write_text(f"name: Console test\ntree: aroa\nwaypoints: {waypoints}\n"
                    f"world: {MISSIONS / 'worlds' / (world + '.yaml')}\nparams: {{time_limit: {time_limit}}}\n")
    return path


def unwatched(cr: ConsoleRun) -> bool:
    """A hold until a browser has had the page open (the mission does not run off while it loads)."""
    return not cr.view.server.stats


def start_console_run(mission_path: Path, pace: float = 1.0, read_only: bool = False, paused: bool = False,
                      token: str | None = None, hold: Callable[[ConsoleRun], bool] | None = None) -> ConsoleRun:
    """The mission at ``pace`` wall seconds per simulated second (1.0: real time, 0: as fast as it
    goes), console on a free port; simulated time stands still while ``hold(run)`` is true.
    Returns once the run has started its views."""
    mission = load_mission(mission_path)
    rig = build_rig(mission, fast=False)
    rig.clock.pace = pace
    run = Run(mission, rig)
    if paused:
        run.operator.pause(True)
    out = io.StringIO()
    view = ConsoleView("127.0.0.1", 0, token or new_token(), read_only=read_only, params=mission.params, stream=out)
    handle = ConsoleRun(run, view, threading.Thread(), out=out, hold=hold)
    rig.clock.on_advance(handle.held)

    def fly() -> None:
        try:
            handle.result = run.execute([view])
        except BaseException as e:  # reported by wait()
            handle.error = e

    handle.thread = threading.Thread(target=fly, name="mission", daemon=True)
    handle.thread.start()
    # Returned once the run has started its views: the console knows its run (its mission, zones
    # and route) from then on. Straight after the thread's start, on a busy machine, it did not
    # yet (the hello carried no zones).
    assert wait_until(lambda: view.server.run is not None or not handle.thread.is_alive(), 60.0, 0.002), \
        "the run did not start its views in 60 s"
    return handle
