"""Reads a FileLogger2 ``.btlog`` as Groot2 does: header, tree XML, start time, 9-byte transitions."""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Btlog:
    magic: bytes
    protocol: int
    xml: bytes
    start_us: int
    transitions: list[tuple[int, int, int]]  # (microseconds after the start, uid, status)

    def final(self) -> dict[int, int]:
        out: dict[int, int] = {}
        for _, uid, status in self.transitions:
            out[uid] = status
        return out

    def last_results(self) -> dict[int, int]:
        """The last status other than IDLE of each node that left IDLE."""
        out: dict[int, int] = {}
        for _, uid, status in self.transitions:
            if status != 0:
                out[uid] = status
        return out


def read(path: Path) -> Btlog:
    data = path.read_bytes()
    magic, protocol = data[:18], data[18]
    (n,) = struct.unpack_from("<i", data, 19)
    xml = data[23:23 + n]
    (start,) = struct.unpack_from("<q", data, 23 + n)
    body = data[31 + n:]
    assert len(body) % 9 == 0, f"{path}: {len(body)} bytes of transitions is not a whole number of 9-byte records"
    trans = [(int.from_bytes(body[i:i + 6], "little"), int.from_bytes(body[i + 6:i + 8], "little"), body[i + 8])
             for i in range(0, len(body), 9)]
    return Btlog(magic, protocol, xml, start, trans)
