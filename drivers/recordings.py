"""Depth frames from recordings: the project's MCAP files, ROS 1 bags and ROS 2 bags.

The project's MCAP files (``aroa run --record``) hold the depth frames as ROS 2 ``sensor_msgs/Image``
in CDR (the frame number as the message's sequence) on the live graph's name (``recorded_depth_topic``)
and Foxglove messages in JSON, the camera model as ``foxglove.CameraCalibration``; MCAP files of
``foxglove.RawImage`` in JSON are read too. ROS 1 bags (``.bag``) and ROS 2 bags (a folder with
``metadata.yaml``, or its ``.db3`` / ``.mcap`` file) are read with ``rosbags``, no ROS install:
``sensor_msgs/Image`` and ``sensor_msgs/CameraInfo``. Depth is ``16UC1`` in millimetres or
``32FC1`` in metres.

``open_depth_recording`` reads the whole topic once when it opens, so a missing topic, an encoding
that is not depth, a frame of the wrong size or a truncated file is an error before anything
moves; frames are then decoded again one at a time, in order, as a replay asks for them.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
from aroa_bt.drivers.frame_readers import decode_depth_image

from aroa_bt.core.errors import InputError
from aroa_bt.perception.camera_model import CameraModel
from aroa_bt.perception.depth_correction import DepthCorrection

RECORDING_SUFFIXES = (".mcap", ".bag", ".db3")
IMAGE_TYPES = ("foxglove.RawImage", "sensor_msgs/msg/Image", "sensor_msgs/Image")
CAMERA_INFO_TYPES = ("foxglove.CameraCalibration", "sensor_msgs/msg/CameraInfo", "sensor_msgs/CameraInfo")
#: The channels of the project's own recordings that the replay reads (the depth image's:
#: ``recorded_depth_topic``).
CALIBRATION_TOPIC = "/camera/calibration"
DEPTH_CORRECTION_TOPIC = "/camera/depth_correction"
#: The depth image of the recordings made before it went on the live graph's name.
OLD_DEPTH_TOPIC = "/camera/depth"
INSTALL_FORMATS = "install the formats extra: pip install 'aroa-bt[formats]' (mcap, rosbags)"


def is_recording(path: str | Path) -> bool:
    """A recording rather than frame files: an MCAP file, a ROS bag or a ROS 2 bag folder."""
    p = Path(path)
    return p.suffix.lower() in RECORDING_SUFFIXES or (p.is_dir() and (p / "metadata.yaml").is_file())


def missing_formats(what: str, modules: tuple[str, ...] = ("mcap", "rosbags")) -> str | None:
    """None when the ``modules`` import; else what to install, for ``what`` (an option or a file)."""
    import importlib

    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError:
            return f"{what} needs the {name} package: {INSTALL_FORMATS}"
    return None


@dataclass(frozen=True)
class FrameInfo:
    """One frame of the recording: its stamp (s, the recording's clock) and the camera's
    sequence number (None when the format has none, as ROS 2's header)."""

    stamp: float
    seq: int | None


@dataclass(frozen=True)
class _Image:
    stamp: float
    seq: int | None
    width: int
    height: int
    step: int
    encoding: str
    big_endian: bool
    data: Any


class DepthRecording:
    """The depth topic of one recording: its frames in order and, when the recording has them,
    the camera model and the depth correction."""

    def __init__(self, path: Path, topic: str, topics: dict[str, str], frames: list[FrameInfo],
                 images: Callable[[], Iterator[_Image]], camera: CameraModel | None,
                 correction: DepthCorrection | None) -> None:
        self.path, self.topic, self.topics, self.frames = path, topic, topics, frames
        self.camera, self.correction = camera, correction
        self._images = images
        self._cursor: tuple[int, Iterator[_Image]] | None = None

    def __len__(self) -> int:
        return len(self.frames)

    def depth(self, index: int) -> np.ndarray:
        """Frame ``index`` as HxW float32 metres, NaN invalid. Reading forward is cheap; going
        back starts again from the beginning."""
        if not 0 <= index < len(self.frames):
            raise IndexError(index)
        if self._cursor is None or self._cursor[0] > index:
            self._cursor = (0, self._images())
        pos, it = self._cursor
        try:
            while True:
                image = next(it)
                if pos == index:
                    self._cursor = (pos + 1, it)
                    return self._decode(image)
                pos += 1
        except StopIteration:
            raise InputError(self.path, self.topic, "the recording changed while it was read") from None
        except Exception as e:
            raise _damaged(self.path, self.topic, e) from None

    def _decode(self, image: _Image) -> np.ndarray:
        return decode_depth_image(image.data, image.width, image.height, image.step, image.encoding,
                                  image.big_endian, str(self.path), self.topic)

    def close(self) -> None:
        """Close the file a replay reads the frames from."""
        if self._cursor is not None:
            self._cursor[1].close()
            self._cursor = None

    def __iter__(self) -> Iterator[tuple[FrameInfo, np.ndarray]]:
        for info, image in zip(self.frames, self._images()):
            yield info, self._decode(image)


def open_depth_recording(path: str | Path, topic: str | None = None) -> DepthRecording:
    """The depth frames of ``topic`` (default: the one depth image topic there is) in a recording."""
    p = Path(path)
    missing = missing_formats(str(p), ("mcap",) if p.suffix.lower() == ".mcap" else ("rosbags",))
    if missing:
        raise InputError(p, None, missing)
    if not p.exists():
        raise InputError(p, None, "recording not found (expected an .mcap file, a ROS .bag or a ROS 2 bag folder)")
    if p.suffix.lower() == ".mcap" and not _is_ros_mcap(p):
        source: _McapSource | _BagSource = _McapSource(p)
    else:
        missing = missing_formats(str(p), ("rosbags",))
        if missing:
            raise InputError(p, None, missing)
        source = _BagSource(p)
    topics = source.topics()
    topic = _pick_topic(p, topic, topics)
    if topics[topic] not in IMAGE_TYPES:
        raise InputError(p, topic, f"is {topics[topic]}, not an image; image topics: "
                                   f"{_listing({t: k for t, k in topics.items() if k in IMAGE_TYPES})}")
    frames: list[FrameInfo] = []
    size = None
    try:
        for image in source.images(topic):
            # Every frame is checked once now: a bad encoding or size fails before anything moves.
            decode_depth_image(image.data, image.width, image.height, image.step, image.encoding,
                               image.big_endian, str(p), topic)
            if size is None:
                size = (image.width, image.height)
            elif (image.width, image.height) != size:
                raise InputError(p, topic, f"frame {len(frames)} is {image.width}x{image.height}, "
                                           f"the first is {size[0]}x{size[1]}")
            frames.append(FrameInfo(image.stamp, image.seq))
        camera = source.camera_model(topic, topics)
        correction = source.depth_correction(topics)
    except InputError:
        raise
    except Exception as e:
        raise _damaged(p, topic, e) from None
    if not frames:
        raise InputError(p, topic, "has no messages")
    if camera is not None and (camera.width, camera.height) != size:
        raise InputError(p, topic, f"the frames are {size[0]}x{size[1]} but the camera info says "
                                   f"{camera.width}x{camera.height}")
    seqs = [f.seq for f in frames]
    if None in seqs or any(b <= a for a, b in zip(seqs, seqs[1:])):
        # No sequence numbers (ROS 2) or ones that do not count up (ROS 1 drivers that leave them 0).
        frames = [FrameInfo(f.stamp, None) for f in frames]
    return DepthRecording(p, topic, topics, frames, lambda: source.images(topic), camera, correction)


def recorded_depth_topic(path: str | Path, live_name: str, example: str) -> str:
    """The depth image topic of a recording of ``aroa run --record``: the live graph's ``live_name``
    (relative) under the run's ROS 2 namespace, whichever that was, or in older recordings
    ``/camera/depth``. ``example``: the fully qualified name an error gives, the default namespace's."""
    p = Path(path)
    topics = _McapSource(p).topics()
    live = sorted(t for t, k in topics.items() if t.endswith("/" + live_name) and k in IMAGE_TYPES)
    if len(live) > 1:
        raise InputError(p, None, f"several depth image topics ({', '.join(live)}): expected the one of the run's "
                                  f"ROS 2 namespace")
    if live:
        return live[0]
    if OLD_DEPTH_TOPIC in topics:
        return OLD_DEPTH_TOPIC
    raise InputError(p, None, f"no depth image: expected it on {example} ({live_name} under the run's ROS 2 "
                              f"namespace) or, in a recording made before it went there, on {OLD_DEPTH_TOPIC}; "
                              f"the topics there are: {_listing(topics)}")


# ------------------------------------------------------------------------------------------ helpers
def _listing(topics: dict[str, str]) -> str:
    return ", ".join(f"{t} ({k})" for t, k in sorted(topics.items())) or "none"


def _pick_topic(path: Path, topic: str | None, topics: dict[str, str]) -> str:
    if topic is not None:
        if topic not in topics:
            raise InputError(path, topic, f"no such topic; the topics there are: {_listing(topics)}")
        return topic
    images = sorted(t for t, k in topics.items() if k in IMAGE_TYPES)
    depth = [t for t in images if "depth" in t.lower()]
    if len(images) == 1:
        return images[0]
    if len(depth) == 1:
        return depth[0]
    if not images:
        raise InputError(path, None, f"no image topic; the topics there are: {_listing(topics)}")
    raise InputError(path, None, f"several image topics ({', '.join(images)}): pick the depth one with --topic")


def _damaged(path: Path, topic: str | None, e: Exception) -> InputError:
    detail = str(e) or type(e).__name__
    return InputError(path, topic, f"cannot be read: truncated or damaged ({type(e).__name__}: {detail})")


def _first(messages: Iterator[Any]) -> Any:
    """The first of ``messages`` (None if none), closing the reader behind them."""
    try:
        return next(messages, None)
    finally:
        messages.close()


def _is_ros_mcap(path: Path) -> bool:
    """An MCAP file that rosbag2 wrote (CDR messages) rather than the project's JSON recording."""
    from mcap.exceptions import McapError
    from mcap.records import Header
    from mcap.stream_reader import StreamReader

    try:
        with path.open("rb") as f:
            for record in StreamReader(f, skip_magic=False).records:
                return isinstance(record, Header) and record.profile in ("ros1", "ros2")
    except (McapError, OSError, EOFError) as e:
        raise _damaged(path, None, e) from None
    return False


def _model_from(width: int, height: int, k: Any, d: Any) -> CameraModel:
    k = np.asarray(k, dtype=np.float64).ravel()
    dist = tuple(float(v) for v in np.asarray(d, dtype=np.float64).ravel())
    return CameraModel(int(width), int(height), float(k[0]), float(k[4]), float(k[2]), float(k[5]),
                       dist if any(dist) else ())  # all zero: an undistorted (rectified) image


def _info_topic(image_topic: str, topics: dict[str, str]) -> str | None:
    """The camera info topic beside the image topic (same namespace), when there is one."""
    ns = image_topic.rsplit("/", 1)[0]
    infos = [t for t, k in topics.items() if k in CAMERA_INFO_TYPES and t.rsplit("/", 1)[0] == ns]
    return infos[0] if len(infos) == 1 else None


class _McapSource:
    """The project's MCAP recording (Foxglove schemas, JSON)."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def _messages(self, topics: list[str]) -> Iterator[tuple[Any, dict]]:
        from aroa_bt.drivers.cdr_image import IMAGE_SCHEMA, read_image_cdr
        from mcap.reader import make_reader

        with self.path.open("rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(topics=topics, log_time_order=False):
                if channel.message_encoding == "cdr" and schema is not None and schema.name == IMAGE_SCHEMA:
                    yield message, read_image_cdr(message.data)
                    continue
                if channel.message_encoding != "json":
                    raise InputError(self.path, channel.topic, f"messages in {channel.message_encoding!r}; "
                                                               "expected the project's JSON recording")
                yield message, json.loads(message.data)

    def topics(self) -> dict[str, str]:
        from mcap.exceptions import McapError
        from mcap.reader import make_reader

        try:
            with self.path.open("rb") as f:
                summary = make_reader(f).get_summary()
        except (McapError, OSError, EOFError, ValueError) as e:
            raise _damaged(self.path, None, e) from None
        if summary is None:
            raise InputError(self.path, None, "cannot be read: truncated (no summary at its end; the recording "
                                              "did not finish: `mcap recover` can rescue what it holds)")
        return {ch.topic: summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else ""
                for ch in summary.channels.values()}

    def images(self, topic: str) -> Iterator[_Image]:
        for message, m in self._messages([topic]):
            if "nanosec" in m:  # sensor_msgs/Image (CDR): the recorder's frame number is the sequence
                yield _Image(m["sec"] + m["nanosec"] * 1e-9, message.sequence, m["width"], m["height"], m["step"],
                             m["encoding"], m["is_bigendian"], m["data"])
                continue
            ts = m.get("timestamp") or {}
            yield _Image(ts.get("sec", 0) + ts.get("nsec", 0) * 1e-9, None, int(m["width"]),
                         int(m["height"]), int(m["step"]), m["encoding"], False, base64.b64decode(m["data"]))

    def camera_model(self, image_topic: str, topics: dict[str, str]) -> CameraModel | None:
        # The project's recordings have it in JSON; their camera_info beside the image (CDR) says the same.
        info = CALIBRATION_TOPIC if CALIBRATION_TOPIC in topics else _info_topic(image_topic, topics)
        m = _first(self._messages([info])) if info else None
        return None if m is None else _model_from(m[1]["width"], m[1]["height"], m[1]["K"], m[1].get("D", ()))

    def depth_correction(self, topics: dict[str, str]) -> DepthCorrection | None:
        if DEPTH_CORRECTION_TOPIC not in topics:
            return None
        m = _first(self._messages([DEPTH_CORRECTION_TOPIC]))
        return None if m is None else DepthCorrection(*(float(m[1][k]) for k in ("shift_m", "a", "b", "c")))


class _BagSource:
    """ROS 1 and ROS 2 bags through rosbags' AnyReader."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def _reader(self):
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        # ROS 2 bags older than Iron carry no message definitions: Humble's are the standard ones.
        return AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))

    def topics(self) -> dict[str, str]:
        try:
            with self._reader() as reader:
                return {c.topic: c.msgtype for c in reader.connections}
        except InputError:
            raise
        except Exception as e:
            raise _damaged(self.path, None, e) from None

    def _messages(self, topic: str) -> Iterator[Any]:
        with self._reader() as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            for conn, _t, raw in reader.messages(connections=conns):
                yield reader.deserialize(raw, conn.msgtype)

    def images(self, topic: str) -> Iterator[_Image]:
        for m in self._messages(topic):
            h = m.header
            yield _Image(h.stamp.sec + h.stamp.nanosec * 1e-9, getattr(h, "seq", None), int(m.width), int(m.height),
                         int(m.step), m.encoding, bool(m.is_bigendian), m.data)

    def camera_model(self, image_topic: str, topics: dict[str, str]) -> CameraModel | None:
        info = _info_topic(image_topic, topics)
        if info is None:
            return None
        m = _first(self._messages(info))
        if m is None:
            return None
        k, d = (m.k, m.d) if hasattr(m, "k") else (m.K, m.D)
        return _model_from(m.width, m.height, k, d)

    def depth_correction(self, topics: dict[str, str]) -> DepthCorrection | None:
        return None


