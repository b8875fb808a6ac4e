"""What the ROS 2 tests share: sessions on a Zenoh router, a listener (a separate session that keeps
every sample and liveliness token it sees, as a ROS 2 tool on rmw_zenoh would) and a publisher's
put. A module of its own, not conftest: every test folder has a conftest, and ``from conftest import``
takes whichever was imported first when the whole suite runs."""

from __future__ import annotations

import json
import socket
import threading
import time
from typing import Any, Callable

import pytest

#: How long a sample may wait for room on a link of the tests' router or listener before it is dropped, us.
ROUTER_DROP_WAIT_US = 2_000_000

zenoh = pytest.importorskip("zenoh", reason="eclipse-zenoh is not installed (the ros2 or test extra)")
pytest.importorskip("rosbags", reason="rosbags is not installed (the test extra)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def session(mode: str, endpoint: str) -> Any:
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("listen/endpoints" if mode == "router" else "connect/endpoints", json.dumps([endpoint]))
    # The listener shares this process's interpreter with the run: on a busy machine it reads
    # late, and a router left at Zenoh's 1 ms would drop what the tests count.
    c.insert_json5("transport/link/tx/queue/congestion_control/drop", json.dumps(
        {"wait_before_drop": ROUTER_DROP_WAIT_US, "max_wait_before_drop_fragments": ROUTER_DROP_WAIT_US}))
    return zenoh.open(c)


class Listener:
    """Every data sample (key, payload, attachment) and every liveliness token seen."""

    def __init__(self, endpoint: str, domain: int = 0) -> None:
        self.session = session("client", endpoint)
        self.samples: list[tuple[str, bytes, bytes | None]] = []
        self.tokens: set[str] = set()
        self.gone: set[str] = set()
        self._lock = threading.Lock()
        self._sub = self.session.declare_subscriber(f"{domain}/**", self._on_sample)
        self._live = self.session.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", self._on_token, history=True)

    def _on_sample(self, sample: Any) -> None:
        att = sample.attachment
        with self._lock:
            self.samples.append((str(sample.key_expr), bytes(sample.payload), None if att is None else bytes(att)))

    def _on_token(self, sample: Any) -> None:
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.tokens.add(str(sample.key_expr))
            else:
                self.gone.add(str(sample.key_expr))

    def on(self, topic_key_part: str) -> list[tuple[str, bytes, bytes | None]]:
        """The samples whose key has ``/<topic_key_part>/`` after the domain."""
        with self._lock:
            return [s for s in self.samples if s[0].split("/", 1)[1].startswith(topic_key_part + "/")]

    def wait(self, done: Callable[[], bool], timeout: float = 15.0) -> bool:
        """Poll until ``done()``: the network is real here, there is no clock to step."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True

    def quiet(self, topic_key_part: str, seconds: float, timeout: float = 30.0) -> bool:
        """Poll until no new sample has come on the topic for ``seconds``: with the run held, the
        bridge has published all it was handed."""
        deadline = time.monotonic() + timeout
        seen, since = len(self.on(topic_key_part)), time.monotonic()
        while time.monotonic() - since < seconds:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.05)
            n = len(self.on(topic_key_part))
            if n != seen:
                seen, since = n, time.monotonic()
        return True

    def close(self) -> None:
        self.session.close()


def put(session: Any, domain: int, topic: str, type_name: str, payload: bytes, sequence: int = 1) -> None:
    """One sample as an rmw_zenoh publisher (``ros2 topic pub``, RViz2's tools) puts it: ``topic``
    fully qualified, a jazzy type hash, the attachment."""
    from rosbags.typesys import Stores, get_typestore

    from aroa_bt.app.ros2 import names

    key = names.data_key(domain, topic, type_name, get_typestore(Stores.ROS2_JAZZY).hash_rihs01(type_name))
    session.put(key, payload, attachment=names.attachment(sequence, time.time_ns(), bytes(16)))
