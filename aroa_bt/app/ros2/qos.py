"""Quality of service as rmw_zenoh writes it in a liveliness token.

rmw_zenoh's ``qos_to_keyexpr`` writes only what differs from its defaults (reliable, volatile,
keep last 42, no deadline, no lifespan, automatic liveliness with no lease), as
``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>``
with the rmw enum values (reliable 1, best effort 2; transient local 1, volatile 2; keep last 1,
keep all 2). A talker's ``chatter`` (depth 7) is ``::,7:,:,:,,``.
"""

from __future__ import annotations

from dataclasses import dataclass

RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
LIVELINESS_AUTOMATIC = 1
#: rmw's infinite duration: (s, ns).
INFINITE = (9223372036, 854775807)


@dataclass(frozen=True)
class QoS:
    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = 42
    deadline: tuple[int, int] = INFINITE
    lifespan: tuple[int, int] = INFINITE
    liveliness: int = LIVELINESS_AUTOMATIC
    lease: tuple[int, int] = INFINITE

    @property
    def transient_local(self) -> bool:
        return self.durability == TRANSIENT_LOCAL

    def keyexpr(self) -> str:
        d = _DEFAULT

        def part(value, default) -> str:
            return "" if value == default else str(value)

        return (f"{part(self.reliability, d.reliability)}:{part(self.durability, d.durability)}:"
                f"{part(self.history, d.history)},{part(self.depth, d.depth)}:"
                f"{part(self.deadline[0], d.deadline[0])},{part(self.deadline[1], d.deadline[1])}:"
                f"{part(self.lifespan[0], d.lifespan[0])},{part(self.lifespan[1], d.lifespan[1])}:"
                f"{part(self.liveliness, d.liveliness)},{part(self.lease[0], d.lease[0])},"
                f"{part(self.lease[1], d.lease[1])}")


_DEFAULT = QoS()


def parse(key: str) -> QoS:
    """The QoS of a token's last chunk (the inverse of ``QoS.keyexpr``); ValueError when malformed."""
    parts = key.split(":")
    if len(parts) != 6:
        raise ValueError(f"expected 6 ':'-separated QoS fields, got {key!r}")
    history, deadline, lifespan, liveliness = (p.split(",") for p in parts[2:])
    if (len(history), len(deadline), len(lifespan), len(liveliness)) != (2, 2, 2, 3):
        raise ValueError(f"malformed QoS {key!r}")
    d = _DEFAULT

    def num(text: str, default: int) -> int:
        return default if text == "" else int(text)

    return QoS(reliability=num(parts[0], d.reliability), durability=num(parts[1], d.durability),
               history=num(history[0], d.history), depth=num(history[1], d.depth),
               deadline=(num(deadline[0], d.deadline[0]), num(deadline[1], d.deadline[1])),
               lifespan=(num(lifespan[0], d.lifespan[0]), num(lifespan[1], d.lifespan[1])),
               liveliness=num(liveliness[0], d.liveliness),
               lease=(num(liveliness[1], d.lease[0]), num(liveliness[2], d.lease[1])))


#: rclcpp's defaults (``rmw_qos_profile_default``): reliable, volatile, keep last 10.
DEFAULT = QoS(depth=10)
#: What RViz2's tools and ``ros2 topic pub`` use for their messages.
CONTROL = DEFAULT
#: tf2's dynamic broadcaster.
TF = QoS(depth=100)
#: tf2's static broadcaster and a map server: the last message for every late joiner.
LATCHED = QoS(durability=TRANSIENT_LOCAL, depth=1)
#: rcl's ``/rosout``: transient local, keep last 1000, lifespan 10 s.
ROSOUT = QoS(durability=TRANSIENT_LOCAL, depth=1000, lifespan=(10, 0))
#: Sensor data (``rmw_qos_profile_sensor_data``): best effort, keep last 5.
SENSOR = QoS(reliability=BEST_EFFORT, depth=5)
