"""A ROS 2 node as rmw_zenoh puts one on Zenoh: its liveliness token, its publishers and subscriptions.

A publisher is a Zenoh publisher on the topic's data key with its own liveliness token (``MP``);
each sample carries the attachment (``names.attachment``). A transient-local one is Zenoh's
advanced publisher with a cache of the QoS depth and publisher detection, as rmw_zenoh declares
it, so a late joiner's advanced subscriber gets the last samples. A subscription is a subscriber
with its token (``MS``).
"""

from __future__ import annotations

import json
import threading
import time
from typing import Any, Callable

from aroa_bt.app.ros2 import names
from aroa_bt.app.ros2.config import Ros2Config
from aroa_bt.app.ros2.topics import Topic

#: How long a peer waits for a router to show up before it says there is none, s.
ROUTER_WAIT = 2.0
#: How long a sample may wait for room on the link before Zenoh drops it, us.
DROP_WAIT_US = 1_000_000


class NoRouter(OSError):
    """No Zenoh router at the endpoint."""


def zenoh_config(config: Ros2Config) -> Any:
    """The session's configuration: client or peer connected to the endpoint, no multicast
    scouting; a peer listens on localhost only (``ZENOH_CONFIG`` in the environment is not read:
    TLS and access control go in a router's configuration, see the README)."""
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(config.mode))
    c.insert_json5("connect/endpoints", json.dumps([config.endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    # A sample that finds the link's queue full waits up to DROP_WAIT before Zenoh drops it, unseen
    # and uncounted (its default is 1 ms). Waiting here holds only this process: the tick's queue
    # to it fills instead, and drops there are counted.
    c.insert_json5("transport/link/tx/queue/congestion_control/drop", json.dumps(
        {"wait_before_drop": DROP_WAIT_US, "max_wait_before_drop_fragments": DROP_WAIT_US}))
    if config.mode == "peer":
        c.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
    return c


def open_session(config: Ros2Config) -> Any:
    """A Zenoh session connected to the router; ``NoRouter`` when there is none there."""
    import zenoh

    try:
        session = zenoh.open(zenoh_config(config))
    except zenoh.ZError as e:
        raise NoRouter(f"no Zenoh router at {config.endpoint} ({str(e).split(' at ')[0].strip()}); start one "
                       "(`ros2 run rmw_zenoh_cpp rmw_zenohd`, or zenohd) or give its endpoint: --ros2 tcp/HOST:PORT") from None
    if config.mode == "peer":
        deadline = time.monotonic() + ROUTER_WAIT
        while not list(session.info.routers_zid()):
            if time.monotonic() > deadline:
                session.close()
                raise NoRouter(f"no Zenoh router at {config.endpoint} after {ROUTER_WAIT:g} s; start one "
                               "(`ros2 run rmw_zenoh_cpp rmw_zenohd`, or zenohd) or give its endpoint: "
                               "--ros2 tcp/HOST:PORT")
            time.sleep(0.05)
    return session


def type_hasher(distro: str, typestore: Any) -> Callable[[str], str]:
    if distro == "humble":
        return lambda type_name: names.NO_TYPE_HASH
    return typestore.hash_rihs01


def _entity_keys(node: "Node", topic: Topic, kind: str) -> tuple[str, str, str]:
    """A publisher's or subscription's fully qualified name, data key and liveliness token key."""
    name = names.qualified(node.config.namespace, topic.name)
    type_hash = node.hash(topic.type)
    return (name, names.data_key(node.config.domain, name, topic.type, type_hash),
            node.name.entity_token(node.next_id(), kind, name, topic.type, type_hash, topic.qos.keyexpr()))


class Publisher:
    def __init__(self, node: "Node", topic: Topic) -> None:
        import zenoh
        import zenoh.ext

        self.topic = topic
        self.name, self.key, self.token_key = _entity_keys(node, topic, names.PUBLISHER)
        self.gid = names.gid(self.token_key)
        self.sequence = 0
        self.sent = 0
        self._lock = threading.Lock()  # the bridge's loop and Zenoh's callback threads both publish
        reliable = topic.qos.reliability == 1
        options = {"congestion_control": zenoh.CongestionControl.DROP,
                   "reliability": zenoh.Reliability.RELIABLE if reliable else zenoh.Reliability.BEST_EFFORT}
        if topic.qos.transient_local:
            self._pub = zenoh.ext.declare_advanced_publisher(
                node.session, self.key, cache=zenoh.ext.CacheConfig(max_samples=topic.qos.depth),
                publisher_detection=True,
                sample_miss_detection=zenoh.ext.MissDetectionConfig(sporadic_heartbeat=0.5) if reliable else None,
                **options)
        else:
            self._pub = node.session.declare_publisher(self.key, **options)
        self._token = node.session.liveliness().declare_token(self.token_key)

    def put(self, payload: bytes) -> None:
        with self._lock:
            self.sequence += 1
            self._pub.put(payload, attachment=names.attachment(self.sequence, time.time_ns(), self.gid))
            self.sent += 1

    def undeclare(self) -> None:
        self._token.undeclare()
        self._pub.undeclare()


class Subscription:
    def __init__(self, node: "Node", topic: Topic, on_sample: Callable[[Topic, Any], None]) -> None:
        self.topic = topic
        self.name, self.key, self.token_key = _entity_keys(node, topic, names.SUBSCRIPTION)
        self._sub = node.session.declare_subscriber(self.key, lambda sample: on_sample(topic, sample))
        self._token = node.session.liveliness().declare_token(self.token_key)

    def undeclare(self) -> None:
        self._token.undeclare()
        self._sub.undeclare()


class Node:
    """One node (``config.NODE_NAME`` in the configuration's namespace) on an open session."""

    def __init__(self, session: Any, config: Ros2Config, node_name: str, typestore: Any) -> None:
        self.session, self.config = session, config
        self.hash = type_hasher(config.distro, typestore)
        self.name = names.NodeName(config.domain, str(session.info.zid()), config.namespace, node_name)
        self._ids = 0  # rmw_zenoh numbers a context's entities from its nodes on
        self._token = session.liveliness().declare_token(self.name.token())
        self.entities: list[Publisher | Subscription] = []

    def next_id(self) -> int:
        self._ids += 1
        return self._ids

    def publisher(self, topic: Topic) -> Publisher:
        pub = Publisher(self, topic)
        self.entities.append(pub)
        return pub

    def subscription(self, topic: Topic, on_sample: Callable[[Topic, Any], None]) -> Subscription:
        sub = Subscription(self, topic, on_sample)
        self.entities.append(sub)
        return sub

    def close(self) -> None:
        for entity in self.entities:
            entity.undeclare()
        self._token.undeclare()
