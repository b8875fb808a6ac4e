"""Timed decorators on the project's clock.

py_trees' own ``Timeout`` reads the wall clock; in the simulator and in tests time is simulated,
so trees use this one, registered under the same tag ``Timeout``.
"""

from __future__ import annotations

from typing import Any

import py_trees
from aroa_bt.behaviours.context import Context
from py_trees.ports import PortsMixin

Status = py_trees.common.Status


class Timeout(PortsMixin, py_trees.decorators.Decorator):
    """FAILURE (and the child stopped) when the child is still RUNNING after ``duration`` s."""

    KIND = "Decorator"
    INPUT_PORTS: dict = {}
    OUTPUT_PORTS: dict = {}

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, context: Context,
                 duration: float = 5.0, **kwargs: Any) -> None:
        super().__init__(name=name, child=child, **kwargs)
        try:  # XML attributes arrive as text
            self.duration = float(duration)
        except ValueError:
            raise ValueError(f"duration must be a number of seconds, got {duration!r}") from None
        if not self.duration > 0:
            raise ValueError(f"duration must be > 0 s, got {duration}")
        self.ctx = context
        self.finish_time = 0.0

    def initialise(self) -> None:
        self.finish_time = self.ctx.clock.now() + self.duration

    def update(self) -> Status:
        if self.decorated.status == Status.RUNNING and self.ctx.clock.now() > self.finish_time:
            self.feedback_message = f"timed out after {self.duration:g} s"
            self.decorated.stop(Status.INVALID)
            return Status.FAILURE
        return self.decorated.status
