"""Sense: the main battery judged at the top of each tick (``aroa_bt.core.battery``)."""

from __future__ import annotations

from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.drivers.rover import Telemetry

from aroa_bt.core.battery import CRITICAL, LOW, Battery, BatteryFilter

#: The kind of the events of a battery level's change.
BATTERY = "battery"


class JudgeBattery(AroaBehaviour):
    """Filters the telemetry's battery voltage and writes the level (``battery``). Critical ends
    the mission (``abort_reason``: the decision then asks for nothing, and STOP is sent); low is
    for the tree's way home to act on. Each level is said once in the record. Always SUCCESS."""

    INPUT_PORTS = {"telemetry": port(Telemetry, "the latest telemetry (battery voltage)", required=False)}
    OUTPUT_PORTS = {"battery": port(Battery, "the battery's filtered voltage and level"),
                    "abort_reason": port(str, "why the mission must end", required=False)}

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        p = context.params
        self.filter = BatteryFilter(p.battery_low, p.battery_critical, p.battery_filter, p.battery_hold)
        self._stamp: float | None = None

    def update(self) -> Status:
        tel: Telemetry | None = self.read("telemetry")
        before = self.filter.state.level
        if tel is not None and tel.stamp != self._stamp:  # each report once
            self._stamp = tel.stamp
            self.filter.update(tel.battery_voltage, tel.stamp)
        state = self.filter.state
        if state.level != before and state.level in (LOW, CRITICAL):
            self.ctx.record.event(BATTERY, state.reason)
        if state.level == CRITICAL:
            self._set_output("abort_reason", state.reason)
        self._set_output("battery", state)
        self.feedback_message = f"{state.volts:.2f} V {state.level}" if state.level != "unknown" else "not read yet"
        return Status.SUCCESS
