"""Organized point clouds: ROS ``sensor_msgs/PointCloud2`` bytes and PCL ``.pcd`` files -> HxWx3.

Both decode with numpy views (a structured dtype with the fields' offsets and the message's
strides): no loop over points. The result is float32 x, y, z in the camera frame (x right, y down,
z forward), NaN where the source has no point; ``Detector.scan_points`` takes it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from aroa_bt.core.errors import InputError

#: sensor_msgs/PointField datatypes.
POINTFIELD_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


@dataclass(frozen=True)
class PointField:
    name: str
    offset: int
    datatype: int
    count: int = 1


def _field(f: Any) -> PointField:
    if isinstance(f, PointField):
        return f
    if isinstance(f, Mapping):
        return PointField(str(f["name"]), int(f["offset"]), int(f["datatype"]), int(f.get("count", 1)))
    return PointField(str(f.name), int(f.offset), int(f.datatype), int(getattr(f, "count", 1)))


def decode_pointcloud2(fields: Iterable[Any], point_step: int, row_step: int, is_bigendian: bool,
                       height: int, width: int, data: bytes) -> np.ndarray:
    """The x, y, z fields of a PointCloud2 as an HxWx3 float32 array (a copy).

    ``fields`` are PointField-like (objects or mappings with name, offset, datatype). Padding
    between points (point_step) and at row ends (row_step) is honoured through strides.
    """
    by_name = {f.name: f for f in map(_field, fields)}
    missing = [n for n in "xyz" if n not in by_name]
    if missing:
        raise ValueError(f"PointCloud2 has no field {', '.join(missing)} (fields: {', '.join(by_name)})")
    order = ">" if is_bigendian else "<"
    names, formats, offsets = [], [], []
    for n in "xyz":
        f = by_name[n]
        if f.datatype not in POINTFIELD_DTYPES:
            raise ValueError(f"PointCloud2 field {n} has unknown datatype {f.datatype}")
        names.append(n)
        formats.append(order + POINTFIELD_DTYPES[f.datatype])
        offsets.append(f.offset)
    dt = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step})
    need = (height - 1) * row_step + width * point_step if height and width else 0
    buf = memoryview(data)
    if len(buf) < need:
        raise ValueError(f"PointCloud2 data has {len(buf)} bytes, {height}x{width} points need {need}")
    view = np.ndarray((height, width), dtype=dt, buffer=buf, strides=(row_step, point_step))
    out = np.empty((height, width, 3), dtype=np.float32)
    for i, n in enumerate("xyz"):
        out[..., i] = view[n]
    return out


def decode_message(msg: Any) -> np.ndarray:
    """``decode_pointcloud2`` on a message object with the PointCloud2 attribute names."""
    return decode_pointcloud2(msg.fields, msg.point_step, msg.row_step, bool(msg.is_bigendian),
                              msg.height, msg.width, bytes(msg.data))


def encode_pointcloud2(xyz: np.ndarray, point_step: int = 16, is_bigendian: bool = False,
                       row_pad: int = 0) -> dict[str, Any]:
    """An organized cloud as PointCloud2 fields (x, y, z float32 at offsets 0, 4, 8), for tests and
    tools that publish clouds."""
    h, w = xyz.shape[:2]
    row_step = w * point_step + row_pad
    buf = np.zeros(h * row_step, dtype=np.uint8)
    order = ">" if is_bigendian else "<"
    view = np.ndarray((h, w, 3), dtype=order + "f4", buffer=buf, strides=(row_step, point_step, 4))
    view[...] = xyz
    fields = [PointField(n, 4 * i, 7, 1) for i, n in enumerate("xyz")]
    return {"fields": fields, "point_step": point_step, "row_step": row_step, "is_bigendian": is_bigendian,
            "height": h, "width": w, "data": buf.tobytes()}


# ------------------------------------------------------------------------------------------ PCD
_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4",
              ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4", ("U", 8): "u8", ("I", 8): "i8"}


def lzf_decompress(data: bytes, size: int) -> bytes:
    """LZF (liblzf, as PCL's binary_compressed uses): literal runs and back references."""
    src = memoryview(data)
    out = bytearray()
    ip, n = 0, len(src)
    while ip < n:
        ctrl = src[ip]
        ip += 1
        if ctrl < 32:
            out += src[ip:ip + ctrl + 1]
            ip += ctrl + 1
            continue
        length = ctrl >> 5
        if length == 7:
            length += src[ip]
            ip += 1
        ref = len(out) - ((ctrl & 0x1F) << 8) - src[ip] - 1
        ip += 1
        length += 2
        if ref < 0:
            raise ValueError("corrupt LZF data (reference before the start)")
        dist = len(out) - ref
        if length <= dist:
            out += out[ref:ref + length]
        else:
            # Overlapping copy: the last `dist` bytes repeat.
            chunk = bytes(out[ref:])
            out += (chunk * (length // dist + 1))[:length]
    if len(out) != size:
        raise ValueError(f"LZF data decompressed to {len(out)} bytes, expected {size}")
    return bytes(out)


def read_pcd(path: str | Path) -> np.ndarray:
    """An organized PCL ``.pcd`` (ASCII, binary or binary_compressed) as HxWx3 float32 x, y, z."""
    file = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise InputError(file, None, f"cannot read the point cloud: {e.strerror}") from None
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise InputError(file, "DATA", "header ends before the DATA line")
        line = raw[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        header[key.upper()] = vals
        if key.upper() == "DATA":
            break
    for key in ("FIELDS", "SIZE", "TYPE", "WIDTH", "HEIGHT", "DATA"):
        if key not in header:
            raise InputError(file, key, "missing from the PCD header")
    names = header["FIELDS"]

    def whole(key: str, vals: list[str], one: bool = False) -> list[int]:
        # Each value a positive whole number; WIDTH and HEIGHT hold exactly one.
        try:
            nums = [int(v) for v in vals]
        except ValueError:
            nums = []
        if not nums or min(nums) <= 0 or (one and len(nums) != 1):
            what = "one positive whole number" if one else "positive whole numbers"
            raise InputError(file, key, f"expected {what}, got {' '.join(vals) or 'nothing'}")
        return nums

    sizes = whole("SIZE", header["SIZE"])
    counts = whole("COUNT", header["COUNT"]) if "COUNT" in header else [1] * len(names)
    (width,), (height,) = whole("WIDTH", header["WIDTH"], True), whole("HEIGHT", header["HEIGHT"], True)
    if len(header["DATA"]) != 1:
        got = " ".join(header["DATA"]) or "nothing"
        raise InputError(file, "DATA", f"expected ascii, binary or binary_compressed, got {got}")
    types = header["TYPE"]
    if not (len(names) == len(sizes) == len(types) == len(counts)):
        raise InputError(file, "FIELDS", "FIELDS, SIZE, TYPE and COUNT have different lengths")
    if any(n not in names for n in "xyz"):
        raise InputError(file, "FIELDS", f"expected fields x y z, got {' '.join(names)}")
    try:
        kinds = [_PCD_TYPES[(t.upper(), s)] for t, s in zip(types, sizes)]
    except KeyError:
        raise InputError(file, "TYPE", f"unsupported TYPE/SIZE {types} {sizes}") from None
    npts = width * height
    mode = header["DATA"][0].lower()
    body = raw[pos:]
    out = np.empty((npts, 3), dtype=np.float32)
    try:
        if mode == "ascii":
            table = np.loadtxt(body.decode("ascii").splitlines(), dtype=np.float64, ndmin=2)
            if table.shape[0] != npts:
                raise InputError(file, "POINTS", f"header says {npts} points, the data has {table.shape[0]}")
            col = np.cumsum([0] + counts)
            for i, n in enumerate("xyz"):
                out[:, i] = table[:, col[names.index(n)]]
        elif mode == "binary":
            # PCL pads nothing: the fields follow each other, point after point.
            # Padding fields are all named "_": give repeated names a suffix.
            unique = [n if names.count(n) == 1 else f"{n}#{i}" for i, n in enumerate(names)]
            dt = np.dtype([(n, "<" + k, (c,) if c > 1 else ()) for n, k, c in zip(unique, kinds, counts)])
            arr = np.frombuffer(body, dtype=dt, count=npts)
            for i, n in enumerate("xyz"):
                out[:, i] = arr[n]
        elif mode == "binary_compressed":
            csize, usize = np.frombuffer(body[:8], dtype="<u4")
            data = lzf_decompress(body[8:8 + int(csize)], int(usize))
            # Field-major: every point's first field, then every point's second field, ...
            off = 0
            for n, k, s, c in zip(names, kinds, sizes, counts):
                block = np.frombuffer(data, dtype="<" + k, count=npts * c, offset=off)
                if n in "xyz" and len(n) == 1:
                    out[:, "xyz".index(n)] = block[::c]
                off += npts * s * c
        else:
            raise InputError(file, "DATA", f"expected ascii, binary or binary_compressed, got {mode}")
    except (ValueError, IndexError, UnicodeDecodeError) as e:
        raise InputError(file, "DATA", f"point data does not match the header: {e}") from None
    return out.reshape(height, width, 3)
