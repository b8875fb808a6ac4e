"""Tunables in the packaged trees come from the parameters, save the thesis's pins, which are there
on purpose; a mission that sets a parameter its tree pins is an error naming the node and the file."""

from __future__ import annotations

from pathlib import Path

import pytest

from aroa_bt.core.errors import InputError
from aroa_bt.app.mission import load_mission
from aroa_bt.app.tree import aroa_nodes, packaged_trees, pinned_parameters, resolve_tree, trees_dir, tunable_ports
from aroa_bt.testing.kit import make_kit

#: The pins the packaged trees keep on purpose, each with its reason in the XML beside it: the
#: thesis's rover turned as soon as it reported STOP, moved as soon as the camera saw again and held
#: a stop until it cleared, and arrived within 0.10 m. A pin not listed here is a tunable that silently ignores its parameter.
DELIBERATE = {
    ("thesis.xml", "JudgeSafety", "blind_clear_time", "0"), ("thesis.xml", "JudgeSafety", "hold_timeout", "0"),
    ("thesis.xml", "ScanTurn", "turn_rest", "0"),
    ("gauss.xml", "JudgeSafety", "blind_clear_time", "0"), ("gauss.xml", "JudgeSafety", "hold_timeout", "0"),
    ("path_following.xml", "TurnToBearing", "turn_rest", "0"),
    ("path_following.xml", "WaypointReached", "waypoint_radius", "0.10"),
}


def _pins(name: str) -> set[tuple[str, str, str, str]]:
    return {(p.file.name, p.node.split('"')[1], p.param, p.value) for p in pinned_parameters(resolve_tree(name))}


def test_the_packaged_trees_pin_only_on_purpose():
    found = set().union(*(_pins(name) for name in packaged_trees()))
    assert found == DELIBERATE
    assert _pins("aroa") == set()  # the default tree reads every tunable from the parameters


def test_every_tunable_port_is_found():
    """The pin check knows a tunable by its name being a parameter's: each node class's tunables."""
    nodes = aroa_nodes()
    assert tunable_ports(nodes["TrackStatic"]) == {"confirm_wait"}
    assert tunable_ports(nodes["TurnToFree"]) == {"turn_rest", "scan_step", "scan_max_total"}
    assert tunable_ports(nodes["JudgeSafety"]) == {"blind_clear_time", "hold_timeout", "hold_clear_time"}
    assert "blind_stops" not in tunable_ports(nodes["JudgeSafety"])  # a port, not a parameter


def test_the_readmes_example_reaches_the_default_trees_nodes(tmp_path):
    """``params: {confirm_wait: ...}`` changes the wait of the default tree's confirm-static node,
    and ``scan_max_total`` its scan-turn's bound."""
    (tmp_path / "m.yaml").write_text("waypoints: [[0, 2]]\nparams: {confirm_wait: 2.5, scan_max_total: 50}\n")
    mission = load_mission(tmp_path / "m.yaml")
    kit = make_kit(mission.params)
    root = kit.load(str(mission.tree))
    nodes = {n.name.rsplit(".", 1)[-1]: n for n in root.iterate()}
    assert nodes["ConfirmStatic"].tunable("confirm_wait") == 2.5
    assert nodes["ScanTurn"].tunable("scan_max_total") == 50.0


def test_a_mission_setting_a_pinned_parameter_is_an_error_naming_node_and_file(tmp_path):
    (tmp_path / "m.yaml").write_text("tree: thesis\nwaypoints: [[0, 2]]\nparams: {turn_rest: 0.3}\n")
    with pytest.raises(InputError, match=r'params.turn_rest: the tree pins it \(path_following.xml: '
                       r'<TurnToBearing name="TurnToBearing"> turn_rest="0"; thesis.xml: <ScanTurn name="ScanTurn"> '
                       r'turn_rest="0"\)') as e:
        load_mission(tmp_path / "m.yaml")
    assert Path(e.value.file).name == "m.yaml"


def test_a_pin_in_a_copy_of_the_default_tree_is_found(tmp_path):
    for f in trees_dir().glob("*.xml"):
        text = f.read_text()
        if f.name == "aroa.xml":
            text = text.replace('<TrackStatic name="ConfirmStatic"', '<TrackStatic name="ConfirmStatic" confirm_wait="1.0"')
        (tmp_path / f.name).write_text(text)
    (tmp_path / "m.yaml").write_text("tree: aroa.xml\nwaypoints: [[0, 2]]\nparams: {confirm_wait: 2.0}\n")
    with pytest.raises(InputError, match=r'params.confirm_wait: the tree pins it \(aroa.xml: '
                       r'<TrackStatic name="ConfirmStatic"> confirm_wait="1.0"\)'):
        load_mission(tmp_path / "m.yaml")
    (tmp_path / "m.yaml").write_text("tree: aroa.xml\nwaypoints: [[0, 2]]\nparams: {scan_step: 5}\n")
    assert load_mission(tmp_path / "m.yaml").params.scan_step == 5.0  # what it does not pin still reaches it


def test_the_readmes_own_example_changes_the_default_tree(tmp_path):
    """The README's mission example, as written there, on the default tree."""
    import re

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    line = re.search(r"^params: (\{.*?\})", readme, re.M).group(1)
    (tmp_path / "m.yaml").write_text(f"waypoints: [[0, 2]]\nparams: {line}\n")
    mission = load_mission(tmp_path / "m.yaml")
    from aroa_bt.core.params import Params

    kit = make_kit(mission.params)
    nodes = {n.name.rsplit(".", 1)[-1]: n for n in kit.load(str(mission.tree)).iterate()}
    changed = [k for k in mission.params.__dataclass_fields__ if getattr(mission.params, k) != getattr(Params(), k)]
    assert changed  # the example sets something other than the defaults ...
    for name in changed:  # ... and every node with that tunable runs with it
        users = [n for n in nodes.values() if name in getattr(n, "INPUT_PORTS", {})]
        assert users and all(n.tunable(name) == getattr(mission.params, name) for n in users), name
