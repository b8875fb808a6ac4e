"""The run's end of a process of its own that it feeds frames: the recording's writer, the ROS 2 bridge.

The process is started deaf to Ctrl-C and the like (``ENDING``): they are for the executive, which
ends it, and it ignores them once running. Frames go through ``FrameSender`` (a pipe and a shared
ring, never blocking): ``put`` hands over a snapshot's frame, refused and counted in ``dropped``
when the queue is full; ``force`` and ``events`` hand over frames that are never dropped (the
start, a run's events, its last command). The process answers in JSON lines on its stdout
(``reply``). ``close`` sends the stop frame once, after everything queued, and closes the pipe;
``wait`` then waits for the process to end. One lock keeps one frame at a time on the pipe, for
a view whose frames come from more than one thread.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from typing import Any

from aroa_bt.app.recording.items import event_frames
from aroa_bt.app.recording.pipe import RING_SIZE, FrameSender, shared_ring, widen
from aroa_bt.app.recording.writer_process import ENDING


class Feed:
    """A process running ``python -m module`` fed frames (see the module's docstring)."""

    def __init__(self, module: str, queue_size: int, batch: int, ring_size: int = RING_SIZE) -> None:
        """``queue_size``: frames waiting for the process at most; ``batch``: frames written to the
        pipe at a time; ``ring_size``: bytes of the shared ring for the big arrays."""
        self.module, self._queue_size, self._batch, self._ring_size = module, queue_size, batch, ring_size
        #: Frames ``put`` found no room for.
        self.dropped = 0
        self._proc: subprocess.Popen | None = None
        self._sender: FrameSender | None = None
        self._ack_fd: int | None = None
        self._lock = threading.Lock()
        self._stopping = False
        self._events_done = 0

    @property
    def running(self) -> bool:
        """Started and not yet waited for."""
        return self._proc is not None

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    def open(self, start: dict[str, Any]) -> None:
        """Starts the process and hands it ``("start", start)``."""
        ring_fd, ring = shared_ring(self._ring_size)
        self._ack_fd, ack_w = os.pipe()
        # Ctrl-C and the like wait, for this process, until it is started.
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, ENDING)
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", self.module, str(ring_fd), str(ack_w)],
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, pass_fds=(ring_fd, ack_w))
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            os.close(ring_fd)
            os.close(ack_w)
        widen(self._proc.stdin.fileno())
        self._sender = FrameSender(self._proc.stdin.fileno(), self._ack_fd, ring, self._queue_size, self._batch)
        self._sender.send(("start", start), force=True)
        self._sender.flush()

    def reply(self) -> dict[str, Any]:
        """The process's next line; {} when there is none (it ended) or a line was cut short (a
        second Ctrl-C)."""
        try:
            return json.loads(self._proc.stdout.readline())
        except ValueError:
            return {}

    def put(self, frame: tuple[str, Any]) -> bool:
        """Hands a snapshot's frame over; False (counted in ``dropped``) when the queue is full."""
        with self._lock:
            if self._sender.send(frame):
                return True
            self.dropped += 1
            return False

    def force(self, *frames: tuple[str, Any]) -> None:
        """Hands frames over that are never dropped."""
        with self._lock:
            for frame in frames:
                self._sender.send(frame, force=True)

    def events(self, snap) -> None:
        """The run's events that came since the last snapshot seen here (the snapshot holds them
        all: none is missed), never dropped, even by a queue full at Ctrl-C."""
        self.force(*event_frames(snap.events[self._events_done:]))
        self._events_done = len(snap.events)

    def close(self) -> None:
        """The stop frame (with the drop count) after everything queued, once, then the pipe closed.
        Interrupted, it can be called again and goes on where it was."""
        if self._proc is None or self._proc.stdin.closed:
            return
        with self._lock:
            if not self._stopping:
                self._stopping = True
                self._sender.send(("stop", {"dropped": self.dropped}), force=True)
            self._sender.flush()
        self._proc.stdin.close()

    @property
    def stopping(self) -> bool:
        """The stop frame has gone (the process ending now is no surprise)."""
        return self._stopping

    def wait(self) -> int:
        """Waits for the process to end (after ``close`` and its last replies); its exit code."""
        proc = self._proc
        code = proc.wait()
        proc.stdout.close()
        os.close(self._ack_fd)  # only now: the process acknowledges the ring until it ends
        self._proc = None
        return code
