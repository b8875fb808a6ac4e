"""``aroa run M --fast --groot2 0 --btlog FILE`` end to end: a client reads the tree while it runs."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from aroa_bt.cli import main
from aroa_bt.app.groot import protocol, tracker

from btlog_reader import read

zmq = pytest.importorskip("zmq", reason="pyzmq is not installed (the groot2 extra)")
msgpack = pytest.importorskip("msgpack", reason="msgpack is not installed (the groot2 extra)")

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "box_avoidance.yaml"
RUNNING = tracker.RUNNING

pytestmark = pytest.mark.slow


def uids(xml: bytes) -> list[int]:
    return sorted(int(e.attrib["_uid"]) for e in ET.fromstring(xml).iter() if "_uid" in e.attrib)


def test_a_client_reads_fulltree_status_and_blackboard_while_the_mission_runs(tmp_path: Path) -> None:
    # In real time, a waypoint 0.3 m ahead: the mission lasts its two seconds however loaded the
    # machine is (a fast one could end before a starved client had asked anything).
    btlog, mission = tmp_path / "run.btlog", tmp_path / "m.yaml"
    mission.write_text(f"name: Short\ntree: aroa\nwaypoints: [[0, 0.3]]\nworld: {ROOT / 'missions/worlds/empty.yaml'}\n")
    proc = subprocess.Popen([sys.executable, "-m", "aroa_bt.cli", "run", str(mission), "--view", "quiet",
                             "--groot2", "0", "--btlog", str(btlog)], stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        m = re.fullmatch(r"groot2: tcp://127\.0\.0\.1:(\d+) \(publisher tcp://127\.0\.0\.1:(\d+)\)\n", line)
        assert m, line
        port = int(m.group(1))
        assert int(m.group(2)) == port + 1
        ctx = zmq.Context()
        sock = ctx.socket(zmq.REQ)
        sock.setsockopt(zmq.RCVTIMEO, 5000)
        sock.setsockopt(zmq.LINGER, 0)
        sock.connect(f"tcp://127.0.0.1:{port}")

        def ask(*frames: bytes) -> list[bytes]:
            sock.send_multipart(list(frames))
            return sock.recv_multipart()

        tree = ask(protocol.request_header(protocol.FULLTREE, 1))
        assert len(tree) == 2 and protocol.parse_reply_header(tree[0])[:3] == (2, protocol.FULLTREE, 1)
        all_uids = uids(tree[1])
        assert all_uids == list(range(1, len(all_uids) + 1))
        bb = msgpack.unpackb(ask(protocol.request_header(protocol.BLACKBOARD, 2), b"AROA")[1])
        assert "route" in bb["AROA"]  # the runner's, there before the first tick
        seen_running, replies, n, blackboard = set(), 0, 3, None
        while proc.poll() is None and n < 100_000:
            try:
                reply = ask(protocol.request_header(protocol.STATUS, n))
            except zmq.Again:  # the mission ended between the request and the reply
                break
            n += 1
            if proc.poll() is not None:
                break
            assert len(reply) == 2 and protocol.parse_reply_header(reply[0])[2] == n - 1
            body = reply[1]
            assert sorted(int.from_bytes(body[i:i + 2], "little") for i in range(0, len(body), 3)) == all_uids
            seen_running |= {int.from_bytes(body[i:i + 2], "little") for i in range(0, len(body), 3)
                             if body[i + 2] == RUNNING}
            replies += 1
            if blackboard is None and 1 in seen_running:  # ticking: the sense nodes have written
                blackboard = msgpack.unpackb(ask(protocol.request_header(protocol.BLACKBOARD, n), b"AROA;Follow")[1])
            time.sleep(0.005)
        ctx.destroy(linger=0)
        assert proc.wait(timeout=120) == 0  # arrived
    finally:
        if proc.poll() is None:
            proc.kill()
    assert replies >= 3, "the mission ended before the client read its status"
    assert 1 in seen_running  # the root ran
    assert blackboard["AROA"]["pose"]["__type"] == "Pose" and "goal" in blackboard["Follow"]
    loc = blackboard["AROA"]["localisation"]  # how well the rover knows where it is, for Groot2 too
    assert loc["__type"] == "Localisation" and loc["state"] in ("tracking", "degraded", "lost")
    log = read(btlog)
    assert log.xml == tree[1]
    times = [t for t, _, _ in log.transitions]
    assert times == sorted(times) and {uid for _, uid, _ in log.transitions} <= set(all_uids)
    assert set(log.final().values()) == {0}  # stopped at the end: every node IDLE again


def test_a_busy_port_is_refused_before_anything_moves(tmp_path: Path, capsys) -> None:
    ctx = zmq.Context()
    taken = ctx.socket(zmq.REP)
    port = taken.bind_to_random_port("tcp://127.0.0.1")
    try:
        result = tmp_path / "result.json"
        args = ["run", str(MISSION), "--fast", "--view", "quiet", "--groot2", str(port), "--result", str(result)]
        assert main(args) == 2
        assert f"127.0.0.1:{port}" in capsys.readouterr().err
        assert not result.exists()
    finally:
        ctx.destroy(linger=0)


def test_without_pyzmq_groot2_says_what_to_install(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "zmq", None)  # import zmq now raises ImportError
    assert main(["run", str(MISSION), "--fast", "--view", "quiet", "--groot2"]) == 2
    err = capsys.readouterr().err
    assert "pyzmq" in err and "aroa-bt[groot2]" in err


def test_help_says_it_listens_on_localhost_only_and_why(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--groot2 [PORT]" in text and "127.0.0.1 only" in text and "no token" in text and "--btlog FILE" in text


def test_ctrl_c_with_groot2_watching_sends_stop_and_leaves_a_whole_btlog(tmp_path: Path) -> None:
    """In real time, a client watching; SIGINT while the rover drives."""
    out, btlog = tmp_path / "r.json", tmp_path / "run.btlog"
    proc = subprocess.Popen([sys.executable, "-m", "aroa_bt.cli", "run", str(ROOT / "missions/nothing_in_front.yaml"),
                             "--view", "log", "--result", str(out), "--groot2", "0", "--btlog", str(btlog)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = int(re.search(r"127\.0\.0\.1:(\d+)", proc.stderr.readline()).group(1))
        assert proc.stdout.readline().startswith("mission ")  # ticking
        ctx = zmq.Context()
        sock = ctx.socket(zmq.REQ)
        sock.setsockopt(zmq.RCVTIMEO, 5000)
        sock.setsockopt(zmq.LINGER, 0)
        sock.connect(f"tcp://127.0.0.1:{port}")
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            sock.send_multipart([protocol.request_header(protocol.STATUS, 1)])
            body = sock.recv_multipart()[1]
            if body[2] == RUNNING:  # the root (uid 1) runs: driving
                break
            time.sleep(0.05)
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=30)
        ctx.destroy(linger=0)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    result = json.loads(out.read_text())
    assert result["interrupted"] and result["last_command"] == "STOP"
    assert set(read(btlog).final().values()) == {0}
