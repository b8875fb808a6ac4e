"""`aroa run --record` writes the ROS 2 topics of `--ros2` too: the bridge's names (topics.py) in the
mission's namespace, the depth image among them, ros2msg schemas, CDR payloads that rosbags decodes,
the last odom at the run's estimated pose; and the file still replays. Made without Zenoh."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mcap")
pytest.importorskip("rosbags")

from mcap.reader import make_reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from aroa_bt.app.mission import load_mission  # noqa: E402
from aroa_bt.app.recording.mcap_writer import McapRecorder  # noqa: E402
from aroa_bt.app.recording.schemas import CHANNELS  # noqa: E402
from aroa_bt.app.rig import build_rig  # noqa: E402
from aroa_bt.app.ros2 import topics  # noqa: E402
from aroa_bt.app.ros2.messages import OPTICAL_FRAME, heading_of_yaw, yaw_of_quaternion  # noqa: E402
from aroa_bt.app.ros2.names import qualified  # noqa: E402
from aroa_bt.app.ros2.stream import DEPTH_IMAGE  # noqa: E402
from aroa_bt.app.runner import Run  # noqa: E402
from aroa_bt.cli import main as aroa  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "box_avoidance.yaml"
#: Every topic the bridge publishes, by the bridge's own table.
RECORDED = {t.name: t.type for t in topics.PUBLISHED}


def ros_channels(path: Path, namespace: str):
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    return {ch.topic: (ch.message_encoding, summary.schemas[ch.schema_id])
            for ch in summary.channels.values() if ch.topic.startswith(namespace + "/")}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    mission = load_mission(MISSION)
    run = Run(mission, build_rig(mission, fast=True))
    recorder = McapRecorder(path, queue_size=1_000_000)  # nothing dropped: the last odom is the run's last pose
    result = run.execute([recorder])
    return path, run, result, recorder


def test_the_ros2_topics_are_the_bridges_with_ros2msg_schemas(recorded):
    path, _, _, recorder = recorded
    channels = ros_channels(path, "/aroa")
    ts = get_typestore(Stores.ROS2_JAZZY)
    # Names and types as the live graph has them, the depth image and its camera_info too.
    assert {name: schema.name for name, (_, schema) in channels.items()} == {
        qualified("/aroa", t.name): t.type for t in topics.PUBLISHED}
    with path.open("rb") as f:  # and the depth image is not there a second time, under another name
        summary = make_reader(f).get_summary()
    assert [ch.topic for ch in summary.channels.values()
            if summary.schemas[ch.schema_id].name == "sensor_msgs/msg/Image"] == [qualified("/aroa", DEPTH_IMAGE)]
    for name, type_name in RECORDED.items():
        encoding, schema = channels[f"/aroa/{name}"]
        assert (encoding, schema.name, schema.encoding) == ("cdr", type_name, "ros2msg")
        # The message and its dependencies, as rosbag2's MCAP writer stores them.
        assert schema.data.decode() == ts.generate_msgdef(type_name, ros_version=2)[0]
        assert "\nMSG: " in schema.data.decode() or type_name == "tf2_msgs/msg/TFMessage"
    assert recorder.error is None and recorder.dropped == 0


def _in_map(map_to_odom, x: float, y: float, yaw: float) -> tuple[float, float, float]:
    """A pose in odom, placed in map by a map -> odom transform."""
    t, r = map_to_odom.transform.translation, map_to_odom.transform.rotation
    q = yaw_of_quaternion(r.x, r.y, r.z, r.w)
    return (t.x + x * math.cos(q) - y * math.sin(q), t.y + x * math.sin(q) + y * math.cos(q), yaw + q)


def test_every_payload_decodes_and_the_last_odom_is_the_estimated_pose(recorded):
    path, run, result, _ = recorded
    ts = get_typestore(Stores.ROS2_JAZZY)
    count: dict[str, int] = {}
    last: dict[str, object] = {}
    frames: dict[str, list[int]] = {}  # the log times of the depth image and its camera_info
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=[f"/aroa/{n}" for n in RECORDED]):
            msg = ts.deserialize_cdr(message.data, schema.name)  # raises on a payload that does not fit its type
            assert msg.__msgtype__ == schema.name
            count[channel.topic] = count.get(channel.topic, 0) + 1
            last[channel.topic] = msg
            if channel.topic.startswith("/aroa/kinect2/"):
                frames.setdefault(channel.topic, []).append(message.log_time)
            if channel.topic == "/aroa/odom":  # stamps on the run's clock, as the log time
                assert message.log_time == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert all(count.get(f"/aroa/{n}", 0) > 0 for n in RECORDED), count
    assert count["/aroa/odom"] == count["/aroa/tf"] > 100
    assert count["/aroa/scan"] > 100 and count["/aroa/kinect2/sd/camera_info"] > 10
    # Every depth frame with its camera model, at its stamp, in the camera's optical frame, as live.
    assert frames["/aroa/kinect2/sd/image_depth_rect"] == frames["/aroa/kinect2/sd/camera_info"]
    image, info = last["/aroa/kinect2/sd/image_depth_rect"], last["/aroa/kinect2/sd/camera_info"]
    assert image.header.frame_id == info.header.frame_id == OPTICAL_FRAME
    assert (image.encoding, image.width, image.height) == ("32FC1", info.width, info.height)
    assert count["/aroa/rosout"] == len(run.record.events)
    # odom: the odometry's last pose; with tf's map -> odom, the estimated pose (the result's).
    odom, odometry = last["/aroa/odom"], run.snapshot.telemetry.pose
    p = odom.pose.pose
    assert (p.position.x, p.position.y) == (odometry.x, odometry.y)
    yaw = yaw_of_quaternion(p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w)
    assert heading_of_yaw(yaw) == pytest.approx(odometry.heading, abs=1e-6)
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    tf = last["/aroa/tf"].transforms
    assert [(t.header.frame_id, t.child_frame_id) for t in tf] == [("odom", "base_link"), ("map", "odom")]
    x, y, heading = _in_map(tf[1], p.position.x, p.position.y, yaw)
    pose = run.snapshot.pose
    assert (x, y) == pytest.approx((pose.x, pose.y), abs=1e-9)
    assert heading_of_yaw(heading) == pytest.approx(pose.heading, abs=1e-6)
    assert [x, y] == pytest.approx(result.final_pose[:2], abs=1e-4)  # the result rounds to 0.1 mm


def test_it_still_replays(recorded, tmp_path):
    path, _, _, _ = recorded
    out = tmp_path / "replay.json"
    assert aroa(["replay", str(path), "--fast", "--view", "quiet", "--result", str(out)]) == 0
    scans = json.loads(out.read_text())["scans"]
    assert scans["compared"] == scans["same"] > 100 and not scans["differ"]


def test_the_missions_namespace_names_them(tmp_path):
    import argparse
    import dataclasses

    from aroa_bt.app.recording.options import recorder_views
    from aroa_bt.app.ros2.config import Ros2Config

    mission = load_mission(MISSION)
    args = argparse.Namespace(record=tmp_path / "r.mcap", record_depth_rate=None)
    (default,) = recorder_views(args, mission)
    assert default.ros2.namespace == "/aroa"
    mission = dataclasses.replace(mission, ros2=Ros2Config(namespace="/rover1"))  # the mission's ros2: block
    (recorder,) = recorder_views(args, mission)
    assert recorder.ros2.namespace == "/rover1"

    class Short:
        def start(self, run):
            pass

        def update(self, run):
            if run.ticks == 30:
                run.operator.stop("enough")

        def stop(self, run, result):
            pass

    Run(mission, build_rig(mission, fast=True)).execute([recorder, Short()])
    assert recorder.error is None
    assert set(ros_channels(args.record, "/rover1")) == {f"/rover1/{name}" for name in RECORDED}
    assert not ros_channels(args.record, "/aroa")
    with args.record.open("rb") as f:
        assert {ch.topic for ch in make_reader(f).get_summary().channels.values()} >= set(CHANNELS)


def test_the_writer_needs_no_zenoh(tmp_path):
    """The writer, with Zenoh made unimportable, writes the ROS 2 topics: tf_static at the start, rosout."""
    path = tmp_path / "r.mcap"
    code = f"""
import sys
sys.modules["zenoh"] = None
from aroa_bt.app.recording.writer_process import Recording
from aroa_bt.app.ros2.view import MOUNT
mount = {{k: 0.1 for k in MOUNT}}
r = Recording({{"path": {str(path)!r}, "t": 0.0, "depth_rate_hz": None, "mission": b"{{}}", "depth_correction": b"{{}}",
               "ros2": {{"namespace": "/aroa", "distro": "jazzy", "checks": "", "mount": mount, "ranges": [0.5, 4.5]}}}})
r.add("event", {{"t": 0.5, "kind": "mission_end", "text": "arrived"}})
r.finish(0)
assert r.error is None, r.error
assert not [m for m, mod in sys.modules.items() if mod is not None and m.startswith("zenoh") or m in ("aroa_bt.app.ros2.node", "aroa_bt.app.ros2.bridge_process")]
"""
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
    with path.open("rb") as f:
        got = [(c.topic, m.log_time) for _, c, m in make_reader(f).iter_messages(topics=["/aroa/tf_static", "/aroa/rosout"])]
    assert got == [("/aroa/tf_static", 0), ("/aroa/rosout", 500_000_000)]
