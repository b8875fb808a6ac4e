"""``aroa params --tree T``: what the tree pins is marked, so the table says what a mission can set."""

from __future__ import annotations

import yaml

from aroa_bt.cli import main


def test_params_for_a_tree_mark_what_it_pins(capsys):
    assert main(["params", "--yaml", "--tree", "thesis"]) == 0
    out = capsys.readouterr().out
    assert "  # turn_rest: pinned by the tree (path_following.xml: <TurnToBearing " in out
    assert 'thesis.xml: <ScanTurn name="ScanTurn"> turn_rest="0"' in out
    block = yaml.safe_load(out)["params"]
    assert "turn_rest" not in block and "hold_timeout" not in block and block["confirm_wait"] == 2.0


def test_the_default_tree_pins_nothing(capsys):
    assert main(["params", "--yaml", "--tree", "aroa"]) == 0
    assert "pinned" not in capsys.readouterr().out
    assert main(["params", "--tree", "aroa"]) == 0
    assert "pinned" not in capsys.readouterr().out
