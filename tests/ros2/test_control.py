"""Control from the ROS 2 graph (``--ros2-control``), checked as the console checks an operator's
input, and a late joiner served the transient-local topics: a mission in the simulator, a
separate Zenoh session that publishes as rmw_zenoh does and subscribes as a late ROS 2 tool would."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import zenoh
import zenoh.ext
from aroa_bt.app.rate import TokenBucket
from ros2_kit import Listener, free_port, put, session
from rosbags.typesys import Stores, get_typestore

from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.ros2 import control, names, topics
from aroa_bt.app.ros2.config import Ros2Config
from aroa_bt.app.ros2.view import Ros2View
from aroa_bt.app.runner import Run

pytestmark = pytest.mark.slow

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types


class AtTick:
    """A view after the bridge that, at tick ``tick``, calls ``act(run)``; the tick waits for it,
    as it would for nothing else (the bridge is a process of its own and goes on meanwhile)."""

    def __init__(self, acts: dict[int, Callable[[Run], None]]) -> None:
        self.acts = acts
        self.done: list[int] = []

    def start(self, run: Run) -> None:
        pass

    def update(self, run: Run) -> None:
        act = self.acts.get(run.snapshot.tick)
        if act is not None:
            act(run)
            self.done.append(run.snapshot.tick)

    def stop(self, run: Run, result: Any) -> None:
        pass


def _header(frame: str) -> Any:
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=frame)


def _pose(x: float, y: float) -> Any:
    return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                       orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))


def goal(x: float, y: float, frame: str = "map") -> bytes:
    return bytes(TS.serialize_cdr(T["geometry_msgs/msg/PoseStamped"](header=_header(frame), pose=_pose(x, y)),
                                  "geometry_msgs/msg/PoseStamped"))


def flag(value: bool) -> bytes:
    return bytes(TS.serialize_cdr(T["std_msgs/msg/Bool"](data=value), "std_msgs/msg/Bool"))


def estimate(x: float, y: float, yaw_deg: float = 0.0, frame: str = "map", w: float | None = None) -> bytes:
    """A 2D Pose Estimate: ``yaw_deg`` anticlockwise from map's x (REP 103); ``w`` forces the
    quaternion's w (a damaged one)."""
    half = math.radians(yaw_deg) / 2.0
    q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(half), w=math.cos(half) if w is None else w)
    pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=q)
    cov = np.zeros(36)
    cov[0] = cov[7] = 0.05 ** 2
    cov[35] = math.radians(3.0) ** 2
    msg = T["geometry_msgs/msg/PoseWithCovarianceStamped"](
        header=_header(frame), pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov))
    return bytes(TS.serialize_cdr(msg, "geometry_msgs/msg/PoseWithCovarianceStamped"))


#: A payload that is no message: a CDR header and a few bytes.
DAMAGED = b"\x00\x01\x00\x00\x07"


def send(lst: Listener, topic: str, payload: bytes, namespace: str = "/aroa") -> None:
    put(lst.session, 0, names.qualified(namespace, topic), topics.BY_NAME[topic].type, payload)


def _mission_view(endpoint: str, control_on: bool = True):
    mission = load_mission(MISSIONS / "box_avoidance.yaml")
    view = Ros2View(Ros2Config(endpoint=endpoint, control=control_on), mission.params, "not run: simulator")
    view.connect()
    return mission, view


