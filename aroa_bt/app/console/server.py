"""The console's server: the page over HTTP and the live state over a WebSocket, on its own thread.

The tick thread only hands over a reference to its newest snapshot (``publish``); everything else
(JSON, images, sockets) runs here on an asyncio loop. Each browser has its own sender that always
sends the newest state, so a slow browser drops frames instead of holding anything up, and a
byte budget per browser keeps the images within what the rover's Wi-Fi carries.
"""

from __future__ import annotations

import asyncio
import email.utils
import html
import http
import json
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from aroa_bt.app.rate import TokenBucket
from aroa_bt.app.console import auth, wire
from aroa_bt.app.operator import RouteEdit, check_waypoint
from aroa_bt.app.snapshot import TickSnapshot
from aroa_bt.core.errors import InputError
from aroa_bt.core.waypoints import waypoint_from
from aroa_bt.core.params import Params

#: A message from a browser longer than this closes its connection (1009): commands are tiny.
MAX_MESSAGE_BYTES = 4096
#: Commands a browser may send: a burst of this many, refilled at this rate per second.
COMMAND_BURST, COMMAND_RATE = 20, 10.0
#: Browsers over the rate limit this many times in a row are disconnected (1008).
MAX_REFUSED_IN_A_ROW = 50
MAX_BROWSERS = 8
#: Events sent to a browser that joins late: the newest ones.
EVENTS_ON_JOIN = 200
#: A burst of events goes out over several messages, this many at a time.
EVENTS_PER_MESSAGE = 50
#: The path driven keeps a point every this many metres.
PATH_STEP_M = 0.01
STATIC = {"/console.js": ("console.js", "text/javascript; charset=utf-8"),
          "/console.css": ("console.css", "text/css; charset=utf-8")}
_SECURITY_HEADERS = [
    ("Cache-Control", "no-store"),
    ("Referrer-Policy", "no-referrer"),  # the token is in the URL: never pass it on
    ("X-Content-Type-Options", "nosniff"),
    ("X-Frame-Options", "DENY"),
    ("Content-Security-Policy", "default-src 'self'; img-src 'self' data:; connect-src 'self'; "
                                "frame-ancestors 'none'; form-action 'self'"),
]
_ASK_PAGE = """<!doctype html><html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1"><title>AROA console: token</title></head>
<body><main><h1>AROA console</h1><p role="alert">{message}</p>
<form method="get" action="/"><label for="token">Token</label>
<input id="token" name="token" type="password" autocomplete="off" required>
<button type="submit">Open the console</button></form>
<p>The token is in the line <code>console: http://&hellip;/?token=&hellip;</code> that <code>aroa run</code> printed.</p>
</main></body></html>"""


def _response(status: int, body: bytes, content_type: str) -> Response:
    st = http.HTTPStatus(status)
    headers = Headers([("Date", email.utils.formatdate(usegmt=True)), ("Connection", "close"),
                       ("Content-Length", str(len(body))), ("Content-Type", content_type), *_SECURITY_HEADERS])
    return Response(st.value, st.phrase, headers, body)


def _ask_for_token(status: int, message: str) -> Response:
    return _response(status, _ASK_PAGE.format(message=html.escape(message)).encode(), "text/html; charset=utf-8")


def _static(name: str) -> bytes:
    return resources.files("aroa_bt.app.console").joinpath("static", name).read_bytes()


@dataclass
class Frame:
    """What every browser may be sent now: the newest state parts (as JSON text) and images."""

    parts: dict[str, str] = field(default_factory=dict)
    depth: dict[str, Any] | None = None
    map: dict[str, Any] | None = None


@dataclass
class Stats:
    """What one browser was sent (for the bench and the tests)."""

    states: int = 0
    depths: int = 0
    maps: int = 0
    bytes: int = 0
    since: float = field(default_factory=time.monotonic)
    until: float | None = None

    def rates(self) -> dict[str, float]:
        """Per second over the connection: states, depth images, maps, bytes."""
        span = max(1e-9, (self.until or time.monotonic()) - self.since)
        return {"states": self.states / span, "depths": self.depths / span, "maps": self.maps / span,
                "bytes": self.bytes / span}


