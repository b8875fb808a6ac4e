"""Acting: the one place a command goes to the rover."""

from __future__ import annotations

from typing import Any

import py_trees
from aroa_bt.behaviours.base import port
from aroa_bt.behaviours.context import Context
from aroa_bt.core.localisation import Localisation
from aroa_bt.drivers.link import CommandRequest
from py_trees.ports import PortsMixin

Status = py_trees.common.Status


class Actuate(PortsMixin, py_trees.decorators.Decorator):
    """Ticks the decision subtree, then sends what its actions requested this tick (STOP when
    none did) through the link, which resends on one period. Returns the child's status.

    The request is cleared before the child ticks, so an action that stops asking (it was
    interrupted, it finished, its branch lost) stops the rover at once. A turn's target (mission
    frame) goes to the rover in its odometry's frame, by the localisation's heading correction.
    """

    KIND = "Decorator"
    INPUT_PORTS = {"command": port(CommandRequest, "the command the decision subtree asks for", required=False),
                   "loc_state": port(Localisation, "the odometry's correction (turn targets)", required=False)}
    OUTPUT_PORTS: dict = {}

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, context: Context, **kwargs: Any) -> None:
        super().__init__(name=name, child=child, **kwargs)
        self.ctx = context
        #: The request sent this tick (for the views).
        self.requested: CommandRequest | None = None

    def tick(self):
        self.reset_port("command")
        yield from super().tick()

    def update(self) -> Status:
        try:
            request = self.get_input("command")
        except py_trees.ports.NoDataAvailable:
            request = None
        self.requested = request
        try:
            loc = self.get_input("loc_state")
        except py_trees.ports.NoDataAvailable:
            loc = None
        self.ctx.link.flush(request, loc.correction[2] if loc is not None else 0.0)
        self.feedback_message = (f"{request.command.name} {request.parameter:g}" if request else "STOP")
        return self.decorated.status
