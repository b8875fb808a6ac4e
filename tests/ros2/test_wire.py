"""A mission in the simulator on a ROS 2 graph, checked from a separate Zenoh session against
rmw_zenoh's design document (ros2/rmw_zenoh, docs/design.md), rosbags' RIHS01 hashes and CDR
deserialiser, and the run's own result."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.ros2 import names, qos, topics
from aroa_bt.app.ros2.config import Ros2Config
from aroa_bt.app.ros2.view import Ros2View
from aroa_bt.app.runner import Run

pytestmark = pytest.mark.slow

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
TS = get_typestore(Stores.ROS2_JAZZY)
HASH = re.compile(r"^RIHS01_[0-9a-f]{64}$")


def test_names_as_the_design_document_gives_them():
    """The design document's own examples, made by this code."""
    chatter = "std_msgs/msg/String"
    h = TS.hash_rihs01(chatter)
    assert h == "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    assert names.data_key(0, "/chatter", chatter, h) == f"0/chatter/std_msgs::msg::dds_::String_/{h}"
    assert names.data_key(0, "/robot1/chatter", chatter, h) == f"0/robot1/chatter/std_msgs::msg::dds_::String_/{h}"
    listener = names.NodeName(2, "aac3178e146ba6f1fc6e6a4085e77f21", "/", "listener")
    assert listener.token() == "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    assert listener.entity_token(10, names.SUBSCRIPTION, "/chatter", chatter, h, qos.QoS(depth=10).keyexpr()) == (
        f"@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/{h}"
        "/::,10:,:,:,,")
    assert qos.QoS(depth=7).keyexpr() == "::,7:,:,:,,"
    assert qos.parse("::,7:,:,:,,") == qos.QoS(depth=7)
    assert qos.parse(qos.ROSOUT.keyexpr()) == qos.ROSOUT
    att = names.attachment(3, 1_700_000_000_123_456_789, bytes(range(16)))
    assert len(att) == 33 and att[16] == 16
    assert names.read_attachment(att) == (3, 1_700_000_000_123_456_789, bytes(range(16)))


@pytest.fixture(scope="module")
def box_run(tmp_path_factory):
    """box_avoidance, --fast, on a router of its own, seen by a listener that joined first."""
    from ros2_kit import Listener, free_port, session

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = session("router", endpoint)
    listener = Listener(endpoint)
    mission = load_mission(MISSIONS / "box_avoidance.yaml")
    view = Ros2View(Ros2Config(endpoint=endpoint), mission.params, "not run: simulator")
    view.connect()
    run = Run(mission, build_rig(mission, fast=True, seed=0))
    result = run.execute([view])
    # Every topic's last sample (the run's end) went through the router to the listener. Zenoh may
    # drop a sample that waits too long for room on a link (as rmw_zenoh's keep-last publishers
    # let it): on a machine this busy, the bridge at the lowest priority waits long; a few.
    def last_arrived(topic: str, n: int) -> bool:
        samples = listener.on(f"aroa/{topic}")
        return bool(samples) and names.read_attachment(samples[-1][2])[0] == n

    assert listener.wait(lambda: all(last_arrived(t, n) for t, n in view.published.items() if n), timeout=30), (
        {t: (len(listener.on(f"aroa/{t}")), n) for t, n in view.published.items() if len(listener.on(f"aroa/{t}")) != n})
    for topic, n in view.published.items():
        assert len(listener.on(f"aroa/{topic}")) >= 0.95 * n, (topic, len(listener.on(f"aroa/{topic}")), n)
    yield run, result, view, listener
    listener.close()
    router.close()


def _by_topic(listener, namespace="aroa"):
    out: dict[str, list] = {}
    for key, payload, att in listener.samples:
        domain, rest = key.split("/", 1)
        topic, dds, type_hash = rest.rsplit("/", 2)
        out.setdefault(topic, []).append((domain, dds, type_hash, payload, att))
    return out


def test_data_keys_types_and_hashes(box_run):
    run, result, view, listener = box_run
    assert result.arrived, result.reason
    seen = _by_topic(listener)
    wanted = {f"aroa/{t.name}": t for t in topics.PUBLISHED}
    for name in ("odom", "tf", "tf_static", "scan", "local_map", "map", "plan", "diagnostics", "rosout",
                 "kinect2/sd/image_depth_rect", "kinect2/sd/camera_info"):
        assert seen.get(f"aroa/{name}"), f"nothing on {name}"
    for topic, samples in seen.items():
        t = wanted[topic]
        for domain, dds, type_hash, payload, att in samples:
            assert domain == "0"
            assert dds == names.dds_type(t.type)
            assert HASH.match(type_hash) and type_hash == TS.hash_rihs01(t.type)
            assert payload[:4] == b"\x00\x01\x00\x00"  # CDR, little endian: the encapsulation header
            TS.deserialize_cdr(payload, t.type)  # every payload decodes as its type


