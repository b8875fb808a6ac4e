"""Only the token's holder, from a page the console served, gets in; bad messages change nothing."""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import time
import urllib.error
import urllib.request
from urllib.parse import urlsplit

import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from aroa_bt.app.console.server import COMMAND_BURST, MAX_MESSAGE_BYTES
from console_kit import mission_file

pytestmark = pytest.mark.slow


@pytest.fixture
def paused_run(console_runs, tmp_path):
    return console_runs(mission_file(tmp_path, [[0, 1.0]]), paused=True)


def run_async(coro):
    """``coro`` on an event loop of its own thread (Playwright's sync API keeps one running here)."""
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coro).result()


def http_get(url: str) -> tuple[int, str]:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, e.read().decode()


def ws_url(url: str, token: str | None) -> str:
    u = urlsplit(url)
    return f"ws://{u.netloc}/ws" + (f"?token={token}" if token is not None else "")


def origin(url: str) -> str:
    return f"http://{urlsplit(url).netloc}"


def refused_status(url: str, **kwargs) -> int:
    async def attempt() -> int:
        try:
            async with connect(url, open_timeout=5, **kwargs):
                return 101
        except InvalidStatus as e:
            return e.response.status_code
    return run_async(attempt())


@pytest.mark.parametrize("path", ["/", "/console.js", "/console.css", "/index.html", "/ws", "/nothing"])
def test_http_without_the_token_gets_401_and_a_page_asking_for_it(paused_run, path):
    base = origin(paused_run.url)
    status, body = http_get(base + path)
    assert status == 401
    assert 'name="token"' in body and "Stop" not in body and "console.js" not in body
    status, body = http_get(base + path + "?token=" + "x" * 32)
    assert status == 403
    assert 'name="token"' in body and "console.js" not in body


def test_the_right_token_serves_the_page(paused_run):
    status, body = http_get(paused_run.url)
    assert status == 200 and "console.js?token=" in body
    token = paused_run.view.server.token
    assert http_get(origin(paused_run.url) + f"/console.js?token={token}")[0] == 200


def test_token_is_new_each_run_and_long(console_runs, tmp_path):
    a = console_runs(mission_file(tmp_path, [[0, 1.0]]), paused=True).view.server.token
    b = console_runs(mission_file(tmp_path, [[0, 1.0]]), paused=True).view.server.token
    assert a != b and len(a) >= 22 and len(b) >= 22


def test_websocket_refused_without_token_with_a_wrong_one_and_from_a_foreign_origin(paused_run):
    url, token, own = paused_run.url, paused_run.view.server.token, origin(paused_run.url)
    assert refused_status(ws_url(url, None), origin=own) == 401
    assert refused_status(ws_url(url, "A" * len(token)), origin=own) == 403
    assert refused_status(ws_url(url, token), origin="http://evil.example") == 403
    assert refused_status(ws_url(url, token), origin=own.replace("127.0.0.1", "localhost")) == 403
    assert refused_status(ws_url(url, token)) == 403  # no Origin at all: not a page this console served
    assert refused_status(ws_url(url, token), origin=own) == 101
    assert paused_run.view.server.stats[0].bytes < 8192  # only the one accepted got anything (one state)


async def _session(url: str, own: str, messages: list[str | bytes]) -> tuple[list[dict], bool]:
    """Sends ``messages``; returns the replies and whether the server closed the connection."""
    replies: list[dict] = []
    closed = False
    async with connect(url, origin=own, max_size=2**22) as ws:
        for m in messages:
            try:
                await ws.send(m)
            except ConnectionClosed:
                closed = True
                break
        try:
            async with asyncio.timeout(1.5):
                while True:
                    msg = json.loads(await ws.recv())
                    if msg["type"] == "reply":
                        replies.append(msg)
        except TimeoutError:
            pass
        except ConnectionClosed:
            closed = True
    return replies, closed


def run_session(handle, messages, token: str | None = None):
    url = ws_url(handle.url, token or handle.view.server.token)
    return run_async(_session(url, origin(handle.url), messages))


def route_of(handle) -> list[tuple[float, float]]:
    return [(w.x, w.y) for w in handle.run.route.points]


def test_bad_messages_are_answered_and_never_applied(paused_run):
    bad = ["not json", "[1, 2]", "{\"op\": \"launch\"}", json.dumps({"op": "add", "x": "1", "y": 2}),
           json.dumps({"op": "add", "x": float("nan"), "y": 2}).replace("NaN", "NaN"),
           json.dumps({"op": "add", "x": 1e9, "y": 2}), json.dumps({"op": "add", "x": True, "y": 1}),
           json.dumps({"op": "delete", "index": 5}), json.dumps({"op": "delete", "index": "0"}),
           json.dumps({"op": "move", "index": 0, "x": 1}), b"\xff\xfe binary"]
    replies, closed = run_session(paused_run, bad)
    assert not closed
    assert len(replies) == len(bad) and not any(r["ok"] for r in replies)
    assert all(r["text"] for r in replies)
    assert route_of(paused_run) == [(0.0, 1.0)]
    assert paused_run.run.operator.stop_reason is None and paused_run.run.operator.take_edits() == []
    assert not any(e.kind == "route_edit" for e in paused_run.run.record.events)


