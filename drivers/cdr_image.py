"""A depth frame as a ROS 2 ``sensor_msgs/msg/Image`` in CDR (little endian), written and read here.

The recorder's busiest message: CDR carries the pixels as they are, where JSON would need base64.
Layout (XCDR1, fields aligned to their size from the end of the 4-byte encapsulation header):
``stamp.sec`` int32, ``stamp.nanosec`` uint32, ``frame_id`` string, ``height`` and ``width``
uint32, ``encoding`` string, ``is_bigendian`` uint8, ``step`` uint32, ``data`` uint8 sequence.
A string is its uint32 length with the NUL, the bytes and the NUL.
"""

from __future__ import annotations

import functools
import math
import struct
from typing import Any

import numpy as np

IMAGE_SCHEMA = "sensor_msgs/msg/Image"
_LE_CDR = b"\x00\x01\x00\x00"


def _string(buf: bytearray, text: str) -> None:
    _align(buf, 4)
    raw = text.encode() + b"\x00"
    buf += struct.pack("<I", len(raw)) + raw


def _align(buf: bytearray, n: int) -> None:
    while len(buf) % n:
        buf.append(0)


@functools.lru_cache(maxsize=8)
def _after_stamp(height: int, width: int, frame_id: str) -> bytes:
    """Every field after the stamp: the same for every frame of one camera."""
    body = bytearray(8)  # the stamp's place, for the alignment
    _string(body, frame_id)
    _align(body, 4)
    body += struct.pack("<II", height, width)
    _string(body, "32FC1")
    body.append(0)  # little endian
    _align(body, 4)
    body += struct.pack("<II", 4 * width, 4 * width * height)
    return bytes(body[8:])


def image_cdr(depth: np.ndarray, stamp: float, frame_id: str = "camera") -> bytes:
    """A depth image (HxW float32 metres, taken at ``stamp`` s) as a 32FC1 Image message.

    The pixels are copied once, straight from the array: this runs for every recorded frame."""
    depth = np.ascontiguousarray(depth, dtype="<f4")
    h, w = depth.shape
    ns = max(0, int(round(stamp * 1e9)))
    stamp = struct.pack("<iI", ns // 1_000_000_000, ns % 1_000_000_000)
    return b"".join((_LE_CDR, stamp, _after_stamp(h, w, frame_id), depth))


def read_image_cdr(data: bytes | memoryview) -> dict[str, Any]:
    """The fields of a little-endian CDR ``sensor_msgs/msg/Image``; ``data`` a view of the pixels."""
    mv = memoryview(data)
    if bytes(mv[:4]) != _LE_CDR:
        raise ValueError("not a little-endian CDR message")
    body = mv[4:]
    pos = 0

    def take(fmt: str, align: int) -> tuple:
        nonlocal pos
        pos = int(math.ceil(pos / align) * align)
        out = struct.unpack_from(fmt, body, pos)
        pos += struct.calcsize(fmt)
        return out

    def string() -> str:
        nonlocal pos
        (n,) = take("<I", 4)
        text = bytes(body[pos:pos + n - 1]).decode()
        pos += n
        return text

    sec, nsec = take("<iI", 4)
    frame_id = string()
    height, width = take("<II", 4)
    encoding = string()
    (big,) = take("<B", 1)
    step, n = take("<II", 4)
    if pos + n > len(body):
        raise ValueError(f"the image's {n} bytes of pixels are cut short at {len(body) - pos}")
    return {"sec": sec, "nanosec": nsec, "frame_id": frame_id, "height": height, "width": width,
            "encoding": encoding, "is_bigendian": bool(big), "step": step, "data": body[pos:pos + n]}
