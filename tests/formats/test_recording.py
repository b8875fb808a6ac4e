"""`aroa run --record`: one MCAP file, read back with the mcap library, every channel at its rate;
a blocked writer drops with a counter instead of slowing the tick; Ctrl-C leaves a readable file;
a recorded mission replays to the same scans."""

from __future__ import annotations

import base64
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from aroa_bt.cli import main as aroa
from aroa_bt.app.mission import load_mission
from aroa_bt.perception.local_map import MapSnapshot
from aroa_bt.app.recording import items as record_items
from aroa_bt.app.recording import messages as record_messages
from aroa_bt.drivers.cdr_image import read_image_cdr
from aroa_bt.app.recording.mcap_writer import McapRecorder
from aroa_bt.app.recording.pipe import RING_SIZE
from aroa_bt.app.recording.schemas import CHANNELS
from aroa_bt.app.rig import build_rig
from aroa_bt.app.ros2.names import qualified
from aroa_bt.app.ros2.stream import DEPTH_IMAGE
from aroa_bt.app.runner import Run
from formats_bags import rename_topic

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "box_avoidance.yaml"
#: The depth image: the live graph's name in the default namespace (the other ROS 2 topics: test_recording_ros2).
DEPTH = qualified("/aroa", DEPTH_IMAGE)


class Seen:
    """What the run put in its snapshots, counted as the recorder should have written it."""

    def __init__(self) -> None:
        self.depth, self.telemetry, self.sent, self.scan, self.maps = set(), set(), set(), set(), set()
        self.ticks = 0

    def start(self, run) -> None:
        pass

    def update(self, run) -> None:
        s = run.snapshot
        self.ticks += 1
        if s.depth is not None:
            self.depth.add(s.depth.seq)
        if s.telemetry is not None:
            self.telemetry.add(s.telemetry.seq)
        if s.sent is not None and s.sent.command is not None:
            self.sent.add(s.sent.seq)
        if s.scan is not None:
            self.scan.add(s.scan.seq)
        if s.local_map is not None:
            self.maps.add(s.local_map.stamp)

    def stop(self, run, result) -> None:
        pass


def read(path: Path):
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages: dict[str, list] = {}
        for schema, channel, message in reader.iter_messages(topics=[*CHANNELS, DEPTH]):
            body = read_image_cdr(message.data) if channel.message_encoding == "cdr" else json.loads(message.data)
            if channel.message_encoding == "cdr":
                body["sequence"] = message.sequence
            messages.setdefault(channel.topic, []).append((schema.name, message.log_time * 1e-9, body))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return summary, messages, metadata


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    mission = load_mission(MISSION)
    run = Run(mission, build_rig(mission, fast=True))
    seen = Seen()
    recorder = McapRecorder(path, queue_size=1_000_000)  # this test counts every message: nothing dropped
    result = run.execute([recorder, seen])
    return path, run, result, seen, recorder


