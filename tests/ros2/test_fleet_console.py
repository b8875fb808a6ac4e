"""The console's Fleet panel: the aroa nodes the bridge sees on the router, from their liveliness
tokens, this run marked; a rover that leaves (its token undeclared) leaves the list."""

from __future__ import annotations

import asyncio
import concurrent.futures
import io
import json
import threading
import time
from pathlib import Path

import pytest
from ros2_kit import session

from aroa_bt.app.console.auth import new_token
from aroa_bt.app.console.view import ConsoleView
from aroa_bt.app.mission import load_mission
from aroa_bt.app.rig import build_rig
from aroa_bt.app.ros2 import names
from aroa_bt.app.ros2.config import Ros2Config
from aroa_bt.app.ros2.fleet import Fleet
from aroa_bt.app.ros2.view import Ros2View
from aroa_bt.app.runner import Run

websockets_client = pytest.importorskip("websockets.asyncio.client", reason="websockets is in the console extra")
EMPTY_WORLD = Path(__file__).resolve().parents[2] / "missions" / "worlds" / "empty.yaml"


def test_node_tokens_read_back():
    node = names.NodeName(3, "ab12", "/rover1/front", "aroa", 0, "/")
    assert names.node_of_token(node.token()) == node
    assert names.node_of_token(node.entity_token(1, names.PUBLISHER, "/rover1/front/odom", "nav_msgs/msg/Odometry",
                                                 "RIHS01_x", "q")) is None
    assert names.node_of_token("@ros2_lv/x/ab12/0/0/NN/%/%a/aroa") is None  # not a domain


def test_fleet_marks_this_run_and_forgets_who_left():
    fleet = Fleet("/rover2")
    fleet.zid = "bb"
    own, other = (names.NodeName(0, z, ns, "aroa").token() for z, ns in (("bb", "/rover2"), ("aa", "/rover1")))
    fleet.seen(own, True)
    fleet.seen(other, True)
    assert [(r.namespace, r.own) for r in fleet.rovers()] == [("/rover1", False), ("/rover2", True)]
    v = fleet.version
    fleet.seen(other, False)
    assert [r.namespace for r in fleet.rovers()] == ["/rover2"] and fleet.version == v + 1
    fleet.seen(other, False)  # gone already: no change to send
    assert fleet.version == v + 1


def fleet_states(url: str, until, timeout: float = 20.0) -> dict:
    """The console's fleet part over its WebSocket, as the page gets it, until ``until(fleet)``."""
    async def read() -> dict:
        ws_url = url.replace("http://", "ws://").replace("/?token=", "/ws?token=")
        origin = url.split("/?")[0]
        async with websockets_client.connect(ws_url, origin=origin, max_size=2**22) as ws:
            fleet = None
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                msg = json.loads(await asyncio.wait_for(ws.recv(), timeout))
                if msg["type"] == "state" and "fleet" in msg["set"]:
                    fleet = msg["set"]["fleet"]
                    if until(fleet):
                        return fleet
            raise AssertionError(f"not within {timeout} s: {fleet}")
    # On a thread of its own: a browser test run before on this worker may leave an event loop
    # running on the main thread, where asyncio.run refuses to start another.
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, read()).result()


def test_console_lists_the_rovers_on_the_router(router, tmp_path):
    other = session("client", router)
    mission_path = tmp_path / "mission.yaml"
    mission_path.write_text(f"name: Fleet\ntree: aroa\nwaypoints: [[0, 5]]\nworld: {EMPTY_WORLD}\n"
                            "params: {time_limit: 120}\n")
    mission = load_mission(mission_path)
    bridge = Ros2View(Ros2Config(endpoint=router, namespace="/rover2", depth_rate=0), mission.params, "not run: simulator")
    bridge.connect()
    rig = build_rig(mission, fast=False)
    rig.clock.pace = 1.0  # real time: the run lasts the test
    run = Run(mission, rig)
    console = ConsoleView("127.0.0.1", 0, new_token(), params=mission.params, stream=io.StringIO())
    console.show_fleet(bridge.fleet)
    mission_thread = threading.Thread(target=run.execute, args=([console, bridge],), daemon=True)
    mission_thread.start()
    try:
        # Another rover, already on the router (a token of its own session, as its bridge declares it).
        rover1 = other.liveliness().declare_token(names.NodeName(0, str(other.info.zid()), "/rover1", "aroa").token())
        # A node of another kind is not a rover.
        other.liveliness().declare_token(names.NodeName(0, str(other.info.zid()), "/rover1", "talker").token())
        both = fleet_states(console.url, lambda f: f and len(f["rovers"]) == 2)
        assert both["on"] and both["namespace"] == "/rover2" and not both["ended"]
        assert [(r["namespace"], r["own"]) for r in both["rovers"]] == [("/rover1", False), ("/rover2", True)]
        assert both["rovers"][1]["zid"] == bridge.zid
        rover1.undeclare()
        left = fleet_states(console.url, lambda f: f and len(f["rovers"]) == 1)
        assert [(r["namespace"], r["own"]) for r in left["rovers"]] == [("/rover2", True)]
    finally:
        run.operator.stop("test over")
        mission_thread.join(30)
        other.close()
    assert not mission_thread.is_alive()
    assert bridge.fleet.ended and bridge.error is None
