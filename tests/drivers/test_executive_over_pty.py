"""The AROA tree driving the real Arduino driver over a pty, tick by tick on the wall clock: when the
rover's telemetry goes stale the executive stops the rover."""

from __future__ import annotations

import math
import time

import py_trees

from aroa_bt.core.clock import WallClock
from aroa_bt.core.params import Params
from aroa_bt.drivers.arduino import ArduinoRover
from aroa_bt.drivers.rover import Command
from aroa_bt.testing import ScriptedObstacles, blackboard_get, make_context, seed_route
from aroa_bt.app.tree import load_tree

from rover_peer import RoverPeer


def test_stale_telemetry_over_the_link_stops_the_rover(tmp_path):
    peer = RoverPeer(tmp_path)
    # Nothing ahead. The peer's usual front right reading, 0.15 m, is an obstacle 0.30 m ahead in
    # the map once two reports have come in: a rover that got them while still held (the link
    # not yet healthy) rightly never drove towards it, and backed away.
    peer.ir_mm = (0, 0, 80, 81)
    clock = WallClock()
    driver = ArduinoRover(peer.path, 57600, clock, reconnect_period=0.1)
    try:
        obstacles = ScriptedObstacles(clock)
        # The scripted rover never moves: a pose-freeze timeout longer than the test, so only the
        # silence can stop it, however slowly a loaded machine ticks.
        root = load_tree("aroa", make_context(clock, driver, obstacles, Params(pose_freeze_timeout=30.0)))
        # The scripted rover reports heading 0.5 rad: put the waypoint straight ahead of it.
        seed_route([(2 * math.sin(0.5), 2 * math.cos(0.5))])

        def tick(n: int) -> None:
            for _ in range(n):
                time.sleep(1 / 30)
                obstacles.clear()
                root.tick_once()

        # Held stopped until the handshake and the first telemetry, then driving.
        for _ in range(150):
            tick(1)
            if peer.commands and peer.commands[-1].command == Command.FORWARD:
                break
        assert peer.commands[-1].command == Command.FORWARD
        assert root.status == py_trees.common.Status.RUNNING
        peer.send_telemetry = False
        deadline = time.monotonic() + 10.0
        while peer.commands[-1].command != Command.STOP and time.monotonic() < deadline:
            tick(1)
        assert peer.commands[-1].command == Command.STOP
        reason = blackboard_get("/unsafe_reason")
        assert "no telemetry" in reason, reason
        assert not driver.health().ok and "no telemetry" in driver.health().reason
    finally:
        driver.close()
        peer.close()