def test_every_channel_is_there_with_its_schema_and_rate(recorded):
    path, run, result, seen, recorder = recorded
    summary, messages, metadata = read(path)
    assert {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()
            if ch.topic in CHANNELS} == CHANNELS
    assert {ch.topic for ch in summary.channels.values() if ch.message_encoding != "json" and ch.topic in CHANNELS} == set()
    depth = next(ch for ch in summary.channels.values() if ch.topic == DEPTH)
    assert (depth.message_encoding, summary.schemas[depth.schema_id].name, summary.schemas[depth.schema_id].encoding) == (
        "cdr", "sensor_msgs/msg/Image", "ros2msg")
    assert "/camera/depth" not in {ch.topic for ch in summary.channels.values()}  # the image is there once
    assert metadata["aroa.recorder"]["dropped_snapshots"] == "0" and recorder.error is None
    count = {topic: len(messages.get(topic, [])) for topic in [*CHANNELS, DEPTH]}
    assert count["/mission"] == count["/camera/calibration"] == count["/camera/depth_correction"] == 1
    assert count["/tree/status"] == result.ticks == seen.ticks
    assert count[DEPTH] == len(seen.depth) > 100
    assert count["/rover/telemetry"] == count["/rover/pose"] == count["/tf"] == len(seen.telemetry) > 100
    sent = seen.sent | {run.link.sent.seq}  # and the STOP the runner sends after the last tick
    assert count["/rover/commands"] == len(sent) > 1 and messages["/rover/commands"][-1][2]["command"] == "STOP"
    assert count["/perception/scan"] == len(seen.scan) > 100
    assert count["/map/local"] == len(seen.maps)
    assert count["/events"] == len(run.record.events)
    # Rates: the tree every tick, the frames at the camera's 30 fps.
    period = lambda topic: float(np.median(np.diff([t for _, t, _ in messages[topic]])))  # noqa: E731
    assert period("/tree/status") == pytest.approx(run.params.tick_period, rel=0.02)
    assert period(DEPTH) == pytest.approx(1 / 30, rel=0.05)
    assert period("/perception/scan") == pytest.approx(1 / 30, rel=0.05)
    assert period("/rover/telemetry") <= 1 / 20 + 1e-6