@dataclass(frozen=True)
class RecordedRun:
    """What ``aroa replay`` needs of the project's recording besides the frames: the mission as
    it was run, the telemetry in order and the scans the run computed (by frame seq)."""

    path: Path
    mission: dict[str, Any]
    telemetry: list[dict[str, Any]]
    scans: dict[int, dict[str, Any]]
    start: float


def read_recorded_run(path: str | Path) -> RecordedRun:
    """The mission, telemetry and scans of a recording made by ``aroa run --record``."""
    p = Path(path)
    missing = missing_formats(str(p), ("mcap",))
    if missing:
        raise InputError(p, None, missing)
    if p.suffix.lower() != ".mcap" or not p.is_file():
        raise InputError(p, None, "expected an MCAP file written by `aroa run --record`")
    source = _McapSource(p)
    topics = source.topics()
    for topic in ("/mission", "/rover/telemetry"):
        if topic not in topics:
            raise InputError(p, topic, f"missing: not a recording of `aroa run --record`; the topics there are: "
                                       f"{_listing(topics)}")
    try:
        missions = [(msg.log_time, m) for msg, m in source._messages(["/mission"])]
        telemetry = [m for _msg, m in source._messages(["/rover/telemetry"])]
        scans = {int(m["seq"]): m for _msg, m in source._messages(["/perception/scan"])}
    except InputError:
        raise
    except Exception as e:
        raise _damaged(p, None, e) from None
    if not missions or not telemetry:
        raise InputError(p, "/mission" if not missions else "/rover/telemetry", "has no messages")
    telemetry.sort(key=lambda m: m["stamp"])
    return RecordedRun(p, missions[0][1], telemetry, scans, missions[0][0] * 1e-9)