def test_an_oversized_message_closes_the_connection_and_changes_nothing(paused_run):
    big = json.dumps({"op": "stop", "pad": "x" * MAX_MESSAGE_BYTES})
    replies, closed = run_session(paused_run, [big])
    assert closed and replies == []
    assert paused_run.run.operator.stop_reason is None
    assert paused_run.thread.is_alive()


def test_messages_beyond_the_rate_are_refused(paused_run):
    adds = [json.dumps({"op": "add", "x": 0.1 * (i % 10), "y": 1.0, "id": i}) for i in range(COMMAND_BURST + 15)]
    replies, _ = run_session(paused_run, adds)
    accepted = [r for r in replies if r["ok"]]
    assert COMMAND_BURST <= len(accepted) < len(adds)
    assert any("too many" in r["text"] for r in replies if not r["ok"])


def test_stop_gets_through_a_flood(paused_run):
    flood = [json.dumps({"op": "pause", "id": i}) for i in range(COMMAND_BURST + 30)]
    replies, _ = run_session(paused_run, flood + [json.dumps({"op": "stop", "id": "s"})])
    assert {"type": "reply", "id": "s", "ok": True, "text": "stop sent"} in replies
    result = paused_run.wait(10)
    assert "stopped by the operator" in result.reason and result.last_command == "STOP"


def test_read_only_console_refuses_every_command(console_runs, tmp_path):
    handle = console_runs(mission_file(tmp_path, [[0, 1.0]]), paused=True, read_only=True)
    msgs = [json.dumps(m) for m in ({"op": "stop"}, {"op": "resume"}, {"op": "add", "x": 0.5, "y": 0.5},
                                    {"op": "home"})]
    replies, _ = run_session(handle, msgs)
    assert len(replies) == 4 and all(not r["ok"] and "watch-only" in r["text"] for r in replies)
    assert handle.run.operator.stop_reason is None and handle.run.operator.paused
    assert not handle.run.operator.home_asked
    assert route_of(handle) == [(0.0, 1.0)]


def test_go_home_over_the_socket_asks_the_operator_inbox(paused_run):
    replies, _ = run_session(paused_run, [json.dumps({"op": "home", "id": 3})])
    assert replies == [{"type": "reply", "id": 3, "ok": True, "text": "going home"}]
    assert paused_run.run.operator.home_asked and paused_run.run.operator.stop_reason is None


def test_the_hello_carries_the_mission_zones(console_runs, tmp_path):
    path = mission_file(tmp_path, [[0, 1.0]])
    path.write_text(path.read_text() + "zones: [{type: keepout, polygon: [[1, 1], [2, 1], [2, 2]]}, "
                    "{type: slow, polygon: [[-2, 1], [-1, 1], [-1, 2]], speed: 0.05}]\n")
    handle = console_runs(path, paused=True)
    assert handle.view.server._hello()["zones"] == [
        {"type": "keepout", "polygon": [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]], "speed": None},
        {"type": "slow", "polygon": [[-2.0, 1.0], [-1.0, 1.0], [-1.0, 2.0]], "speed": 0.05}]


def test_a_good_edit_is_accepted_over_the_socket(paused_run):
    replies, _ = run_session(paused_run, [json.dumps({"op": "add", "x": 0.5, "y": 1.5, "id": 7})])
    assert replies == [{"type": "reply", "id": 7, "ok": True, "text": "waypoint (0.5, 1.5) added"}]


def test_an_edit_may_say_what_the_waypoint_asks_for_and_bad_asks_are_refused(paused_run):
    from aroa_bt.app.operator import apply_edit

    msgs = [json.dumps({"op": "add", "x": 0.5, "y": 1.5, "heading": 90, "wait": 2, "action": "snapshot", "id": 1}),
            json.dumps({"op": "add", "x": 0.5, "y": 1.5, "action": "photo", "id": 2}),
            json.dumps({"op": "add", "x": 0.5, "y": 1.5, "heading": 400, "id": 3}),
            json.dumps({"op": "add", "x": 0.5, "y": 1.5, "wait": -1, "id": 4})]
    replies, _ = run_session(paused_run, msgs)
    assert replies[0]["ok"] and replies[0]["text"] == "waypoint (0.5, 1.5) added"
    assert not replies[1]["ok"] and "no node that does 'photo'" in replies[1]["text"]
    assert not replies[2]["ok"] and "<= 180" in replies[2]["text"]
    assert not replies[3]["ok"] and ">= 0" in replies[3]["text"]
    # The run applies the edit at its next tick: the waypoint has the asks, and a move keeps them.
    deadline = time.monotonic() + 10
    while len(paused_run.run.route.points) < 2:
        assert time.monotonic() < deadline, "the edit was not applied within 10 s"
        time.sleep(0.02)
    route = paused_run.run.route
    w = route.points[-1]
    assert (w.heading, w.wait, w.actions) == (90.0, 2.0, ("snapshot",))
    from aroa_bt.app.operator import RouteEdit

    moved = apply_edit(route, RouteEdit("move", 0.7, 1.6, index=1)).points[-1]
    assert (moved.x, moved.heading, moved.actions) == (0.7, 90.0, ("snapshot",))