@pytest.fixture
def graph():
    """A router of its own and a listener on it."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = session("router", endpoint)
    lst = Listener(endpoint)
    yield endpoint, lst
    lst.close()
    router.close()


def test_control_messages_are_checked_as_operator_input(graph):
    endpoint, lst = graph
    mission, view = _mission_view(endpoint)
    # The bridge subscribes to the four control topics, each with its token, as a ROS 2 node.
    wanted = {"%aroa%" + t.name.replace("/", "%") for t in topics.CONTROL}
    assert lst.wait(lambda: wanted <= {k.split("/")[9] for k in lst.tokens if k.split("/")[5] == "MS"})
    seen: dict[str, Any] = {}

    def decided(n: int) -> Callable[[], bool]:
        return lambda: len(view.controls) >= n

    def first(run: Run) -> None:
        seen["true"] = run.sim.true_pose
        for topic, payload in (
                ("goal_pose", DAMAGED),
                ("goal_pose", goal(0.0, 2.5, frame="odom")),
                ("goal_pose", goal(math.nan, 2.5)),
                ("goal_pose", goal(1e9, 2.5)),
                ("goal_pose", goal(0.0, 2.5)),  # the one that is taken: one more waypoint
                ("initialpose", estimate(0.0, 0.0, 90.0, frame="odom")),
                ("initialpose", estimate(0.0, 0.0, 90.0, w=0.5)),
                ("initialpose", DAMAGED),
                ("initialpose", estimate(run.sim.true_pose.x, run.sim.true_pose.y, 90.0 - run.sim.true_pose.heading)),
                ("aroa/pause", DAMAGED),
                ("aroa/pause", flag(True))):
            send(lst, topic, payload)
        assert lst.wait(decided(11)), view.controls

    def paused(run: Run) -> None:
        seen["paused"] = run.snapshot.paused
        for _ in range(12):  # a burst: the rate holds it, resume goes through first
            send(lst, "aroa/pause", flag(False))
        assert lst.wait(decided(23)), view.controls

    hook = AtTick({3: first, 5: paused})
    run = Run(mission, build_rig(mission, fast=True, seed=0))
    result = run.execute([view, hook])
    assert hook.done == [3, 5]
    by_topic: dict[str, list[dict]] = {}
    for d in view.controls:
        by_topic.setdefault(d["topic"], []).append(d)
    goals = by_topic["goal_pose"]
    assert len(goals) == 5 and [(d["x"], d["y"]) for d in goals if d["op"] == "add"] == [(0.0, 2.5)]
    why = sorted(d["why"] for d in goals if d["op"] == "refused")
    assert any("not a geometry_msgs/msg/PoseStamped" in w for w in why)
    assert any("frame 'odom'" in w for w in why)
    assert any("not finite" in w for w in why) and any("10000 m" in w for w in why)  # the NaN, the 1e9
    # The pose estimate: refused in another frame, with a damaged quaternion or payload; the true
    # pose taken (REP 103's yaw 90 deg is the mission's heading 0), and the localisation started
    # again from it: the operator's word, then confirmed by matches.
    estimates = by_topic["initialpose"]
    assert [d["op"] for d in estimates] == ["refused", "refused", "refused", "relocalise"]
    assert "frame 'odom'" in estimates[0]["why"] and "unit quaternion" in estimates[1]["why"]
    assert estimates[3]["sigma"] == pytest.approx([0.05, 3.0])
    given = run.operator.estimate
    assert given is not None and given.seq == 1 and given.heading == pytest.approx(seen["true"].heading, abs=1e-6)
    assert (given.x, given.y) == pytest.approx((seen["true"].x, seen["true"].y), abs=1e-6)
    pauses = [d["op"] for d in by_topic["aroa/pause"]]
    assert pauses[:2] == ["refused", "pause"] and pauses[2] == "resume" and seen["paused"] is True
    assert "refused" in pauses[3:]  # more than the rate allows
    # Nothing of a refused message applied: one waypoint more, reached after the mission's own.
    assert result.arrived, result.reason
    assert [list(map(float, w)) for w in result.route] == [[0.0, 2.0], [0.0, 2.5]], result.route
    # Every refusal is said on rosout, where the sender looks.
    logs = [TS.deserialize_cdr(s[1], "rcl_interfaces/msg/Log").msg for s in lst.on("aroa/rosout")]
    assert sum("refused" in m for m in logs) == sum(d["op"] == "refused" for d in view.controls)


def test_stop_always_works(graph):
    """A damaged sample on aroa/stop stops the mission too: stopping is always safe."""
    endpoint, lst = graph
    mission, view = _mission_view(endpoint)

    def stop(run: Run) -> None:
        send(lst, "aroa/stop", DAMAGED)
        assert lst.wait(lambda: any(d["op"] == "stop" for d in view.controls)), view.controls

    run = Run(mission, build_rig(mission, fast=True, seed=0))
    result = run.execute([view, AtTick({10: stop})])
    assert not result.arrived and "stopped over ROS 2 (aroa/stop)" in result.reason
    assert run.snapshot.tick < 60


def test_no_control_without_the_option(graph):
    """Control is off by default: no subscriptions, nothing taken."""
    endpoint, lst = graph
    mission, view = _mission_view(endpoint, control_on=False)
    assert lst.wait(lambda: any("/MP/" in k for k in lst.tokens))
    run = Run(mission, build_rig(mission, fast=True, seed=0))

    def stop(run: Run) -> None:
        send(lst, "aroa/stop", b"")

    result = run.execute([view, AtTick({3: stop})])
    assert result.arrived and view.controls == []
    assert not any(k.split("/")[5] == "MS" for k in lst.tokens | lst.gone)


def test_late_joiner_gets_tf_static_and_map(graph):
    """A subscriber that joins mid-run, as a transient-local ROS 2 subscription on rmw_zenoh does
    (an advanced subscriber asking for the history of late-detected publishers), gets the mount
    and the map published before it joined."""
    endpoint, lst = graph
    mission, view = _mission_view(endpoint, control_on=False)
    late: dict[str, list] = {"tf_static": [], "map": []}
    joined: dict[str, Any] = {}

    def join(run: Run) -> None:
        assert lst.wait(lambda: lst.on("aroa/tf_static") and lst.on("aroa/map"))
        # The run waits here, but the bridge may still be publishing what it was handed before (on
        # a busy machine it lags): a map it puts after the joiner came would replace the one in its
        # cache (depth 1), and the joiner would never get one from before. Every item it is handed
        # has an odometry: none for a second, and it has published them all.
        assert lst.quiet("aroa/odom", 1.0)
        joiner = session("client", endpoint)
        joined["t"] = time.time_ns()
        joined["session"] = joiner
        joined["subs"] = []
        for name in late:
            t = topics.BY_NAME[name]
            key = names.data_key(0, f"/aroa/{name}", t.type, TS.hash_rihs01(t.type))
            joined["subs"].append(zenoh.ext.declare_advanced_subscriber(
                joiner, key, lambda s, name=name: late[name].append((bytes(s.payload), bytes(s.attachment))),
                history=zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=t.qos.depth)))
        # Until a sample put before the joiner came, for each: the history and the live stream are
        # not ordered, so the first to arrive may be a live one put just after it joined.
        assert lst.wait(lambda: all(any(names.read_attachment(att)[1] < joined["t"] for _, att in list(v))
                                    for v in late.values())), {k: len(v) for k, v in late.items()}

    run = Run(mission, build_rig(mission, fast=True, seed=0))
    try:
        run.execute([view, AtTick({150: join})])
        cached: dict[str, bytes] = {}
        for name, samples in late.items():
            # From the publisher's cache: put before the joiner was there (a live sample put just
            # after it joined may come first: the history and the live stream are not ordered).
            before = [payload for payload, att in samples if names.read_attachment(att)[1] < joined["t"]]
            assert before, name
            cached[name] = before[0]
            TS.deserialize_cdr(before[0], topics.BY_NAME[name].type)
        mount = TS.deserialize_cdr(cached["tf_static"], "tf2_msgs/msg/TFMessage").transforms
        assert {(m.header.frame_id, m.child_frame_id) for m in mount} >= {("base_link", "kinect2_link")}
        grid = TS.deserialize_cdr(cached["map"], "nav_msgs/msg/OccupancyGrid")
        assert grid.header.frame_id == "map" and grid.info.width > 0
    finally:
        for sub in joined.get("subs", []):
            sub.undeclare()
        if "session" in joined:
            joined["session"].close()


def test_rate_bucket_refills():
    b = TokenBucket(rate=2.0, capacity=5.0)
    assert [b.take() for _ in range(6)] == [True] * 5 + [False]