def test_attachments(box_run):
    run, result, view, listener = box_run
    gids = {}
    for topic, samples in _by_topic(listener).items():
        decoded = [names.read_attachment(att) for *_, att in samples]
        sequence = [d[0] for d in decoded]  # in order, from 1, to the last put
        assert sequence[0] >= 1 and sequence == sorted(set(sequence)) and sequence[-1] == view.published[topic.split("/", 1)[1]], topic
        stamps = [d[1] for d in decoded]
        assert stamps == sorted(stamps) and abs(stamps[-1] / 1e9 - time.time()) < 600
        assert len({d[2] for d in decoded}) == 1
        gids[topic] = decoded[0][2]
    assert len(set(gids.values())) == len(gids)  # one GID per publisher


def test_liveliness_tokens(box_run):
    run, result, view, listener = box_run
    zid = view.zid
    node = f"@ros2_lv/0/{zid}/0/0/NN/%/%aroa/aroa"
    assert node in listener.tokens
    pubs = {}
    for token in listener.tokens - {node}:
        parts = token.split("/")
        assert len(parts) == 13, token
        admin, domain, z, nid, eid, kind, enclave, ns, node_name, topic, dds, type_hash, q = parts
        assert (admin, domain, z, nid, kind, enclave, ns, node_name) == ("@ros2_lv", "0", zid, "0", "MP", "%", "%aroa", "aroa")
        assert type_hash == TS.hash_rihs01(names.ros_type(dds))
        pubs[topic] = (int(eid), dds, qos.parse(q))
    assert set(pubs) == {"%aroa%" + t.name.replace("/", "%") for t in topics.PUBLISHED}
    assert len({eid for eid, *_ in pubs.values()}) == len(pubs)
    assert pubs["%aroa%tf_static"][2] == qos.QoS(durability=qos.TRANSIENT_LOCAL, depth=1)
    assert pubs["%aroa%rosout"][2].lifespan == (10, 0)
    assert pubs["%aroa%odom"][1] == "nav_msgs::msg::dds_::Odometry_"
    # The run over: every token withdrawn, as a ROS 2 node going away.
    assert listener.wait(lambda: listener.tokens <= listener.gone), listener.tokens - listener.gone


def _yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y ** 2 + q.z ** 2))


