"""Depth frames as the ecosystem writes them: ROS 1 and ROS 2 bags with rosbags, MCAP with mcap."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

from aroa_bt.perception.camera_model import CameraModel

DEPTH_TOPIC = "/kinect2/sd/image_depth_rect"
INFO_TOPIC = "/kinect2/sd/camera_info"
#: A camera model other than the default, so a test sees when the camera info is read.
CAMERA = CameraModel(512, 424, 360.0, 361.0, 255.5, 211.5)


def frames(n: int = 4, seed: int = 0) -> list[np.ndarray]:
    """uint16 millimetre frames: the floor far away, a box ahead at a distance that changes, holes."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        d = np.full((CAMERA.height, CAMERA.width), 3000, np.uint16)
        d[150:330, 180:330] = 700 + 150 * i           # the box, nearer or farther
        d[rng.random(d.shape) < 0.05] = 0              # no depth
        out.append(d)
    return out


def as_metres(mm: np.ndarray) -> np.ndarray:
    """float32 metres exactly as a 16UC1 reader makes them."""
    return mm.astype(np.float32) * np.float32(0.001)


def _typestore(ros1: bool):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def _image(ts, ros1: bool, i: int, pixels: np.ndarray, encoding: str):
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=100 + i // 10, nanosec=(i % 10) * 100_000_000)
    header = (T["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id="kinect2_ir_optical_frame") if ros1 else
              T["std_msgs/msg/Header"](stamp=stamp, frame_id="kinect2_ir_optical_frame"))
    raw = np.ascontiguousarray(pixels).view(np.uint8).ravel()
    return T["sensor_msgs/msg/Image"](header=header, height=pixels.shape[0], width=pixels.shape[1],
                                      encoding=encoding, is_bigendian=0, step=pixels.shape[1] * pixels.itemsize,
                                      data=raw)


def _info(ts, ros1: bool, camera: CameraModel):
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=100, nanosec=0)
    k = np.array([camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1], np.float64)
    p = np.array([camera.fx, 0, camera.cx, 0, 0, camera.fy, camera.cy, 0, 0, 0, 1, 0], np.float64)
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    common = dict(height=camera.height, width=camera.width, distortion_model="plumb_bob",
                  binning_x=0, binning_y=0, roi=roi)
    if ros1:
        header = T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="kinect2_ir_optical_frame")
        return T["sensor_msgs/msg/CameraInfo"](header=header, D=np.zeros(5), K=k, R=np.eye(3).ravel(), P=p, **common)
    header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="kinect2_ir_optical_frame")
    return T["sensor_msgs/msg/CameraInfo"](header=header, d=np.zeros(5), k=k, r=np.eye(3).ravel(), p=p, **common)


def _pixels(mm: np.ndarray, encoding: str) -> np.ndarray:
    if encoding == "32FC1":
        return np.ascontiguousarray(as_metres(mm), "<f4")
    if encoding == "16UC1":
        return np.ascontiguousarray(mm, "<u2")
    return np.ascontiguousarray(np.stack([mm.astype(np.uint8)] * 3, axis=-1)).reshape(mm.shape[0], -1)  # rgb8


def write_ros1_bag(path: Path, mm_frames: list[np.ndarray], encoding: str = "16UC1",
                   camera: CameraModel | None = CAMERA, topic: str = DEPTH_TOPIC) -> Path:
    from rosbags.rosbag1 import Writer

    ts = _typestore(True)
    with Writer(path) as w:
        img = w.add_connection(topic, "sensor_msgs/msg/Image", typestore=ts)
        if camera is not None:
            info = w.add_connection(INFO_TOPIC, "sensor_msgs/msg/CameraInfo", typestore=ts)
            w.write(info, 100_000_000_000, ts.serialize_ros1(_info(ts, True, camera), "sensor_msgs/msg/CameraInfo"))
        for i, mm in enumerate(mm_frames):
            msg = _image(ts, True, i, _pixels(mm, encoding), encoding if encoding != "rgb" else "rgb8")
            w.write(img, 100_000_000_000 + i * 100_000_000, ts.serialize_ros1(msg, "sensor_msgs/msg/Image"))
    return path


def write_ros2_bag(path: Path, mm_frames: list[np.ndarray], encoding: str = "16UC1", storage: str = "sqlite3",
                   camera: CameraModel | None = CAMERA, topic: str = DEPTH_TOPIC) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = _typestore(False)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        img = w.add_connection(topic, "sensor_msgs/msg/Image", typestore=ts)
        if camera is not None:
            info = w.add_connection(INFO_TOPIC, "sensor_msgs/msg/CameraInfo", typestore=ts)
            w.write(info, 100_000_000_000, ts.serialize_cdr(_info(ts, False, camera), "sensor_msgs/msg/CameraInfo"))
        for i, mm in enumerate(mm_frames):
            msg = _image(ts, False, i, _pixels(mm, encoding), encoding if encoding != "rgb" else "rgb8")
            w.write(img, 100_000_000_000 + i * 100_000_000, ts.serialize_cdr(msg, "sensor_msgs/msg/Image"))
    return path


def write_foxglove_mcap(path: Path, mm_frames: list[np.ndarray], encoding: str = "16UC1",
                        topic: str = DEPTH_TOPIC) -> Path:
    """Frames as foxglove.RawImage JSON messages, written with the mcap library."""
    from mcap.writer import Writer

    from aroa_bt.app.recording.schemas import SCHEMAS

    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("foxglove.RawImage", "jsonschema", json.dumps(SCHEMAS["foxglove.RawImage"]).encode())
        cid = w.register_channel(topic, "json", sid)
        for i, mm in enumerate(mm_frames):
            px = _pixels(mm, encoding)
            msg = {"timestamp": {"sec": 100, "nsec": i * 100_000_000}, "frame_id": "camera", "width": mm.shape[1],
                   "height": mm.shape[0], "encoding": encoding if encoding != "rgb" else "rgb8", "step": px.shape[1] * px.itemsize,
                   "data": base64.b64encode(px.tobytes()).decode()}
            w.add_message(cid, log_time=100_000_000_000 + i * 100_000_000, publish_time=0,
                          data=json.dumps(msg).encode())
        w.finish()
    return path


def rename_topic(src: Path, dst: Path, old: str, new: str | None) -> Path:
    """A copy of an MCAP file with the channel ``old`` as ``new`` (None: without it), every other
    channel, message, sequence and metadata as they are: a recording as an older version wrote it."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    with src.open("rb") as f_in, dst.open("wb") as f_out:
        reader = make_reader(f_in)
        header = reader.get_header()
        w = Writer(f_out, compression=CompressionType.LZ4)
        w.start(profile=header.profile, library=header.library)
        schemas: dict[int, int] = {}
        channels: dict[int, int | None] = {}
        for schema, channel, message in reader.iter_messages():
            if channel.id not in channels:
                if schema.id not in schemas:
                    schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                topic = new if channel.topic == old else channel.topic
                channels[channel.id] = None if topic is None else w.register_channel(
                    topic, channel.message_encoding, schemas[schema.id], channel.metadata)
            if channels[channel.id] is not None:
                w.add_message(channels[channel.id], log_time=message.log_time, publish_time=message.publish_time,
                              data=message.data, sequence=message.sequence)
        for m in reader.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        w.finish()
    return dst
