"""The console as a view of the run: serves from before the first tick to after the last."""

from __future__ import annotations

import sys
from typing import Any, TextIO

from aroa_bt.app.console.server import ConsoleServer
from aroa_bt.core.params import Params


class ConsoleView:
    """Listens as soon as it is made (a busy port fails before any driver opens) and prints
    ``console: URL`` once ready. ``update`` only hands the newest snapshot to the console's thread."""

    def __init__(self, host: str, port: int, token: str, read_only: bool = False, params: Params = Params(),
                 stream: TextIO | None = None) -> None:
        self.server = ConsoleServer(host, port, token, read_only, params)
        self.url = self.server.start()
        print(f"console: {self.url}", file=stream or sys.stdout, flush=True)

    def show_fleet(self, fleet: Any) -> None:
        """The rovers the ROS 2 bridge sees on its router (``aroa_bt.app.ros2.fleet.Fleet``)."""
        self.server.fleet = fleet

    def start(self, run: Any) -> None:
        self.server.run = run
        self.server.publish(run.snapshot)

    def update(self, run: Any) -> None:
        self.server.publish(run.snapshot)

    def stop(self, run: Any, result: Any) -> None:
        self.server.publish(run.snapshot)
        self.server.finish({"arrived": bool(result.arrived), "reason": result.reason})
