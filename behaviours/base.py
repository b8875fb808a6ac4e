"""The base of every AROA behaviour: typed ports from ``py_trees.ports`` plus the injected context."""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.ports import BehaviourWithPorts, NoDataAvailable, PortInformation

from aroa_bt.context import Context
from aroa_bt.link import CommandRequest

Status = py_trees.common.Status


def port(data_type: Any, description: str, required: bool = True, default: Any = None) -> PortInformation:
    return PortInformation(data_type=data_type, required=required, description=description,
                           default_value=default)


def tunable(description: str) -> PortInformation:
    """An optional number port whose default is the parameter of the same name (``aroa params``),
    as Nav2's XML carries ``radius="0.7"``."""
    return port(float, description + " (default: the parameter of the same name)", required=False)


#: The output port of every action that asks the rover to do something this tick.
COMMAND_PORT = {"command": port(CommandRequest, "what this action asks of the rover this tick", required=False)}


class AroaBehaviour(BehaviourWithPorts, register=False):
    """A leaf that reads and writes the blackboard only through its declared ports.

    ``context`` (clock, parameters, record) is injected by the tree loader through the parser's
    node registry; it is not an XML attribute. Only the sense nodes and ``Actuate`` touch the
    drivers.
    """

    #: The Groot2 node kind: Action or Condition.
    KIND = "Action"
    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, context: Context, **kwargs: Any) -> None:
        super().__init__(name=name, **kwargs)
        self.ctx = context

    def read(self, port_name: str) -> Any:
        """The port's value, or None while nothing has been written to it yet."""
        try:
            return self.get_input(port_name)
        except NoDataAvailable:
            return None

    def tunable(self, name: str) -> float:
        """A tunable port's value: the XML's constant or wired key, else the parameter's."""
        return float(self.get_input(name, default=getattr(self.ctx.params, name)))

    def request(self, command, parameter: float = 0.0, why: str = "") -> None:
        """Ask for a command this tick; ``Actuate`` sends it."""
        self._set_output("command", CommandRequest(command, float(parameter), why))

    def update(self) -> Status:  # pragma: no cover - every concrete behaviour overrides it
        raise NotImplementedError
