"""Frames from the tick's process to the recording's writer process: a pipe and a shared ring.

A frame is an object pickled (protocol 5). Its big arrays (a depth frame, the local map:
``OUT_OF_BAND`` bytes or more) go out of band, into a ring of memory both processes map: one copy,
where a pipe costs two and a page allocation per write. The pipe carries the frame's header (the pickle's length, where
its arrays lie in the ring) and the pickle. The reader says on a pipe of its own how far it has
read the ring; only that part is written again. An array bigger than half the ring stays in the
pickle.

``FrameSender`` never blocks: while the pipe or the ring is full, frames wait in a queue of at most
``max_frames``, and a frame that finds that queue full is refused, for the caller to count. It
writes to the pipe ``batch`` frames at a time: one system call, and one wake-up of the reader,
for several ticks.
"""

from __future__ import annotations

import collections
import fcntl
import mmap
import os
import pickle
import select
import struct
import tempfile
from typing import Any, BinaryIO, Iterator

OUT_OF_BAND = 4 * 1024
RING_SIZE = 16 << 20  # 18 depth frames of the Kinect v2
_HEAD = struct.Struct("<IIQ")  # out-of-band arrays, the pickle's length, where the ring is read up to after it
_PLACE = struct.Struct("<II")  # an array's offset in the ring, its length
_ACK = struct.Struct("<Q")
_WRITEV_MAX = 64


def shared_ring(size: int = RING_SIZE) -> tuple[int, mmap.mmap]:
    """A file descriptor of ``size`` bytes of memory (for the reader to map too) and its mapping."""
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create("aroa-recording")
    else:  # not Linux: an unlinked temporary file
        fd, name = tempfile.mkstemp(prefix="aroa-recording-")
        os.unlink(name)
    os.ftruncate(fd, size)
    ring = mmap.mmap(fd, size)
    zeros = bytes(1 << 20)
    for at in range(0, size, len(zeros)):  # its pages now, not on the tick's first frames
        ring[at:at + len(zeros)] = zeros[:size - at]
    return fd, ring


def widen(fd: int, size: int = 1 << 20) -> None:
    """Let the pipe hold ``size`` bytes (many ticks' frames, while the reader catches up) where
    Linux allows it; else keep its size."""
    try:
        fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, size)
    except (AttributeError, OSError):  # not Linux, or over /proc/sys/fs/pipe-max-size
        pass


class _Frame:
    __slots__ = ("body", "arrays", "out")

    def __init__(self, body: bytes, arrays: list[memoryview]) -> None:
        self.body, self.arrays = body, arrays
        self.out: memoryview | None = None  # header and pickle, once the arrays are in the ring


