"""The base of every AROA behaviour: typed ports from ``py_trees.ports`` plus the injected context."""

from __future__ import annotations

import types
from typing import Any, Union, get_args, get_origin

import py_trees
from aroa_bt.behaviours.context import Context
from aroa_bt.drivers.link import CommandRequest
from py_trees.blackboard import Blackboard
from py_trees.ports import BehaviourWithPorts, NoDataAvailable, PortInformation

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
        self._reads: dict[str, tuple[str, tuple[type, ...] | None]] = {}
        self._writes: dict[str, tuple[str, tuple[type, ...] | None]] = {}

    def setup_ports(self, *args: Any, **kwargs: Any) -> None:
        """py_trees' wiring, then each port's storage key and type resolved once for the tick's reads.

        A tick reads some fifty ports; py_trees resolves the key, the access and the type's shape on
        every read, which was half the tick. The fast path below gives the same answers; anything
        out of the ordinary (no data, a wrong type, an activity stream on) goes to py_trees.
        """
        super().setup_ports(*args, **kwargs)
        self._reads = {name: (self._get_blackboard_key(name), _plain_types(info.data_type))
                       for name, info in self.input_ports().items()}
        self._writes = {name: (self._get_blackboard_key(name), _plain_types(info.data_type))
                        for name, info in self.output_ports().items()}

    def get_input(self, port_name: str, default: Any = None) -> Any:
        wired = self._reads.get(port_name)
        if wired is not None and Blackboard.activity_stream is None:
            key, types = wired
            value = Blackboard.storage.get(key)
            if value is not None and types is not None and isinstance(value, types):
                return value
            if value is None and default is not None and key not in Blackboard.storage:
                return default  # as py_trees: the caller's default before the port's
        return super().get_input(port_name, default)

    def _set_output(self, port_name: str, value: Any) -> None:
        wired = self._writes.get(port_name)
        if wired is not None and wired[1] is not None and Blackboard.activity_stream is None \
                and isinstance(value, wired[1]):
            Blackboard.storage[wired[0]] = value
            return
        super()._set_output(port_name, value)

    def read(self, port_name: str) -> Any:
        """The port's value, or None while nothing has been written to it yet."""
        wired = self._reads.get(port_name)
        if wired is not None and wired[0] not in Blackboard.storage \
                and not self.input_ports()[port_name].has_default:
            return None  # the common case of NoDataAvailable, without raising it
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


def _plain_types(data_type: Any) -> tuple[type, ...] | None:
    """The classes ``isinstance`` can check for this port type, or None when only py_trees can."""
    if isinstance(data_type, type) and get_origin(data_type) is None:
        return (data_type,)
    if get_origin(data_type) is Union or isinstance(data_type, types.UnionType):
        args = get_args(data_type)
        if all(isinstance(a, type) and get_origin(a) is None for a in args):
            return tuple(args)
    return None
