"""``--btlog``: our FileLogger2 file against the one BehaviorTree.CPP writes for the same tree shape."""

from __future__ import annotations

import re
import struct
import time
from pathlib import Path
from types import SimpleNamespace

import py_trees
import pytest

from aroa_bt.core.clock import ManualClock
from aroa_bt.core.errors import InputError
from aroa_bt.app.groot.btlog import BtlogView

from btlog_reader import read
from shapes import btcpp_tree, py_trees_tree


def write_ours(tmp_path: Path, ticks: int = 1) -> Path:
    root, file = py_trees_tree(tmp_path)
    clock = ManualClock()
    run = SimpleNamespace(root=root, mission=SimpleNamespace(tree=file), clock=clock)
    out = tmp_path / "ours.btlog"
    view = BtlogView(out)
    view.start(run)
    for _ in range(ticks):
        clock.advance(0.1)
        root.tick_once()
        view.update(run)
    clock.advance(0.1)
    root.stop(py_trees.common.Status.INVALID)
    view.stop(run, None)
    return out


def write_theirs(tmp_path: Path) -> Path:
    bt = pytest.importorskip("behaviortreepy",
                             reason="behaviortreepy (BehaviorTree.CPP 4) has no wheel for this machine")
    _factory, tree = btcpp_tree()
    out = tmp_path / "theirs.btlog"
    logger = bt.FileLogger(tree, str(out))
    tree.tick_exactly_once()
    tree.halt_tree()
    # FileLogger2's writer thread takes the queued transitions every 10 ms, and one still writing
    # when the logger is deleted drops what came after: wait for the halt (every node IDLE again)
    # to be in the file, not for a fixed time a loaded machine may not give the thread.
    deadline = time.monotonic() + 30
    while not _halt_written(out) and time.monotonic() < deadline:
        time.sleep(0.01)
    logger.flush()
    del logger
    return out


def _halt_written(path: Path) -> bool:
    try:
        log = read(path)
    except (OSError, IndexError, AssertionError, struct.error):  # not yet written, or half
        return False
    return bool(log.transitions) and set(log.final().values()) == {0}


def test_header_and_tree_xml_are_laid_out_as_file_logger2_writes_them(tmp_path: Path) -> None:
    ours, theirs = read(write_ours(tmp_path)), read(write_theirs(tmp_path))
    assert ours.magic == theirs.magic == b"BTCPP4-FileLogger2"
    assert ours.protocol == theirs.protocol == 1
    text = re.sub(r' memory="(true|false)"', "", ours.xml.decode())
    assert text.split("<TreeNodesModel>")[0] == theirs.xml.decode().split("<TreeNodesModel>")[0]
    now_us = time.time() * 1e6
    assert abs(ours.start_us - now_us) < 60e6 and abs(theirs.start_us - now_us) < 60e6


def test_transitions_replay_to_the_same_statuses(tmp_path: Path) -> None:
    ours, theirs = read(write_ours(tmp_path)), read(write_theirs(tmp_path))
    # BehaviorTree.CPP logs each step within the tick (RUNNING, then the result, then IDLE when a
    # parent resets it); we log the tick's end. The results reached are the same.
    assert ours.last_results() == theirs.last_results()
    assert ours.last_results()[10] == 1 and ours.last_results()[4] == 3 and 11 not in ours.last_results()
    # Halted: every node that ran is IDLE again, in both.
    assert set(ours.final().values()) == set(theirs.final().values()) == {0}
    assert set(ours.final()) == set(theirs.final())
    # Ours are stamped with the run's clock: the first tick at 0.1 s, the halt at 0.2 s.
    assert {t for t, _, _ in ours.transitions} == {100_000, 200_000}


def test_only_changes_are_logged(tmp_path: Path) -> None:
    one, three = read(write_ours(tmp_path, ticks=1)), read(write_ours(tmp_path, ticks=3))
    # The running tree does not change between ticks 2 and 3: nothing more is logged, only the later halt.
    assert len(three.transitions) == len(one.transitions)


@pytest.mark.parametrize("name", ["run.log", "run.btlog.txt", "missing/run.btlog"])
def test_a_name_groot2_cannot_open_is_refused_before_anything_runs(tmp_path: Path, name: str) -> None:
    with pytest.raises(InputError, match="btlog"):
        BtlogView(tmp_path / name)