class Browser:
    def __init__(self, ws: ServerConnection, max_bytes_per_s: float) -> None:
        self.ws = ws
        self.wake = asyncio.Event()
        self.sent_parts: dict[str, str] = {}
        self.path_sent = 0
        self.events_sent = 0
        self.depth_seq = -1
        self.map_stamp: float | None = None
        self.commands = TokenBucket(COMMAND_RATE, COMMAND_BURST)
        self.budget = TokenBucket(max_bytes_per_s, max_bytes_per_s)
        self.refused_in_a_row = 0
        self.stats = Stats()


class ConsoleServer:
    """Serves one run's console on ``host:port`` (0: a free port) with ``token``."""

    def __init__(self, host: str, port: int, token: str, read_only: bool = False, params: Params = Params()) -> None:
        self.host, self.port, self.token, self.read_only = host, port, token, read_only
        self.update_period = 1.0 / params.console_update_rate
        self.depth_period = 1.0 / params.console_depth_rate
        self.map_period = 1.0 / params.console_map_rate
        self.max_bytes_per_s = params.console_max_rate * 1000.0
        self.params = params
        self.run: Any = None
        #: The rovers the ROS 2 bridge sees (``aroa_bt.app.ros2.fleet.Fleet``); None: ROS 2 is off.
        self.fleet: Any = None
        self._fleet_seen: int | None = None
        self._fleet_text = wire.dumps(None)
        self._latest: TickSnapshot | None = None
        self._handlers: dict[str, str] | None = None
        self._result: dict[str, Any] | None = None
        self._browsers: set[Browser] = set()
        self._frame = Frame()
        self._path: list[list[float]] = []
        self._events: list[list[Any]] = []
        self._speed: tuple[float, float] | None = None
        self._prev_pose: tuple[float, float, float, float] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stopping: asyncio.Event | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._thread_main, name="aroa-console", daemon=True)
        self.stats: list[Stats] = []  # one per browser that has connected, in order
        self.errors: deque[str] = deque(maxlen=20)  # frames the console could not build (it goes on)
        self._next_depth = self._next_map = 0.0
        self.cpu_s = 0.0  # CPU time the console's thread used, s (when it has stopped)
        self._last_snap: TickSnapshot | None = None

    # ------------------------------------------------------------------ the tick thread's side
    def start(self) -> str:
        """Listen; returns the console's URL. InputError when the address cannot be used."""
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None:
            raise InputError(None, "--console", f"cannot listen on {self.host}:{self.port}: {self._error}")
        return self.url

    @property
    def browsers(self) -> int:
        """Browsers attached now."""
        return len(self._browsers)

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/?token={self.token}"

    def publish(self, snap: TickSnapshot | None) -> None:
        """The newest snapshot (a reference: this never waits)."""
        self._latest = snap

    def finish(self, result: dict[str, Any] | None, linger_s: float = 0.5) -> None:
        """Tell the browsers how the mission ended, then close (waits at most ``linger_s`` + 2 s)."""
        self._result = result or {}
        loop = self._loop
        if loop is None or not self._thread.is_alive():
            return
        time.sleep(min(linger_s, 2 * self.update_period))  # the last state and the end reach the page
        deadline = time.monotonic() + linger_s
        while time.monotonic() < deadline and any(b.sent_parts.get("end") is None for b in list(self._browsers)):
            time.sleep(0.02)
        loop.call_soon_threadsafe(self._stopping.set)
        self._thread.join(2.0)

    # ------------------------------------------------------------------ the console thread
    def _thread_main(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as e:  # reported by start() when it happens while binding
            self._error = self._error or e
            self._ready.set()

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stopping = asyncio.Event()
        try:
            server = await serve(self._handle, self.host, self.port, process_request=self._process_request,
                                 max_size=MAX_MESSAGE_BYTES, max_queue=4, ping_interval=5, ping_timeout=10,
                                 close_timeout=1, server_header=None, compression=None)
        except OSError as e:
            self._error = e
            self._ready.set()
            return
        self.port = server.sockets[0].getsockname()[1]
        self._ready.set()
        pump = asyncio.create_task(self._pump())
        await self._stopping.wait()
        pump.cancel()
        server.close()
        try:
            await asyncio.wait_for(server.wait_closed(), 2.0)
        except asyncio.TimeoutError:
            pass
        self.cpu_s = time.thread_time()

    def _process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        given = auth.request_token(request.path)
        if given is None:
            return _ask_for_token(401, "This console needs its token.")
        if not auth.token_matches(given, self.token):
            return _ask_for_token(403, "That token is not this run's.")
        path = urlsplit(request.path).path
        if path == "/ws":
            if not auth.origin_allowed(request.headers.get("Origin"), request.headers.get("Host")):
                return _response(403, b"forbidden: the page must come from this console\n", "text/plain; charset=utf-8")
            if len(self._browsers) >= MAX_BROWSERS:
                return _response(503, b"too many browsers attached\n", "text/plain; charset=utf-8")
            return None  # the WebSocket handshake goes on
        if path in ("/", "/index.html"):
            page = _static("index.html").decode().replace("{{TOKEN}}", html.escape(self.token))
            return _response(200, page.encode(), "text/html; charset=utf-8")
        if path in STATIC:
            name, kind = STATIC[path]
            return _response(200, _static(name), kind)
        return _response(404, b"not found\n", "text/plain; charset=utf-8")

    async def _handle(self, ws: ServerConnection) -> None:
        while self._latest is None and not self._stopping.is_set():
            await asyncio.sleep(0.05)
        browser = Browser(ws, self.max_bytes_per_s)
        self._browsers.add(browser)
        self.stats.append(browser.stats)
        browser.events_sent = max(0, len(self._events) - EVENTS_ON_JOIN)
        sender = asyncio.create_task(self._sender(browser))
        try:
            await self._send(browser, self._hello())
            async for message in ws:
                reply = self._command(browser, message)
                if reply is not None:
                    await self._send(browser, reply)
                if browser.refused_in_a_row > MAX_REFUSED_IN_A_ROW:
                    await ws.close(1008, "too many messages")
                    break
        except ConnectionClosed:
            pass  # a browser that goes away changes nothing
        finally:
            self._browsers.discard(browser)
            browser.stats.until = time.monotonic()
            sender.cancel()

    def _hello(self) -> dict[str, Any]:
        snap = self._latest
        run = self.run
        return {"type": "hello", "read_only": self.read_only,
                "mission": getattr(getattr(run, "mission", None), "name", ""),
                "footprint": [self.params.robot_length, self.params.robot_width],
                "zones": [{"type": z.type, "polygon": [list(q) for q in z.polygon], "speed": z.speed}
                          for z in getattr(getattr(run, "mission", None), "zones", ())],
                "tree": wire.tree_shape(snap) if snap is not None else [],
                "rates": {"update": 1.0 / self.update_period, "depth": 1.0 / self.depth_period}}

    async def _send(self, browser: Browser, message: dict[str, Any]) -> None:
        text = wire.dumps(message)
        browser.budget.spend(len(text))
        browser.stats.bytes += len(text)
        await browser.ws.send(text)

    # ------------------------------------------------------------------ commands from a browser
    def _command(self, browser: Browser, message: str | bytes) -> dict[str, Any] | None:
        try:
            msg = json.loads(message)  # at most MAX_MESSAGE_BYTES: cheap even in a flood
        except (ValueError, TypeError):
            msg = None
        # Stop is never held back by the rate limit: stopping is always safe.
        is_stop = isinstance(msg, dict) and msg.get("op") == "stop"
        if not browser.commands.take() and not is_stop:
            browser.refused_in_a_row += 1
            return None if browser.refused_in_a_row > 1 else _error(None, "too many messages: slow down")
        browser.refused_in_a_row = 0
        if msg is None:
            return _error(None, "not JSON: ignored")
        if not isinstance(msg, dict):
            return _error(None, "expected a JSON object with an \"op\": ignored")
        mid = msg.get("id")
        if not (mid is None or (isinstance(mid, int) and not isinstance(mid, bool)) or (isinstance(mid, str) and len(mid) <= 40)):
            mid = None
        if self.read_only:
            return _error(mid, "this console is watch-only")
        run = self.run
        op = msg.get("op")
        try:
            if op == "stop":
                run.operator.stop("stopped by the operator")
                return _ok(mid, "stop sent")
            if op == "home":
                run.operator.go_home()
                return _ok(mid, "going home")
            if op in ("pause", "resume"):
                run.operator.pause(op == "pause")
                return _ok(mid, "paused" if op == "pause" else "resumed")
            if op in ("add", "move", "delete"):
                return self._edit(mid, op, msg)
        except ValueError as e:  # InputError is not one: caught below by its own type
            return _error(mid, str(e))
        except InputError as e:
            return _error(mid, e.detail)
        return _error(mid, f"unknown op {op!r}; expected stop, home, pause, resume, add, move or delete")

    def _edit(self, mid: Any, op: str, msg: dict[str, Any]) -> dict[str, Any]:
        x = y = 0.0
        if op in ("add", "move"):
            x, y = check_waypoint(msg.get("x"), msg.get("y"))
        index = -1
        if op in ("move", "delete"):
            index = msg.get("index")
            ahead = _own_ahead(self._latest)
            if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < ahead:
                return _error(mid, f"waypoint: expected an index from 0 to {ahead - 1} of the waypoints ahead, got {index!r}"
                              if ahead else "waypoint: there is no waypoint ahead to change")
        asks = None
        if op in ("add", "move") and any(k in msg for k in ("heading", "wait", "action")):
            raw = {"x": x, "y": y, **{k: msg[k] for k in ("heading", "wait", "action") if msg.get(k) is not None}}
            asks = waypoint_from(raw, None, "waypoint", -1)
            missing = [a for a in asks.asks if a not in self._tree_does()]
            if missing:
                return _error(mid, f"waypoint.action: the tree has no node that does {missing[0]!r} at a waypoint")
        self.run.operator.edit(RouteEdit(op=op, x=x, y=y, index=index, asks=asks))
        later = " (applies after the avoidance under way)" if self._latest is not None and wire.avoiding(self._latest) else ""
        what = {"add": f"waypoint ({x:g}, {y:g}) added", "move": f"waypoint {index} moved to ({x:g}, {y:g})",
                "delete": f"waypoint {index} deleted"}[op]
        return _ok(mid, what + later)

    def _tree_does(self) -> dict[str, str]:
        """What the run's tree does at a waypoint (``aroa_bt.app.tree.handlers``), read once."""
        if self._handlers is None:
            from aroa_bt.app.tree import handlers

            self._handlers = handlers(self.run.mission.tree)
        return self._handlers

    # ------------------------------------------------------------------ the live state
    async def _pump(self) -> None:
        next_cycle = time.monotonic()
        while True:
            started = time.monotonic()
            try:
                self._cycle(started)
            except Exception as e:  # a frame the console cannot show must not silence it
                self.errors.append(f"{type(e).__name__}: {e}")
            next_cycle = max(next_cycle + self.update_period, time.monotonic() - self.update_period)
            await asyncio.sleep(max(0.0, next_cycle - time.monotonic()))

    def _cycle(self, started: float) -> None:
        """One update: the newest snapshot's parts and, when due, its images; wakes the senders."""
        snap = self._latest
        if snap is not None and snap is not self._last_snap:
            self._last_snap = snap
            self._follow(snap)
            self._frame = Frame(parts={k: wire.dumps(v) for k, v in wire.state_parts(snap, self._speed).items()},
                                depth=self._frame.depth, map=self._frame.map)
        fleet = self.fleet
        if fleet is not None and fleet.version != self._fleet_seen:  # a copy under the fleet's lock, only when changed
            self._fleet_seen = fleet.version
            self._fleet_text = wire.dumps(wire.fleet_part(fleet))
        self._frame.parts["fleet"] = self._fleet_text
        frame = self._frame
        # Images only while someone watches, each at most at its rate and only when new.
        if snap is not None and self._browsers:
            if started >= self._next_depth and snap.depth is not None \
                    and (frame.depth is None or frame.depth["seq"] != snap.depth.seq):
                self._next_depth = _next_due(self._next_depth, self.depth_period, started)
                frame.depth = self._depth(snap)
            if started >= self._next_map and snap.local_map is not None \
                    and (frame.map is None or frame.map["stamp"] != snap.local_map.stamp):
                self._next_map = _next_due(self._next_map, self.map_period, started)
                frame.map = _map_message(wire.shown_map(snap.local_map, snap.lasting_map))
        if self._result is not None:
            self._frame.parts["end"] = wire.dumps(self._result)
        for browser in list(self._browsers):
            browser.wake.set()

    def _follow(self, snap: TickSnapshot) -> None:
        """The path driven, the speeds and the new events, kept on this thread (the snapshot holds
        every event so far: those of the snapshots this thread skipped too)."""
        pose = snap.pose
        if pose is not None:
            if not self._path or math.hypot(pose.x - self._path[-1][0], pose.y - self._path[-1][1]) >= PATH_STEP_M:
                self._path.append([round(pose.x, 3), round(pose.y, 3)])
            prev = self._prev_pose
            if prev is not None and snap.t - prev[0] >= 0.2:
                dt = snap.t - prev[0]
                turn = (pose.heading - prev[3] + 180.0) % 360.0 - 180.0
                self._speed = (math.hypot(pose.x - prev[1], pose.y - prev[2]) / dt, turn / dt)
                self._prev_pose = (snap.t, pose.x, pose.y, pose.heading)
            elif prev is None:
                self._prev_pose = (snap.t, pose.x, pose.y, pose.heading)
        for ev in snap.events[len(self._events):]:
            self._events.append([round(ev.t, 2), ev.kind, ev.text])

    def _depth(self, snap: TickSnapshot) -> dict[str, Any] | None:
        depth = snap.depth
        hit_mask = getattr(getattr(self.run, "setup", None), "hit_mask", None)
        try:
            hits = hit_mask(depth.depth) if hit_mask is not None else None
        except (ValueError, TypeError):  # a frame of another shape than the detector's: no marks
            hits = None
        url, w, h = wire.depth_image(depth.depth, hits, self.params.max_range)
        return {"type": "depth", "seq": depth.seq, "img": url, "w": w, "h": h, "t": round(depth.stamp, 2)}

    async def _sender(self, browser: Browser) -> None:
        try:
            while True:
                await browser.wake.wait()
                browser.wake.clear()
                frame = self._frame
                await self._send_state(browser, frame)
                if frame.depth is not None and frame.depth["seq"] != browser.depth_seq and browser.budget.level > 0:
                    browser.depth_seq = frame.depth["seq"]
                    browser.stats.depths += 1
                    await self._send(browser, frame.depth)
                if frame.map is not None and frame.map["stamp"] != browser.map_stamp and browser.budget.level > 0:
                    browser.map_stamp = frame.map["stamp"]
                    browser.stats.maps += 1
                    await self._send(browser, frame.map)
        except ConnectionClosed:
            pass

    async def _send_state(self, browser: Browser, frame: Frame) -> None:
        changed = {k: v for k, v in frame.parts.items() if browser.sent_parts.get(k) != v}
        path = self._path[browser.path_sent:]
        events = self._events[browser.events_sent:browser.events_sent + EVENTS_PER_MESSAGE]
        if not changed and not path and not events:
            return
        browser.sent_parts.update(changed)
        browser.path_sent += len(path)
        browser.events_sent += len(events)
        body = ",".join(f"\"{k}\":{v}" for k, v in changed.items())
        text = (f"{{\"type\":\"state\",\"set\":{{{body}}},\"path\":{wire.dumps(path)},"
                f"\"events\":{wire.dumps(events)}}}")
        browser.budget.spend(len(text))
        browser.stats.bytes += len(text)
        browser.stats.states += 1
        await browser.ws.send(text)


def _next_due(due: float, period: float, now: float) -> float:
    """On a fixed schedule while on time (the rate holds although the cycles are coarser than the
    period); from now when late by a period or more (no burst to catch up)."""
    return due + period if now - due < period else now + period


def _own_ahead(snap: TickSnapshot | None) -> int:
    return 0 if snap is None else sum(1 for w in snap.route.points if not w.inserted)


def _map_message(m: Any) -> dict[str, Any]:
    h, w = m.grid.shape
    return {"type": "map", "img": wire.map_image(m.grid), "origin": [round(float(m.origin[0]), 3), round(float(m.origin[1]), 3)],
            "resolution": float(m.resolution), "shape": [h, w], "stamp": float(m.stamp)}


def _ok(mid: Any, text: str) -> dict[str, Any]:
    return {"type": "reply", "id": mid, "ok": True, "text": text}


def _error(mid: Any, text: str) -> dict[str, Any]:
    return {"type": "reply", "id": mid, "ok": False, "text": text}
