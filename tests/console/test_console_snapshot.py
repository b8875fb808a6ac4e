"""The console reads only the snapshots (and what is fixed at the start): never the run's record
or its detector from its own thread."""

from __future__ import annotations

import numpy as np

from aroa_bt.app.console.server import ConsoleServer
from aroa_bt.drivers.rover import Pose
from aroa_bt.perception.camera_model import KINECT2_IR
from aroa_bt.perception.depth_camera import DepthFrame
from aroa_bt.core.record import Event
from aroa_bt.core.route import Route
from aroa_bt.app.snapshot import Setup, TickSnapshot


def snap(tick: int, events: tuple[Event, ...], depth: DepthFrame | None = None) -> TickSnapshot:
    return TickSnapshot(t=tick / 30, tick=tick, pose=Pose(0.0, 0.01 * tick, 0.0), telemetry=None, link=None,
                        camera=None, scan=None, sent=None, request=None, route=Route(), goal=None,
                        unsafe_reason="", abort_reason="", paused=False, local_map=None, nodes=(),
                        depth=depth, events=events, new_events=1)


class NoRecord:
    """A run whose record and rig a view must not read."""

    setup = Setup()

    @property
    def record(self):
        raise AssertionError("the console read the run's record")

    @property
    def ctx(self):
        raise AssertionError("the console read the run's drivers")


def test_events_come_from_the_snapshots_even_those_it_skipped():
    server = ConsoleServer("127.0.0.1", 0, "t" * 32)
    server.run = NoRecord()
    a, b, c = (Event(0.1 * i, "static", f"event {i}") for i in range(3))
    server._follow(snap(1, (a,)))
    server._follow(snap(5, (a, b, c)))  # snapshots 2-4 never reached this thread
    assert [e[2] for e in server._events] == ["event 0", "event 1", "event 2"]


def test_the_hit_marks_come_from_the_envelope_fixed_at_the_start():
    server = ConsoleServer("127.0.0.1", 0, "t" * 32)
    server.run = NoRecord()
    depth = np.full((KINECT2_IR.height, KINECT2_IR.width), 2.0, np.float32)
    frame = DepthFrame(depth=depth, stamp=0.0, seq=3, camera=KINECT2_IR)
    plain = server._depth(snap(1, (), frame))
    seen = []
    server.run = type("Run", (NoRecord,), {"setup": Setup(hit_mask=lambda d: seen.append(d) or (d > 1.0))})()
    marked = server._depth(snap(1, (), frame))
    assert seen and seen[0] is depth
    assert marked["seq"] == plain["seq"] == 3 and marked["img"] != plain["img"]
