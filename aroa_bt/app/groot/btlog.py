"""``BtlogView``: the run written as BehaviorTree.CPP's ``FileLogger2`` does, for Groot2 to replay.

The file: ``BTCPP4-FileLogger2``, the protocol byte 1, the tree XML's length (int32) and the XML
itself (the FULLTREE the publisher serves), the start in microseconds since the epoch (int64), then
one 9-byte transition per status change (see ``protocol.transition``), all little-endian. Times
after the start are the run's clock, so a simulated run replays at its simulated pace.

A writer thread does the writing: the tick only queues the changes.
"""

from __future__ import annotations

import queue
import struct
import threading
import time
from pathlib import Path

from aroa_bt.app.groot import model, protocol
from aroa_bt.app.groot.tracker import StatusTracker
from aroa_bt.app.runner import QuietView, Result, Run
from aroa_bt.core.errors import InputError
from aroa_bt.core.outputs import check_output_path

MAGIC = b"BTCPP4-FileLogger2"
PROTOCOL = 1
_DONE = None


def check_path(path: Path) -> Path:
    """A file FileLogger2 would accept (a ``.btlog`` name) that can be written, before anything moves."""
    if path.suffix != ".btlog":
        raise InputError(path, "--btlog", "expected a file name ending in .btlog (Groot2 opens only those)")
    return check_output_path(path, "tree log (--btlog)")


def header(xml: str, start_us: int) -> bytes:
    data = xml.encode()
    return MAGIC + bytes((PROTOCOL,)) + struct.pack("<i", len(data)) + data + struct.pack("<q", start_us)


class BtlogView(QuietView):
    def __init__(self, path: Path) -> None:
        self.path = check_path(Path(path))
        self._queue: queue.SimpleQueue[bytes | None] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None

    def start(self, run: Run) -> None:
        tree = model.for_run(run)
        self._tracker = StatusTracker(tree)
        self._t0 = run.clock.now()
        self._file = open(self.path, "wb")
        self._file.write(header(tree.xml, time.time_ns() // 1000))
        self._thread = threading.Thread(target=self._write, name="btlog", daemon=True)
        self._thread.start()

    def update(self, run: Run) -> None:
        changes = self._tracker.step()
        if changes:
            t = int(round((run.clock.now() - self._t0) * 1e6))
            self._queue.put(b"".join(protocol.transition(t, uid, s) for uid, s in changes))

    def stop(self, run: Run, result: Result) -> None:
        if self._thread is None:  # the run ended before this view started
            return
        self.update(run)  # the statuses after the runner stopped the tree
        self._queue.put(_DONE)
        self._thread.join()

    def _write(self) -> None:
        try:
            while (chunk := self._queue.get()) is not _DONE:
                self._file.write(chunk)
        finally:
            self._file.close()
