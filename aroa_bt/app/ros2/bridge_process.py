"""The ROS 2 bridge's process: frames from the tick on stdin, the rover's topics out on Zenoh.

``Ros2View`` starts it as ``python -m aroa_bt.app.ros2.bridge_process RING_FD ACK_FD``, as the
recorder starts its writer (``aroa_bt.app.recording.writer_process``: the same pipe, ring and
signals): the CDR encoding and the network get an interpreter of their own and the lowest CPU
priority, so nothing here can hold or slow the tick.

Frames: ``("start", {...})`` (the configuration, the mount, the ranges: it joins the graph),
``("run", {t, epoch_offset})`` (the run's clock: the mount goes on ``tf_static``), ``("tick", item)``
(``aroa_bt.app.recording.items`` and ``view.extras``), ``("event", {t, kind, text})``,
``("stop", {dropped})``. Its stdout carries JSON lines: ``{"ready": zid}`` once on the graph (or
``{"error": ...}``), ``{"control": decision}`` for every control sample (``control.Decision``),
``{"node": {"token": key, "live": bool}}`` for every aroa node's token that comes or goes on the
router (``fleet``), and at the end the samples published per topic.
"""

from __future__ import annotations

import json
import mmap
import os
import signal
import sys
import threading
import time
from typing import Any

from aroa_bt.app.recording.pipe import read_frames
from aroa_bt.app.recording.writer_process import ENDING
from aroa_bt.app.ros2 import topics
from aroa_bt.app.ros2.config import NODE_NAME, Ros2Config
from aroa_bt.app.ros2.control import ControlChecks
from aroa_bt.app.ros2.fleet import watch_fleet
from aroa_bt.app.ros2.node import Node, NoRouter, open_session
from aroa_bt.app.ros2.stream import TopicStream, logger_of, typestore_of

_out = threading.Lock()


def say(message: dict[str, Any]) -> None:
    with _out:
        sys.stdout.write(json.dumps(message) + "\n")
        sys.stdout.flush()


class Bridge:
    """The node, its publishers and what it keeps between ticks."""

    def __init__(self, start: dict[str, Any]) -> None:
        self.config = Ros2Config(**start["config"])
        self.ts = typestore_of(self.config.distro)
        self.session = open_session(self.config)
        self.node = Node(self.session, self.config, NODE_NAME, self.ts)
        self.logger = logger_of(self.config.namespace)
        self.stream = TopicStream(self.ts, self.logger, start["mount"], start["ranges"], start["checks"])
        self.m = self.stream.m
        self.pubs = {t.name: self.node.publisher(t) for t in topics.PUBLISHED}
        if self.config.control:
            self._control = ControlChecks(self.ts)
            for t in topics.CONTROL:
                self.node.subscription(t, self._on_control)

    def _put(self, topic: str, msg: Any) -> None:
        self.pubs[topic].put(self.m.cdr(msg))

    def _publish(self, out: list[tuple[str, float, bytes]]) -> None:
        for topic, _t, data in out:
            self.pubs[topic].put(data)

    # --------------------------------------------------------------------------- from the tick
    def run(self, info: dict[str, Any]) -> None:
        """The run starts: its clock's UNIX time, and the mount on ``tf_static``."""
        self._publish(self.stream.run(info["t"], info["epoch_offset"]))

    def tick(self, item: dict[str, Any]) -> None:
        self._publish(self.stream.tick(item))

    def event(self, ev: dict[str, Any]) -> None:
        self._publish(self.stream.event(ev))

    # --------------------------------------------------------------------------- from the graph
    def _on_control(self, topic: topics.Topic, sample: Any) -> None:
        decision = self._control.decide(topic.name, topic.type, bytes(sample.payload))
        say({"control": decision.as_dict()})
        if decision.op == "refused":  # said where the sender looks
            self._put("rosout", self.m.t["rcl_interfaces/msg/Log"](
                stamp=self.m.time(time.time() - self.m.offset), level=30, name=self.logger, msg=f"{topic.name} refused: {decision.why}",
                file="", function="control", line=0))

    def published(self) -> dict[str, int]:
        return {name: pub.sent for name, pub in self.pubs.items()}

    def close(self) -> None:
        self.node.close()
        self.session.close()


def main() -> int:
    for sig in ENDING:
        signal.signal(sig, signal.SIG_IGN)  # the view ends the bridge, after the run's last message
    signal.pthread_sigmask(signal.SIG_UNBLOCK, ENDING)
    os.nice(19)
    ring_fd, ack_fd = (int(a) for a in sys.argv[1:3])
    frames = read_frames(sys.stdin.buffer, mmap.mmap(ring_fd, os.fstat(ring_fd).st_size), ack_fd)
    first = next(frames, None)
    if first is None or first[0] != "start":
        say({"error": "no start frame"})
        return 1
    try:
        bridge = Bridge(first[1])
    except NoRouter as e:
        say({"error": str(e)})
        return 1
    except Exception as e:
        say({"error": f"{type(e).__name__}: {e}"})
        return 1
    say({"ready": str(bridge.session.info.zid())})
    # After ready: what comes before it the view reads as the bridge joining.
    fleet = watch_fleet(bridge.session, bridge.config.domain, lambda token, live: say({"node": {"token": token, "live": live}}))
    error, dropped = None, None
    try:
        for kind, body in frames:
            if kind == "stop":
                dropped = body["dropped"]
                break
            if kind == "tick":
                bridge.tick(body)
            elif kind == "run":
                bridge.run(body)
            elif kind == "event":
                bridge.event(body)
        else:
            error = "the run ended without stopping the bridge"
    except Exception as e:  # a damaged frame or a closed session: say it, close what is open
        error = f"{type(e).__name__}: {e}"
    published = bridge.published()
    fleet.undeclare()
    bridge.close()
    say({"published": published, "dropped": dropped, "error": error})
    return 0


if __name__ == "__main__":
    sys.exit(main())
