"""``Groot2View``: the running tree served to Groot2 like BehaviorTree.CPP's ``Groot2Publisher``.

ZeroMQ REP on PORT answers Groot2's requests; PUB on PORT+1 is bound as Groot2 expects it, and
stays silent as BehaviorTree.CPP's does without breakpoints. Both listen on 127.0.0.1 only: the
protocol has no token, so anyone who reaches the port can read the tree and the blackboard.

The tick never waits on Groot2: ``update`` only copies the statuses (and the blackboard's
references) into fields the server thread reads; the sockets live on that thread.
"""

from __future__ import annotations

import collections
import threading
import time

import py_trees

from aroa_bt.app.groot import model, protocol
from aroa_bt.app.groot.blackboard import Dumper
from aroa_bt.app.groot.tracker import StatusTracker
from aroa_bt.app.runner import QuietView, Result, Run
from aroa_bt.core.errors import InputError

HOST = "127.0.0.1"
#: As BehaviorTree.CPP: the recorded transitions Groot2 has not fetched yet, newest kept.
MAX_TRANSITIONS = 1000
POLL_MS = 100


def missing_pyzmq() -> str | None:
    """What to install, when pyzmq or msgpack is missing; None when both are there."""
    try:
        import msgpack  # noqa: F401
        import zmq  # noqa: F401
    except ImportError:  # optional: the groot2 extra
        return "needs pyzmq and msgpack: pip install 'aroa-bt[groot2]' (Debian: python3-zmq python3-msgpack)"
    return None


def _epoch_us() -> int:
    return time.time_ns() // 1000


class Groot2View(QuietView):
    def __init__(self, port: int = protocol.DEFAULT_PORT) -> None:
        import zmq

        self._zmq = zmq
        self._ctx = zmq.Context()
        self.rep, self.pub, self.port = self._bind(port)
        self.address = f"tcp://{HOST}:{self.port}"
        self.publisher_address = f"tcp://{HOST}:{self.port + 1}"
        self._status = b""
        self._storage: dict = {}
        self._dumper = Dumper()  # the server thread's alone
        self._answered: tuple[dict, tuple[str, ...], bytes] | None = None  # the last answer, for a storage unchanged since
        self._recording_since: int | None = None
        self._transitions: collections.deque[bytes] = collections.deque(maxlen=MAX_TRANSITIONS)
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None

    def _bind(self, port: int):
        zmq = self._zmq
        for _ in range(20):
            rep, pub = self._ctx.socket(zmq.REP), self._ctx.socket(zmq.PUB)
            for s in (rep, pub):
                s.setsockopt(zmq.LINGER, 0)
            try:
                if port == 0:
                    rep.bind(f"tcp://{HOST}:*")
                    bound = int(rep.getsockopt(zmq.LAST_ENDPOINT).decode().rsplit(":", 1)[1])
                else:
                    rep.bind(f"tcp://{HOST}:{port}")
                    bound = port
                pub.bind(f"tcp://{HOST}:{bound + 1}")
                return rep, pub, bound
            except zmq.ZMQError as e:
                rep.close()
                pub.close()
                if port != 0:
                    self._ctx.term()
                    raise InputError(None, "--groot2", f"cannot listen on {HOST}:{port} and :{port + 1} "
                                     f"({e.strerror}); choose another port, or 0 for any free one") from None
        self._ctx.term()
        raise InputError(None, "--groot2", "found no two free neighbouring ports on this machine")

    # -- the View, on the tick's thread ------------------------------------------------------

    def start(self, run: Run) -> None:
        self.tree = model.for_run(run)
        self._tracker = StatusTracker(self.tree)
        self._status = self._tracker.status_buffer()
        self._storage = py_trees.blackboard.Blackboard.storage.copy()
        self._source = protocol.Source(
            tree_id=self.tree.uuid, tree_xml=self.tree.xml.encode(), status=lambda: self._status,
            blackboards=self._blackboards, start_recording=self._start_recording,
            stop_recording=self._stop_recording, transitions=self._take_transitions)
        self._thread = threading.Thread(target=self._serve, name="groot2", daemon=True)
        self._thread.start()

    def update(self, run: Run) -> None:
        changes = self._tracker.step()
        if changes:
            self._status = self._tracker.status_buffer()
        since = self._recording_since
        if since is not None and changes:
            t = _epoch_us() - since
            self._transitions.extend(protocol.transition(t, uid, s) for uid, s in changes)
        self._storage = py_trees.blackboard.Blackboard.storage.copy()

    def stop(self, run: Run, result: Result) -> None:
        if self._thread is not None:  # else the run ended before this view started
            self.update(run)  # the statuses after the runner stopped the tree
        self.close()

    def close(self) -> None:
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        else:
            self._close_sockets()

    # -- the server thread ---------------------------------------------------------------------

    def _serve(self) -> None:
        zmq = self._zmq
        poller = zmq.Poller()
        poller.register(self.rep, zmq.POLLIN)
        try:
            while not self._stopping.is_set():
                if not poller.poll(POLL_MS):
                    continue
                frames = self.rep.recv_multipart()
                try:
                    reply = protocol.answer(frames, self._source)
                except Exception as e:  # a request we cannot read must not end the monitor
                    reply = protocol.error(f"{type(e).__name__}: {e}")
                self.rep.send_multipart(reply)
        finally:
            self._close_sockets()

    def _close_sockets(self) -> None:
        self.rep.close()
        self.pub.close()
        self._ctx.term()

    def _blackboards(self, names: list[str]) -> bytes:
        import msgpack

        storage, asked = self._storage, tuple(names)
        last = self._answered
        if last is not None and last[0] is storage and last[1] == asked:  # no tick since: the same answer
            return last[2]
        spaces = {s.name: s.namespace for s in self.tree.subtrees}
        wanted = {name: spaces[name] for name in asked if name in spaces}
        dumped = self._dumper.dump(storage, wanted.values())
        answer = msgpack.packb({name: dumped[ns] for name, ns in wanted.items()} or None)
        self._answered = (storage, asked, answer)
        return answer

    def _start_recording(self) -> int:
        self._transitions.clear()
        self._recording_since = _epoch_us()
        return self._recording_since

    def _stop_recording(self) -> None:
        self._recording_since = None

    def _take_transitions(self) -> bytes:
        out = []
        while self._transitions:
            out.append(self._transitions.popleft())
        return b"".join(out)