def test_messages_say_what_the_run_saw(recorded):
    path, run, result, seen, _ = recorded
    _, messages, _ = read(path)
    mission = messages["/mission"][0][2]
    assert mission["waypoints"] == [[w.x, w.y] for w in run.mission.waypoints]
    assert mission["params"]["tick_rate"] == run.params.tick_rate and "BehaviorTree" in mission["tree_xml"]
    image = messages[DEPTH][-1][2]
    assert (image["encoding"], image["height"], image["width"], image["step"]) == ("32FC1", 424, 512, 2048)
    pixels = np.frombuffer(image["data"], "<f4").reshape(424, 512)
    assert np.isnan(pixels).any() and np.nanmax(pixels) < 10  # metres, NaN where no depth
    # Read as ROS 2 tools read it: rosbags' own CDR deserializer agrees field by field.
    from rosbags.typesys import Stores, get_typestore

    with path.open("rb") as f:
        raw = list(make_reader(f).iter_messages(topics=[DEPTH]))[-1][2]
    msg = get_typestore(Stores.ROS2_HUMBLE).deserialize_cdr(raw.data, "sensor_msgs/msg/Image")
    assert (msg.encoding, msg.width, msg.height, msg.step) == ("32FC1", 512, 424, 2048)
    np.testing.assert_array_equal(msg.data.view("<f4").reshape(424, 512), pixels)
    assert raw.sequence == image["sequence"] == max(seen.depth)
    last_tree = messages["/tree/status"][-1][2]
    assert last_tree["tick"] == result.ticks and last_tree["nodes"][0]["uid"] == 1
    assert messages["/rover/commands"][-1][2]["command"] == "STOP"  # every mission ends in STOP
    assert messages["/events"][-1][2]["message"] == result.reason
    k = messages["/camera/calibration"][0][2]["K"]
    assert (k[0], k[2]) == (run.rig.obstacles.detector.camera.fx, run.rig.obstacles.detector.camera.cx)
    # Foxglove's JSON parser takes no NaN or Infinity: numbers that are not finite are null.
    with path.open("rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=["/perception/scan", "/rover/telemetry"]):
            assert b"NaN" not in message.data and b"Infinity" not in message.data
    scan = messages["/perception/scan"][-1][2]
    assert None in scan["column_nearest"] or all(v is not None for v in scan["column_nearest"])
    # The whole view as the localisation reads it: each hit at its own bearing, within its bin.
    wide = [m[2]["wide"] for m in messages["/perception/scan"] if m[2]["wide"] is not None][-1]
    bearings, hit_bearing = np.array(wide["bearings"]), np.array(wide["hit_bearing"])
    assert hit_bearing.shape == np.array(wide["ray_bearings"]).shape == bearings.shape
    assert np.abs(hit_bearing - bearings).max() <= 0.5 and (hit_bearing != bearings).any()


def test_a_recorded_mission_replays_to_the_same_scans(recorded, tmp_path, capsys):
    path, run, result, seen, _ = recorded
    out = tmp_path / "replay.json"
    assert aroa(["replay", str(path), "--fast", "--view", "quiet", "--result", str(out)]) == 0
    scans = json.loads(out.read_text())["scans"]
    assert scans["compared"] == scans["same"] == scans["recorded"] == len(seen.scan) and not scans["differ"]
    assert f"{scans['same']} the same" in capsys.readouterr().out


def test_a_recording_with_the_depth_image_on_the_old_camera_depth_still_replays(recorded, tmp_path, capsys):
    """Recordings made before the depth image went on the live graph's name have it on /camera/depth."""
    path, _, _, seen, _ = recorded
    old = rename_topic(path, tmp_path / "old.mcap", DEPTH, "/camera/depth")
    out = tmp_path / "replay.json"
    assert aroa(["replay", str(old), "--fast", "--view", "quiet", "--result", str(out)]) == 0
    scans = json.loads(out.read_text())["scans"]
    assert scans["compared"] == scans["same"] == scans["recorded"] == len(seen.scan) and not scans["differ"]
    capsys.readouterr()
    for rec, topic in ((old, "/camera/depth"), (path, DEPTH)):  # `aroa detect` finds either on its own
        assert aroa(["detect", str(rec), "--frame", "3"]) == 0
        assert capsys.readouterr().out.startswith(f"{rec} {topic}: {len(seen.depth)} frames 512x424")


def test_a_recording_without_its_depth_image_names_the_file_and_both_topics(recorded, tmp_path, capsys):
    bare = rename_topic(recorded[0], tmp_path / "bare.mcap", DEPTH, None)
    assert aroa(["replay", str(bare), "--fast", "--view", "quiet"]) == 2
    err, listing = capsys.readouterr().err.split("the topics there are: ")
    assert f"{bare}: no depth image" in err and DEPTH in err and "/camera/depth;" in err
    assert "/camera/depth_correction" in listing  # and what the file has instead


def test_the_replay_finds_a_scan_that_differs(recorded, tmp_path):
    """The comparison can fail: a replay with a different detection does not match."""
    from aroa_bt.app.commands.replay import build_replay, compare_scans

    path = recorded[0]
    run, collector, rec = build_replay(path)
    det = run.rig.obstacles.detector
    real_scan = det.scan
    det.scan = lambda depth, **kw: real_scan(np.where(np.isfinite(depth), depth * 0.9, depth), **kw)
    run.execute([collector])
    scans = compare_scans(rec.scans, collector.scans)
    assert scans["compared"] > 10 and scans["same"] < scans["compared"]


def test_the_replay_finds_a_whole_view_scan_that_differs_where_the_columns_do_not(recorded):
    """What the localisation reads is compared too: hits a hundredth of a degree off their
    bearing, the columns unchanged, do not match."""
    import dataclasses

    from aroa_bt.app.commands.replay import build_replay, compare_scans

    run, collector, rec = build_replay(recorded[0])
    det = run.rig.obstacles.detector
    real_scan = det.scan

    def turned(depth, **kw):
        s = real_scan(depth, **kw)
        if s.wide is None:
            return s
        return dataclasses.replace(s, wide=dataclasses.replace(s.wide, hit_bearing=s.wide.hit_bearings() + 0.01))

    det.scan = turned
    run.execute([collector])
    scans = compare_scans(rec.scans, collector.scans)
    assert scans["compared"] > 10 and scans["same"] == 0, scans


def test_the_grid_message_holds_the_map_row_by_row():
    grid = np.arange(12, dtype=np.uint8).reshape(3, 4)  # 3 rows (y), 4 columns (x)
    m = json.loads(record_messages.grid(record_items.local_map(MapSnapshot(grid, (-1.0, 2.0), 0.04, 5.0))))
    assert (m["column_count"], m["row_stride"], m["cell_stride"]) == (4, 4, 1)
    assert m["pose"]["position"] == {"x": -1.0, "y": 2.0, "z": 0.0} and m["fields"][0]["type"] == 1  # UINT8
    np.testing.assert_array_equal(np.frombuffer(base64.b64decode(m["data"]), np.uint8).reshape(3, 4), grid)


def test_a_blocked_writer_drops_with_a_counter_and_never_blocks_the_tick(tmp_path):
    mission = load_mission(MISSION)
    run = Run(mission, build_rig(mission, fast=True))
    recorder = McapRecorder(tmp_path / "r.mcap", queue_size=4)
    slowest = []

    class Timer:
        def start(self, run):
            pass

        def update(self, run):
            t = time.perf_counter()
            recorder.update(run)
            slowest.append(time.perf_counter() - t)
            if run.ticks == 60:
                run.operator.stop("enough")

        def stop(self, run, result):
            os.kill(recorder.feed.pid, signal.SIGCONT)
            recorder.stop(run, result)

    recorder_start = recorder.start

    class Starter:
        def start(self, run):
            recorder_start(run)
            os.kill(recorder.feed.pid, signal.SIGSTOP)  # the writer (the disk) hangs

        def update(self, run):
            pass

        def stop(self, run, result):
            pass

    run.execute([Starter(), Timer()])
    # A blocking write would hang here until the writer goes on at the end; a shared machine may
    # delay the tick now and then, so the bound is on the median and a generous maximum.
    assert float(np.median(slowest)) < 1e-3 and max(slowest) < 0.1
    _, messages, metadata = read(tmp_path / "r.mcap")
    assert metadata["aroa.recorder"]["dropped_snapshots"] == str(recorder.dropped) and recorder.error is None
    # Every frame's pixels go with its tick: the shared ring holds some, the queue four, the rest drop.
    held = RING_SIZE // (424 * 512 * 4) + 1
    assert 0 < len(messages["/tree/status"]) <= 4 + held and recorder.dropped >= 60 - 4 - held
    # Each tick was written or counted as dropped: none lost without a count. Every event was written,
    # the last saying why the run ended: a full queue drops snapshots, never events.
    assert len(messages["/tree/status"]) + recorder.dropped == run.ticks
    assert [m[2]["message"] for m in messages["/events"]][-1].endswith("enough")
    assert len(messages["/events"]) == len(run.record.events)


def test_ctrl_c_leaves_a_readable_file(tmp_path):
    path = tmp_path / "run.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "aroa_bt.cli", "run", str(MISSION), "--view", "log",
                             "--record", str(path)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (path.exists() and path.stat().st_size > 2_000_000):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    summary, messages, metadata = read(path)
    assert summary is not None and len(messages[DEPTH]) > 5
    assert messages["/rover/commands"][-1][2]["command"] == "STOP"
    assert "interrupted" in messages["/events"][-1][2]["message"]


def test_record_bad_paths_and_rates_are_exit_2_before_anything_moves(tmp_path, capsys):
    assert aroa(["run", str(MISSION), "--fast", "--view", "quiet", "--record", str(tmp_path / "no" / "r.mcap")]) == 2
    assert "--record" in capsys.readouterr().err
    assert aroa(["run", str(MISSION), "--fast", "--view", "quiet", "--record", str(tmp_path)]) == 2
    assert "it is a folder" in capsys.readouterr().err
    for bad in ("-1", "nan", "fast"):
        with pytest.raises(SystemExit) as e:
            aroa(["run", str(MISSION), "--record", str(tmp_path / "r.mcap"), "--record-depth-rate", bad])
        assert e.value.code == 2
    assert aroa(["run", str(MISSION), "--view", "quiet", "--record-depth-rate", "5"]) == 2
    assert "needs --record" in capsys.readouterr().err


def test_without_mcap_record_says_what_to_install(tmp_path):
    code = ("import sys; sys.modules['mcap'] = None; from aroa_bt.cli import main; "
            f"sys.exit(main(['run', {str(MISSION)!r}, '--fast', '--view', 'quiet', '--record', {str(tmp_path / 'r.mcap')!r}]))")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "pip install 'aroa-bt[formats]'" in p.stderr and "mcap" in p.stderr
    assert not (tmp_path / "r.mcap").exists()
    code = ("import sys; sys.modules['rosbags'] = None; from aroa_bt.cli import main; "
            f"sys.exit(main(['detect', {str(tmp_path / 'k.bag')!r}]))")
    (tmp_path / "k.bag").write_bytes(b"#ROSBAG V2.0\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "rosbags" in p.stderr and "aroa-bt[formats]" in p.stderr


def test_a_set_depth_rate_records_fewer_frames_and_still_replays(tmp_path, capsys):
    path = tmp_path / "slow.mcap"
    mission = load_mission(MISSION)
    run = Run(mission, build_rig(mission, fast=True))
    run.execute([McapRecorder(path, depth_rate_hz=10.0, queue_size=1_000_000)])
    _, messages, _ = read(path)
    times = [t for _, t, _ in messages[DEPTH]]
    assert float(np.median(np.diff(times))) == pytest.approx(0.1, rel=0.05)
    assert aroa(["replay", str(path), "--fast", "--view", "quiet"]) == 0
    assert "the same" in capsys.readouterr().out


def test_the_depth_rate_is_the_option_else_the_parameter_and_0_is_every_frame(tmp_path):
    import argparse

    from aroa_bt.core.params import Params
    from aroa_bt.app.recording.options import recorder_views

    def rate(option, params=Params()):
        args = argparse.Namespace(record=tmp_path / "r.mcap", record_depth_rate=option)
        return recorder_views(args, argparse.Namespace(params=params, uses_sim=True))[0].depth_rate_hz

    assert rate(None) == Params().record_depth_rate > 0
    assert rate(None, Params().with_overrides(record_depth_rate=5.0)) == 5.0
    assert rate(None, Params().with_overrides(record_depth_rate=0.0)) is None  # every frame
    assert rate(15.0, Params().with_overrides(record_depth_rate=5.0)) == 15.0
    assert rate(0.0) is None


class NoDrivers:
    """Stands between the recorder and the run: only the snapshot, the setup, the mission and the
    clock; reading the rig, the link or the record fails the test."""

    def __init__(self, run) -> None:
        self._run = run

    def __getattr__(self, name):
        if name in ("snapshot", "setup", "mission", "clock"):
            return getattr(self._run, name)
        raise AssertionError(f"the recorder read run.{name}")


def test_the_recorder_reads_only_the_snapshots_and_what_is_fixed_at_the_start(tmp_path):
    from aroa_bt.perception.depth_correction import DepthCorrection
    from aroa_bt.app.snapshot import Setup

    mission = load_mission(MISSION)
    run = Run(mission, build_rig(mission, fast=True))
    run.setup = Setup(depth_correction=DepthCorrection(shift_m=0.012, a=0.001))
    recorder = McapRecorder(tmp_path / "r.mcap", queue_size=100_000)

    class Behind:
        def start(self, run):
            recorder.start(NoDrivers(run))

        def update(self, run):
            recorder.update(NoDrivers(run))
            if run.ticks == 90:
                run.operator.stop("enough")

        def stop(self, run, result):
            recorder.stop(NoDrivers(run), result)

    result = run.execute([Behind()])
    _, messages, _ = read(tmp_path / "r.mcap")
    correction = messages["/camera/depth_correction"][0][2]
    assert (correction["shift_m"], correction["a"]) == (0.012, 0.001)
    events = [body["message"] for _, _, body in messages["/events"]]
    assert events == [e.text for e in run.record.events] and "enough" in events[-1]
    assert messages["/rover/commands"][-1][2]["command"] == "STOP" and result.last_command == "STOP"
