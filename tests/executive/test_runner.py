"""The runner always ends in STOP: on arrival, on failure, on the time limit, on an exception and
on Ctrl-C."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.app.mission import Mission
from aroa_bt.core.params import Params
from aroa_bt.app.rig import Rig
from aroa_bt.app.runner import Run
from aroa_bt.testing import ManualClock, MockRover, ScriptedObstacles
from aroa_bt.app.tree import resolve_tree
from aroa_bt.core.waypoints import Waypoint

ROOT = Path(__file__).resolve().parents[2]


class ScriptedRover(MockRover):
    """Reports telemetry on every read, optionally raising at a given time."""

    def __init__(self, clock, raise_at=None, exc=RuntimeError("encoder read failed")):
        super().__init__(clock)
        self.raise_at, self.exc = raise_at, exc

    def telemetry(self):
        if self.raise_at is not None and self.clock.now() >= self.raise_at:
            raise self.exc
        return self.report()


def make_run(params=Params(), **rover_kw):
    clock = ManualClock()
    rover = ScriptedRover(clock, **rover_kw)
    obstacles = ScriptedObstacles(clock, params)
    clock.on_advance(lambda t0, t1: obstacles.clear())
    mission = Mission(file=Path("test.yaml"), name="test", tree=resolve_tree("aroa"),
                      waypoints=(Waypoint(0.0, 2.0),), start=Pose(0, 0, 0), rover={"driver": "mock"},
                      camera={"driver": "mock"}, world=None, params=params)
    return Run(mission, Rig(clock, rover, obstacles)), rover


def test_exception_in_a_behaviour_ends_in_stop():
    run, rover = make_run(raise_at=1.0)
    result = run.execute()
    assert result.error and not result.arrived and result.exit_code == 70
    assert result.reason == "error: RuntimeError: encoder read failed"
    assert rover.last[0] == Command.STOP and Command.FORWARD in rover.commands
    assert result.last_command == "STOP"


def test_ctrl_c_ends_in_stop():
    run, rover = make_run(raise_at=1.0, exc=KeyboardInterrupt())
    result = run.execute()
    assert result.interrupted and result.exit_code == 130
    assert rover.last[0] == Command.STOP


def test_time_limit_is_a_safe_failure_that_ends_in_stop():
    # The mock never moves, so the pose freezes: give the freeze check more time than the limit.
    run, rover = make_run(Params(time_limit=1.0, pose_freeze_timeout=5.0))
    result = run.execute()
    assert not result.arrived and result.exit_code == 1
    assert result.reason == "time limit: not arrived after 1 s"
    assert rover.last[0] == Command.STOP and result.sim_time_s == pytest.approx(1.0, abs=0.05)


def test_ctrl_c_on_the_command_line_sends_stop_and_exits_130(tmp_path):
    """A real `aroa run` in real time, interrupted with SIGINT while the rover drives: once it has
    reached a first waypoint 0.3 m ahead and drives on to the next (not after a fixed wait, which
    a loaded machine may not have ticked through)."""
    out, mission = tmp_path / "r.json", tmp_path / "m.yaml"
    mission.write_text(f"name: Nothing in front\ntree: aroa\nwaypoints: [[0, 0.3], [0, 3]]\n"
                       f"world: {ROOT / 'missions/worlds/empty.yaml'}\n")
    proc = subprocess.Popen([sys.executable, "-m", "aroa_bt.cli", "run", str(mission),
                             "--view", "log", "--result", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = proc.stdout.readline().decode()  # printed when the mission starts ticking
    assert first.startswith("mission Nothing in front"), first
    for line in iter(proc.stdout.readline, b""):
        if "waypoint (0.00, 0.30) reached" in line.decode():
            break
    else:
        pytest.fail(f"the mission ended before its first waypoint: {proc.communicate()[1].decode()}")
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, stderr.decode()
    result = json.loads(out.read_text())
    assert result["interrupted"] and result["last_command"] == "STOP"
    assert result["commands"].get("FORWARD", 0) >= 1


def test_ctrl_c_stops_the_rover_even_when_the_parent_ignored_it(tmp_path):
    """Started from a script with `&` (or nohup), a process inherits SIGINT ignored, and Python
    keeps it so: `kill -INT` then did nothing and the rover drove on to the end."""
    out = tmp_path / "r.json"
    proc = subprocess.Popen([sys.executable, "-m", "aroa_bt.cli", "run", str(ROOT / "missions/nothing_in_front.yaml"),
                             "--view", "log", "--result", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert proc.stdout.readline().decode().startswith("mission Nothing in front")
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, stderr.decode()
    result = json.loads(out.read_text())
    assert result["interrupted"] and result["last_command"] == "STOP"


@pytest.mark.parametrize("sig, name", [(signal.SIGTERM, "SIGTERM"), (signal.SIGHUP, "SIGHUP"),
                                       (signal.SIGINT, "Ctrl-C")])
def test_a_signal_is_reported_as_what_it_is(tmp_path, sig, name):
    """SIGTERM (a service manager) and SIGHUP (a lost terminal) stop the rover like Ctrl-C, and
    the result and the message say which it was."""
    out = tmp_path / "r.json"
    proc = subprocess.Popen([sys.executable, "-m", "aroa_bt.cli", "run", str(ROOT / "missions/nothing_in_front.yaml"),
                             "--view", "log", "--result", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline().decode().startswith("mission ")
    time.sleep(1.0)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, stderr.decode()
    result = json.loads(out.read_text())
    assert result["reason"] == f"interrupted ({name})" and result["last_command"] == "STOP"
    assert f"aroa: interrupted ({name})" in stderr.decode()
    if sig != signal.SIGINT:
        assert "Ctrl-C" not in stderr.decode()


@pytest.mark.parametrize("fast", [False, True])
def test_a_closed_pipe_ends_the_output_quietly_and_keeps_the_result(tmp_path, fast):
    """`aroa run M --view log | head -1`, through a real pipe into a real head: no traceback; the
    rover is stopped and the result written. In real time the mission ends when the output closes
    (the pipe is watched between writes);
    a fast mission may be over first, and only its last lines are lost."""
    head = subprocess.run(["sh", "-c", "command -v head"], capture_output=True, text=True).stdout.strip()
    if not head:
        pytest.skip("no `head` program on this machine")
    out = tmp_path / "r.json"
    cmd = [sys.executable, "-m", "aroa_bt.cli", "run", str(ROOT / "missions/nothing_in_front.yaml"),
           "--view", "log", "--result", str(out)] + (["--fast"] if fast else [])
    aroa = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    taken = subprocess.run([head, "-1"], stdin=aroa.stdout, capture_output=True, text=True, timeout=60)
    aroa.stdout.close()  # only head holds the reading end, as in a shell pipeline
    stderr = aroa.communicate(timeout=60)[1].decode()
    assert taken.stdout.startswith("mission Nothing in front")
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr, stderr
    result = json.loads(out.read_text())
    assert result["last_command"] == "STOP"
    if not fast:
        assert aroa.returncode == 130, stderr
        assert result["reason"] == "interrupted (output closed)" and result["interrupted"]
        assert "aroa: interrupted (output closed)" in stderr
        # Ended when head went, not at the mission's next event (its first comes about 20 s in).
        assert result["sim_time_s"] < 10.0, result["sim_time_s"]
    else:
        assert aroa.returncode in (0, 130), stderr


# --------------------------------------------------------------------------- snapshots


class Watcher:
    """A view without ``needs_snapshot``: it gets a snapshot after every tick."""

    def __init__(self) -> None:
        self.ticks, self.events = [], []

    def start(self, run) -> None:
        self.first = run.snapshot

    def update(self, run) -> None:
        self.ticks.append(run.snapshot.tick)
        self.events += run.snapshot.tick_events

    def stop(self, run, result) -> None:
        self.last = run.snapshot


def test_no_snapshot_is_taken_when_no_view_needs_one():
    from aroa_bt.app.runner import QuietView

    run, _ = make_run()
    result = run.execute(QuietView())
    assert result.ticks > 10 and run.snapshot is None
    assert run.estimated_path  # the runner's own record of the pose needs none either


def test_a_view_gets_every_tick_and_every_event_through_the_snapshots():
    run, rover = make_run()
    watcher = Watcher()
    result = run.execute(watcher)
    assert result.ticks > 10 and result.last_command == "STOP"
    assert watcher.first is not None and watcher.first.tick == 0  # before the first tick
    assert watcher.ticks == list(range(1, run.ticks + 1))
    last = watcher.last
    # The last snapshot: the last tick's node states, the end's events and the STOP sent after it.
    assert last.tick == run.ticks and last.nodes[0].status.name == "FAILURE"  # not reset by the stop
    assert last.events == tuple(run.record.events) and last.events[-1].kind == "mission_end"
    assert watcher.events + [e for e in last.tick_events if e not in watcher.events] == run.record.events
    assert last.sent.command == Command.STOP and last.sent.seq == run.link.sent.seq
    assert last.true_pose is None  # no simulator


def test_a_node_that_did_not_change_keeps_its_state_object():
    run, _ = make_run()
    run.tick()
    first = run.snapshot.nodes
    run.clock.sleep(1 / 30)
    run.tick()
    second = run.snapshot.nodes
    assert [n.uid for n in second] == [n.uid for n in first] == list(range(1, len(first) + 1))
    assert any(a is b for a, b in zip(first, second))
    fresh = __import__("aroa_bt.app.snapshot", fromlist=["node_states"]).node_states(run.root)
    assert second == fresh  # the same values as reading the whole tree again


def test_the_tree_loader_does_not_import_the_runner():
    code = ("import sys, aroa_bt.app.tree as t; keys = t.runner_keys(); "
            "assert 'aroa_bt.app.runner' not in sys.modules, 'runner imported'; print(sorted(keys))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "['go_home', 'paused', 'pose_estimate', 'route']"