class FrameSender:
    """Frames onto the pipe ``fd``, in order, whole, their big arrays through ``ring``; the reader
    acknowledges on ``ack_fd``. Both descriptors are made non-blocking."""

    def __init__(self, fd: int, ack_fd: int, ring: mmap.mmap, max_frames: int, batch: int = 1) -> None:
        for f in (fd, ack_fd):
            os.set_blocking(f, False)
        self._fd, self._ack_fd, self._ring, self._max_frames, self._batch = fd, ack_fd, ring, max_frames, batch
        self._frames: collections.deque[_Frame] = collections.deque()
        self._placed = 0  # the first frames of the queue, whose arrays are in the ring
        self._written = self._read = 0  # bytes of the ring ever written (with the gaps at its end), ever read
        #: The reader is gone (it died): nothing more can be sent.
        self.broken = False

    def send(self, obj: Any, force: bool = False) -> bool:
        """Queue ``obj``, its arrays into the ring if it has room, and a batch onto the pipe if one is
        ready; False (nothing queued) when the queue is full or the reader gone. ``force`` queues
        it even over the bound."""
        self._place_queued()
        if self.broken or (len(self._frames) >= self._max_frames and not force):
            return False
        arrays: list[memoryview] = []

        def in_band(buf: pickle.PickleBuffer) -> bool:
            raw = buf.raw()
            if not OUT_OF_BAND <= raw.nbytes <= len(self._ring) // 2:
                return True
            arrays.append(raw)
            return False

        self._frames.append(_Frame(pickle.dumps(obj, protocol=5, buffer_callback=in_band), arrays))
        if self._placed >= self._batch:
            self.pump()
        else:
            self._place_queued()
        return True

    def _place_queued(self) -> None:
        while self._placed < len(self._frames):
            frame = self._frames[self._placed]
            if not self._place(frame):
                # The reader's acknowledgements only when the ring looks full: a system call lets
                # another thread of this process take the interpreter, and keep it for a while.
                if not (self._take_acks() and self._place(frame)):
                    return
            self._placed += 1

    def pump(self) -> None:
        """Write queued frames, several per system call, until the pipe or the ring is full."""
        self._place_queued()
        while self._placed and not self.broken:
            try:
                n = os.writev(self._fd, [self._frames[i].out for i in range(min(self._placed, _WRITEV_MAX))])
            except BlockingIOError:
                return
            except BrokenPipeError:
                self._gone()
                return
            while n:
                frame = self._frames[0]
                if n < len(frame.out):
                    frame.out = frame.out[n:]
                    return
                n -= len(frame.out)
                self._frames.popleft()
                self._placed -= 1

    def flush(self) -> None:
        """Every queued frame onto the pipe, waiting for the reader as long as it takes."""
        while self._frames and not self.broken:
            self.pump()
            if self._frames and not self.broken:
                waiting_for_the_ring = not self._placed
                select.select([self._ack_fd] if waiting_for_the_ring else [], [] if waiting_for_the_ring else [self._fd],
                              [], 1.0)

    def _place(self, frame: _Frame) -> bool:
        """The frame's arrays into the ring, if it has room for all; then its header."""
        size, at, places = len(self._ring), self._written, []
        for a in frame.arrays:
            offset = at % size
            if offset + a.nbytes > size:  # no wrapping inside an array: start again at 0
                at += size - offset
                offset = 0
            places.append((offset, a.nbytes))
            at += a.nbytes
        if at - self._read > size:
            return False
        for (offset, n), a in zip(places, frame.arrays):
            self._ring[offset:offset + n] = a
        self._written = at
        head = _HEAD.pack(len(places), len(frame.body), at) + b"".join(_PLACE.pack(*p) for p in places)
        frame.out, frame.arrays = memoryview(head + frame.body), []
        return True

    def _take_acks(self) -> bool:
        """True when the reader has read more of the ring."""
        read = self._read
        while True:
            try:
                data = os.read(self._ack_fd, 8 * 512)
            except BlockingIOError:
                return self._read > read
            if not data:
                self._gone()
                return False
            (self._read,) = _ACK.unpack_from(data, len(data) - _ACK.size)  # each ack is written whole

    def _gone(self) -> None:
        self.broken = True
        self._frames.clear()
        self._placed = 0


def _read_exact(stream: BinaryIO, n: int) -> bytearray | None:
    buf = bytearray(n)
    view, got = memoryview(buf), 0
    while got < n:
        k = stream.readinto(view[got:])
        if not k:
            return None
        got += k
    return buf


def read_frames(stream: BinaryIO, ring: mmap.mmap, ack_fd: int) -> Iterator[Any]:
    """Each frame's object until the sender closes the pipe (or a frame is cut short). Its arrays
    from the ring are views of it: the ring is acknowledged as read when the next one is asked for."""
    view = memoryview(ring)
    read_up_to = None
    while True:
        if read_up_to is not None:
            os.write(ack_fd, _ACK.pack(read_up_to))
        head = _read_exact(stream, _HEAD.size)
        if head is None:
            return
        n, body_size, end = _HEAD.unpack(head)
        places = _read_exact(stream, n * _PLACE.size)
        body = _read_exact(stream, body_size)
        if places is None or body is None:
            return
        arrays = [view[offset:offset + size] for offset, size in _PLACE.iter_unpack(places)]
        yield pickle.loads(body, buffers=arrays)
        read_up_to = end if n else None
