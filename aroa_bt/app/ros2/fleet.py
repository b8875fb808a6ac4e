"""The rovers on the router: every node of the aroa kind (``config.NODE_NAME``) whose liveliness
token the bridge sees, as ``ros2 node list`` would list them.

The bridge process subscribes to the node tokens with history (``names.node_tokens``) and reports
each one that comes or goes on its pipe; the view's reader thread puts them here, and the console's
thread reads a copy: a lock held for a dictionary update, never across the network.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any, Callable

from aroa_bt.app.ros2 import names
from aroa_bt.app.ros2.config import NODE_NAME


@dataclass(frozen=True)
class Rover:
    namespace: str
    zid: str
    #: This run's own node (its session's id is the bridge's).
    own: bool


class Fleet:
    """The rovers seen now; ``version`` counts the changes (the console sends only a new one)."""

    def __init__(self, namespace: str) -> None:
        self.namespace = namespace
        self.zid: str | None = None
        self.version = 0
        #: The bridge has ended: nothing is seen any more (the list is the last one seen).
        self.ended = False
        self._rovers: dict[str, names.NodeName] = {}
        self._lock = threading.Lock()

    def seen(self, token: str, live: bool) -> None:
        """A node token that came (``live``) or went."""
        node = names.node_of_token(token)
        if node is None:
            return
        with self._lock:
            if live:
                self._rovers[token] = node
            elif self._rovers.pop(token, None) is None:
                return
            self.version += 1

    def end(self) -> None:
        with self._lock:
            self.ended = True
            self.version += 1

    def rovers(self) -> list[Rover]:
        """By namespace, then session."""
        with self._lock:
            nodes = list(self._rovers.values())
        return sorted((Rover(n.namespace, n.zid, n.zid == self.zid) for n in nodes),
                      key=lambda r: (r.namespace, r.zid))

    def as_dict(self) -> dict[str, Any]:
        return {"namespace": self.namespace, "ended": self.ended,
                "rovers": [{"namespace": r.namespace, "zid": r.zid, "own": r.own} for r in self.rovers()]}


def watch_fleet(session: Any, domain: int, report: Callable[[str, bool], None]) -> Any:
    """In the bridge's process: ``report(token, live)`` for every aroa node on the router, those
    already there (history) and each that comes or goes (a session closed or lost: the router
    drops its tokens). Returns the subscriber, to undeclare."""
    import zenoh

    return session.liveliness().declare_subscriber(
        names.node_tokens(domain, NODE_NAME),
        lambda sample: report(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT), history=True)
