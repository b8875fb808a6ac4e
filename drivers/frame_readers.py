"""Depth frames read from files, and depth images decoded from the messages of recordings.

Files: 16-bit PNG/TIFF images with a depth scale (metres per unit: TUM RGB-D 1/5000, PCL and
libfreenect2 millimetres 0.001), float TIFF in metres, or ``.npy`` / ``.npz`` float metres.
Messages (ROS ``sensor_msgs/Image``, Foxglove ``RawImage``): ``16UC1`` (and ``mono16``) in
millimetres, ``32FC1`` in metres, as the ROS depth image convention (REP 118) has them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from aroa_bt.core.errors import InputError

FRAME_SUFFIXES = (".png", ".tif", ".tiff", ".npy", ".npz")
#: libfreenect2 and PCL write depth in millimetres.
DEFAULT_DEPTH_SCALE = 0.001
#: Depth image encodings of messages: numpy type and metres per unit (REP 118).
DEPTH_ENCODINGS = {"16UC1": ("u2", 0.001), "mono16": ("u2", 0.001), "32FC1": ("f4", 1.0)}


def read_depth_file(path: str | Path, depth_scale: float | None = None) -> np.ndarray:
    """One depth frame as HxW float32 metres, NaN where invalid (0, negative or not finite).

    Integer images are multiplied by ``depth_scale`` (default 0.001: millimetres); float images
    and arrays are metres unless a ``depth_scale`` is given. An ``.npz`` holds the frame under
    ``depth`` or as its only array.
    """
    import cv2

    file = str(path)
    p = Path(path)
    if not p.is_file():
        raise InputError(file, None, "depth frame not found")
    suffix = p.suffix.lower()
    if suffix == ".npy":
        try:
            arr = np.load(p, allow_pickle=False)
        except (ValueError, EOFError) as e:  # EOFError: an empty file
            raise InputError(file, None, f"not a numpy array file: {e}") from None
    elif suffix == ".npz":
        try:
            with np.load(p, allow_pickle=False) as z:
                keys = list(z.keys())
                if "depth" in keys:
                    arr = z["depth"]
                elif len(keys) == 1:
                    arr = z[keys[0]]
                else:
                    raise InputError(file, "depth", f"expected an array named depth (arrays: {', '.join(keys)})")
        except (ValueError, OSError) as e:
            raise InputError(file, None, f"not a numpy .npz file: {e}") from None
    elif suffix in (".png", ".tif", ".tiff"):
        arr = cv2.imread(file, cv2.IMREAD_UNCHANGED)
        if arr is None:
            raise InputError(file, None, "cannot decode the image")
    else:
        raise InputError(file, None, f"unknown depth frame type {suffix!r}; expected one of {', '.join(FRAME_SUFFIXES)}")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.ndim != 2:
        raise InputError(file, None, f"expected a single-channel depth image, got shape {arr.shape}")
    if np.issubdtype(arr.dtype, np.integer):
        if arr.dtype.itemsize == 1:
            raise InputError(file, None, "an 8-bit image holds no depth; expected 16-bit depth units")
        scale = DEFAULT_DEPTH_SCALE if depth_scale is None else depth_scale
    elif np.issubdtype(arr.dtype, np.floating):
        scale = 1.0 if depth_scale is None else depth_scale
    else:
        raise InputError(file, None, f"unsupported depth type {arr.dtype}")
    if not (scale > 0 and math.isfinite(scale)):
        raise InputError(file, "depth_scale", f"expected a positive number of metres per unit, got {scale}")
    depth = arr.astype(np.float32) * np.float32(scale)
    depth[~(depth > 0) | ~np.isfinite(depth)] = np.nan
    return depth


def decode_depth_image(data: bytes | memoryview, width: int, height: int, step: int, encoding: str,
                       big_endian: bool, where: str, key: str | None) -> np.ndarray:
    """A depth image message's pixels as HxW float32 metres, NaN where invalid. ``where`` and
    ``key`` name the file and the topic in errors."""
    if encoding not in DEPTH_ENCODINGS:
        raise InputError(where, key, f"image encoding {encoding!r} is not depth; expected one of "
                                     f"{', '.join(DEPTH_ENCODINGS)} (16UC1 millimetres, 32FC1 metres)")
    kind, scale = DEPTH_ENCODINGS[encoding]
    dtype = np.dtype(kind).newbyteorder(">" if big_endian else "<")
    row = width * dtype.itemsize
    if width <= 0 or height <= 0 or step < row or len(data) < step * (height - 1) + row:
        raise InputError(where, key, f"image of {width}x{height} {encoding} with row step {step} "
                                     f"does not fit its {len(data)} bytes")
    buf = np.frombuffer(data, np.uint8, count=step * (height - 1) + row)
    rows = np.lib.stride_tricks.as_strided(buf, (height, row), (step, 1))
    depth = np.ascontiguousarray(rows).view(dtype).reshape(height, width).astype(np.float32)
    if scale != 1.0:
        depth *= np.float32(scale)
    depth[~(depth > 0) | ~np.isfinite(depth)] = np.nan
    return depth
