"""The base of every AROA behaviour: typed ports from ``py_trees.ports`` plus the injected context."""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.ports import BehaviourWithPorts, NoDataAvailable, PortInformation

from aroa_bt.context import Context

Status = py_trees.common.Status


def port(data_type: Any, description: str, required: bool = True, default: Any = None) -> PortInformation:
    return PortInformation(data_type=data_type, required=required, description=description,
                           default_value=default)


class AroaBehaviour(BehaviourWithPorts):
    """A leaf that reads and writes the blackboard only through its declared ports.

    ``context`` (clock, parameters, rover link, obstacle sensor, record) is injected by the tree
    loader through the parser's node registry; it is not an XML attribute.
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

    def update(self) -> Status:  # pragma: no cover - every concrete behaviour overrides it
        raise NotImplementedError


# The base itself is not a node of any tree.
py_trees.ports._REGISTRY.pop("AroaBehaviour", None)
