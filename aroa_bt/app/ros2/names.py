"""rmw_zenoh's names on the wire: data key expressions, liveliness tokens and the sample attachment.

As rmw_zenoh's ``docs/design.md`` states them (jazzy and later; humble has no type hashes):

- a topic's data key: ``<domain>/<fully qualified name without its leading />/<DDS type>/<hash>``,
  e.g. ``0/aroa/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_...``;
- a node's liveliness token: ``@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<node>``;
- a publisher's (``MP``) or subscription's (``MS``): the node's fields with its own entity id, then
  ``<topic>/<DDS type>/<hash>/<qos>``, where every name is mangled (``/`` -> ``%``) and the QoS is
  ``qos.QoS.keyexpr``;
- every sample's attachment: the sequence number (int64 LE, from 1), the source timestamp
  (int64 LE, ns since the UNIX epoch), the GID's length (one byte, 16) and the GID.

rmw_zenoh derives an entity's GID from its token with XXH3-128; nothing on the wire checks how a
GID is made (a subscriber only compares GIDs with each other), so here it is BLAKE2b-128 of the
token, from the standard library: unique per entity all the same.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

ADMIN_SPACE = "@ros2_lv"
NODE, PUBLISHER, SUBSCRIPTION = "NN", "MP", "MS"
#: The type hash rmw_zenoh puts where humble has none.
NO_TYPE_HASH = "TypeHashNotSupported"
_ATTACHMENT = struct.Struct("<qqB16s")


def mangle(name: str) -> str:
    """A name inside one chunk of a key expression: every ``/`` as ``%`` (``/`` alone: ``%``)."""
    return name.replace("/", "%")


def unmangle(chunk: str) -> str:
    """The inverse of ``mangle``."""
    return chunk.replace("%", "/")


def dds_type(ros_type: str) -> str:
    """``nav_msgs/msg/Odometry`` as CDR's DDS name, ``nav_msgs::msg::dds_::Odometry_``."""
    package, kind, name = ros_type.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def ros_type(dds_name: str) -> str:
    """The inverse of ``dds_type``."""
    package, kind, _dds, name = dds_name.split("::")
    return f"{package}/{kind}/{name[:-1]}"


def qualified(namespace: str, topic: str) -> str:
    """A topic's fully qualified name: ``odom`` in ``/aroa`` is ``/aroa/odom``; ``/tf`` stays ``/tf``."""
    if topic.startswith("/"):
        return topic
    return ("" if namespace == "/" else namespace) + "/" + topic


def data_key(domain: int, topic: str, type_name: str, type_hash: str) -> str:
    """The key expression of a topic's samples (``topic`` fully qualified)."""
    return f"{domain}/{topic.strip('/')}/{dds_type(type_name)}/{type_hash}"


@dataclass(frozen=True)
class NodeName:
    """Where a node is in the ROS graph: its domain, its Zenoh session (``zid``), its id in the session."""

    domain: int
    zid: str
    namespace: str
    name: str
    node_id: int = 0
    enclave: str = "/"

    def _head(self, entity_id: int, kind: str) -> str:
        return (f"{ADMIN_SPACE}/{self.domain}/{self.zid}/{self.node_id}/{entity_id}/{kind}/"
                f"{mangle(self.enclave)}/{mangle(self.namespace)}/{self.name}")

    def token(self) -> str:
        """The node's liveliness token."""
        return self._head(self.node_id, NODE)

    def entity_token(self, entity_id: int, kind: str, topic: str, type_name: str, type_hash: str, qos_key: str) -> str:
        """A publisher's or subscription's liveliness token (``topic`` fully qualified)."""
        return (self._head(entity_id, kind)
                + f"/{mangle(topic)}/{mangle(dds_type(type_name))}/{mangle(type_hash)}/{qos_key}")


def node_tokens(domain: int, node_name: str) -> str:
    """The key expression every node token named ``node_name`` in ``domain`` matches."""
    return f"{ADMIN_SPACE}/{domain}/*/*/*/{NODE}/*/*/{node_name}"


def node_of_token(token: str) -> NodeName | None:
    """The node a node's liveliness token names; None for any other token."""
    parts = token.split("/")
    if len(parts) != 9 or parts[0] != ADMIN_SPACE or parts[5] != NODE:
        return None
    try:
        domain, node_id = int(parts[1]), int(parts[3])
    except ValueError:
        return None
    return NodeName(domain, parts[2], unmangle(parts[7]), parts[8], node_id, unmangle(parts[6]))


def gid(token: str) -> bytes:
    """An entity's 16-byte GID, from its liveliness token."""
    return hashlib.blake2b(token.encode(), digest_size=16).digest()


def attachment(sequence: int, timestamp_ns: int, entity_gid: bytes) -> bytes:
    """The 33 bytes every sample carries."""
    return _ATTACHMENT.pack(sequence, timestamp_ns, len(entity_gid), entity_gid)


def read_attachment(raw: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp ns, GID); ValueError when it is not one."""
    if len(raw) != _ATTACHMENT.size:
        raise ValueError(f"expected a {_ATTACHMENT.size}-byte attachment, got {len(raw)} bytes")
    sequence, stamp, n, entity_gid = _ATTACHMENT.unpack(raw)
    if n != 16:
        raise ValueError(f"expected a 16-byte GID, the attachment says {n}")
    return sequence, stamp, entity_gid