def _seconds(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _in_map(map_to_odom, x: float, y: float, yaw: float) -> tuple[float, float, float]:
    """A pose in odom, placed in map by a map -> odom transform."""
    t, q = map_to_odom.transform.translation, _yaw(map_to_odom.transform.rotation)
    return (t.x + x * math.cos(q) - y * math.sin(q), t.y + x * math.sin(q) + y * math.cos(q), yaw + q)


def test_values_against_the_run(box_run):
    run, result, view, listener = box_run
    seen = _by_topic(listener)
    # odom: the odometry's last pose; tf: odom -> base_link and the localisation's map -> odom,
    # which together are the estimated pose (the result's).
    last = TS.deserialize_cdr(seen["aroa/odom"][-1][3], "nav_msgs/msg/Odometry")
    odometry = run.snapshot.telemetry.pose
    assert (last.pose.pose.position.x, last.pose.pose.position.y) == (odometry.x, odometry.y)
    assert math.isclose((math.degrees(_yaw(last.pose.pose.orientation)) - (90 - odometry.heading) + 180) % 360, 180,
                        abs_tol=1e-9)
    assert last.header.frame_id == "odom" and last.child_frame_id == "base_link"
    tf = TS.deserialize_cdr(seen["aroa/tf"][-1][3], "tf2_msgs/msg/TFMessage").transforms
    assert [(t.header.frame_id, t.child_frame_id) for t in tf] == [("odom", "base_link"), ("map", "odom")]
    assert (tf[0].transform.translation.x, tf[0].transform.translation.y) == (odometry.x, odometry.y)
    loc = run.snapshot.localisation
    assert loc is not None and loc.state != "off"
    assert (tf[1].transform.translation.x, tf[1].transform.translation.y) == loc.correction[:2]
    pose = run.snapshot.pose  # the estimated pose, the result's
    x, y, yaw = _in_map(tf[1], odometry.x, odometry.y, _yaw(tf[0].transform.rotation))
    assert (x, y) == pytest.approx((pose.x, pose.y), abs=1e-9)
    assert math.isclose((math.degrees(yaw) - (90 - pose.heading) + 180) % 360, 180, abs_tol=1e-6)
    # The final error the result gives is the estimated pose's distance to the last waypoint.
    goal = run.mission.waypoints[-1]
    assert math.isclose(math.hypot(pose.x - goal.x, pose.y - goal.y), result.final_error_est_m, abs_tol=1e-4)
    # tf_static: the mount parameters.
    p = run.params
    static = TS.deserialize_cdr(seen["aroa/tf_static"][-1][3], "tf2_msgs/msg/TFMessage").transforms
    mount = {(s.header.frame_id, s.child_frame_id): s.transform for s in static}
    cam = mount[("base_link", "kinect2_link")].translation
    assert (cam.x, cam.y, cam.z) == pytest.approx((p.camera_offset_y, -p.camera_offset_x, p.camera_height))
    assert ("kinect2_link", "kinect2_ir_optical_frame") in mount and ("base_link", "kinect2_scan") in mount
    # The last scan: the run's last whole-view scan, counter-clockwise.
    wide = run.snapshot.scan.wide
    scan = TS.deserialize_cdr(seen["aroa/scan"][-1][3], "sensor_msgs/msg/LaserScan")
    assert scan.header.frame_id == "kinect2_scan"
    assert len(scan.ranges) == len(wide.bearings)
    assert math.isclose(scan.angle_min, -math.radians(wide.bearings[-1]), abs_tol=1e-6)
    hits = np.isfinite(wide.hit_range[::-1])
    np.testing.assert_allclose(scan.ranges[hits], wide.hit_range[::-1][hits].astype(np.float32))
    unseen = ~hits & (wide.free_range[::-1] <= 0)
    assert np.isnan(scan.ranges[unseen]).all() and np.isposinf(scan.ranges[~hits & ~unseen]).all()
    # Every hit of every scan, placed by tf (map -> odom -> base_link) and tf_static as RViz2 would,
    # lies on the world's box (0.3 x 0.2 m at (0, 1)), within the pose estimate's and the bins' error.
    scan_at = mount[("base_link", "kinect2_scan")].translation
    tfs = [TS.deserialize_cdr(s[3], "tf2_msgs/msg/TFMessage").transforms for s in seen["aroa/tf"]]
    tf_t = np.array([_seconds(t[0].header) for t in tfs])
    placed = on_box = 0
    for sample in seen["aroa/scan"]:
        sc = TS.deserialize_cdr(sample[3], "sensor_msgs/msg/LaserScan")
        r = sc.ranges.astype(np.float64)
        a = sc.angle_min + sc.angle_increment * np.arange(len(r))
        hit = np.isfinite(r)
        if not hit.any():
            continue
        odom_base, map_odom = tfs[max(0, int(np.searchsorted(tf_t, _seconds(sc.header), "right")) - 1)]
        ox, oy, yaw = _in_map(map_odom, odom_base.transform.translation.x, odom_base.transform.translation.y,
                              _yaw(odom_base.transform.rotation))
        bx, by = scan_at.x + r[hit] * np.cos(a[hit]), scan_at.y + r[hit] * np.sin(a[hit])
        wx = ox + bx * math.cos(yaw) - by * math.sin(yaw)
        wy = oy + bx * math.sin(yaw) + by * math.cos(yaw)
        on_box += int(((np.abs(wx) <= 0.15 + 0.1) & (np.abs(wy - 1.0) <= 0.10 + 0.1)).sum())
        placed += int(hit.sum())
    assert placed > 100 and on_box >= 0.95 * placed, (on_box, placed)
    # The local map and the map that lasts the mission: the run's last ones, 0..100 and -1
    # unknown, in map (the mission frame).
    for topic, snap in (("local_map", run.snapshot.local_map), ("map", run.snapshot.lasting_map)):
        grid = TS.deserialize_cdr(seen[f"aroa/{topic}"][-1][3], "nav_msgs/msg/OccupancyGrid")
        assert (grid.info.height, grid.info.width) == snap.grid.shape and grid.header.frame_id == "map", topic
        assert (grid.info.origin.position.x, grid.info.origin.position.y) == snap.origin
        assert math.isclose(grid.info.resolution, snap.resolution, rel_tol=1e-6)
        cells = grid.data.reshape(snap.grid.shape)
        assert ((cells == -1) == (snap.grid == 128)).all()
        assert (cells[snap.grid == 255] == 100).all() and (cells[snap.grid == 0] == 0).all()
    assert run.snapshot.lasting_map.grid.size > run.snapshot.local_map.grid.size / 2
    # The plan: the route ahead as the run left it (empty: arrived), and before that the waypoint.
    plans = [TS.deserialize_cdr(s[3], "nav_msgs/msg/Path") for s in seen["aroa/plan"]]
    assert [(ps.pose.position.x, ps.pose.position.y) for ps in plans[0].poses][-1] == (0.0, 2.0)
    assert plans[-1].poses == [] and result.arrived and plans[0].header.frame_id == "map"
    # rosout: the run's events, the end last.
    logs = [TS.deserialize_cdr(s[3], "rcl_interfaces/msg/Log") for s in seen["aroa/rosout"]]
    assert logs[-1].msg == f"mission_end: {result.reason}" and logs[-1].name == "aroa.aroa"
    assert [f"{e.kind}: {e.text}" for e in run.record.history()] == [log.msg for log in logs]
    diags = TS.deserialize_cdr(seen["aroa/diagnostics"][-1][3], "diagnostic_msgs/msg/DiagnosticArray")
    by_name = {s.name: s for s in diags.status}
    assert by_name["aroa: link"].level == 0 and by_name["aroa: camera"].level == 0
    assert by_name["aroa: pre-mission checks"].message == "not run: simulator"


def test_no_router_is_a_clear_error():
    from ros2_kit import free_port

    from aroa_bt.core.errors import InputError

    mission = load_mission(MISSIONS / "box_avoidance.yaml")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    for mode in ("client", "peer"):
        view = Ros2View(Ros2Config(endpoint=endpoint, mode=mode), mission.params, "")
        with pytest.raises(InputError, match=f"--ros2: no Zenoh router at {endpoint}"):
            view.connect()
