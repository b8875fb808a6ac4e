"""Where and how the rover joins a ROS 2 graph over Zenoh: a mission's ``ros2:`` block, or ``--ros2``.

    ros2:
      endpoint: tcp/127.0.0.1:7447   # the Zenoh router (rmw_zenohd, zenohd) to connect to
      mode: client                   # or peer (then it also listens, on localhost)
      domain: 0                      # ROS_DOMAIN_ID
      namespace: /aroa               # every topic under it: /aroa/odom, /aroa/tf ...
      distro: jazzy                  # or humble (no type hashes)
      control: false                 # take goal_pose, initialpose, aroa/stop, aroa/pause
      depth_rate: 2                  # depth images per second (0: none)

Checked when the mission is loaded: an error names the file and the key, and nothing moves.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from typing import Any

from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import known_keys, mapping, number

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
MODES = ("client", "peer")
DISTROS = ("jazzy", "humble")
KEYS = ("endpoint", "mode", "domain", "namespace", "distro", "control", "depth_rate")
#: A Zenoh locator: protocol/address[:port] (tcp, udp, tls, quic, ws, unixsock-stream).
_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/[^\s/][^\s]*$")
_NAMESPACE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")
#: The node's name in the graph.
NODE_NAME = "aroa"


@dataclass(frozen=True)
class Ros2Config:
    endpoint: str = DEFAULT_ENDPOINT
    mode: str = "client"
    domain: int = 0
    namespace: str = "/aroa"
    distro: str = "jazzy"
    control: bool = False
    depth_rate: float = 2.0

    def with_options(self, endpoint: str | None, control: bool) -> "Ros2Config":
        """This configuration with ``--ros2 ENDPOINT`` and ``--ros2-control`` over it."""
        return replace(self, endpoint=endpoint or self.endpoint, control=self.control or control)


def check_endpoint(text: Any, file: str | None, key: str) -> str:
    if not isinstance(text, str) or not _ENDPOINT.match(text):
        raise InputError(file, key, f"expected a Zenoh endpoint such as {DEFAULT_ENDPOINT} "
                         f"(tcp/HOST:PORT, or udp, tls, quic), got {text!r}")
    return text


def from_mapping(raw: Any, file: str | None, key: str = "ros2") -> Ros2Config:
    """A mission's ``ros2:`` block (``{}``: every default)."""
    raw = mapping(raw if raw is not None else {}, file, key, "endpoint, mode, domain, namespace, distro, "
                  "control, depth_rate")
    known_keys(raw, KEYS, file, key)
    c = Ros2Config()
    out: dict[str, Any] = {}
    if "endpoint" in raw:
        out["endpoint"] = check_endpoint(raw["endpoint"], file, f"{key}.endpoint")
    for name, choices in (("mode", MODES), ("distro", DISTROS)):
        if name in raw:
            if raw[name] not in choices:
                raise InputError(file, f"{key}.{name}", f"expected one of {', '.join(choices)}, got {raw[name]!r}")
            out[name] = raw[name]
    if "domain" in raw:
        d = raw["domain"]
        # rmw's domain ids: 0 to 232 (DDS's port arithmetic; rmw_zenoh takes the same range).
        if isinstance(d, bool) or not isinstance(d, int) or not 0 <= d <= 232:
            raise InputError(file, f"{key}.domain", f"expected a whole number from 0 to 232 (ROS_DOMAIN_ID), got {d!r}")
        out["domain"] = d
    if "namespace" in raw:
        ns = raw["namespace"]
        if not isinstance(ns, str) or not _NAMESPACE.match(ns):
            raise InputError(file, f"{key}.namespace", "expected a ROS namespace such as /aroa or /rover1 "
                             f"(/ then letters, digits, _; not starting with a digit), got {ns!r}")
        out["namespace"] = ns
    if "control" in raw:
        if not isinstance(raw["control"], bool):
            raise InputError(file, f"{key}.control", f"expected true or false, got {raw['control']!r}")
        out["control"] = raw["control"]
    if "depth_rate" in raw:
        out["depth_rate"] = number(raw["depth_rate"], file, f"{key}.depth_rate", "Hz", low=0.0, high=30.0)
    return replace(c, **out)
