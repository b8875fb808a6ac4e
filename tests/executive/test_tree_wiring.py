"""Blackboard wiring checked when a tree loads: a key a node reads (required or optional) that
nothing writes, and a key a node writes that nothing reads, are errors naming the key, the node,
the port, the closest key and the file; each tree file is read once per check, and a run does not
check its tree twice."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from py_trees.ports import BehaviourWithPorts, PortInformation

from aroa_bt.cli import main
from aroa_bt.core.errors import InputError
from aroa_bt.app.mission import load_mission
from aroa_bt.app.tree import OUTSIDE_READS, aroa_nodes, packaged_trees, resolve_tree, runner_keys, trees_dir, validate

ROOT = Path(__file__).resolve().parents[2]


class Reader(BehaviourWithPorts, register=False):
    INPUT_PORTS = {"thing": PortInformation(object), "hint": PortInformation(object, required=False)}
    OUTPUT_PORTS: dict = {}


class Writer(BehaviourWithPorts, register=False):
    INPUT_PORTS: dict = {}
    OUTPUT_PORTS = {"thing": PortInformation(object)}


NODES = {"Reader": Reader, "Writer": Writer}


def tree(tmp_path: Path, body: str, subtrees: str = "") -> Path:
    (tmp_path / "sub.xml").write_text(f'<root BTCPP_format="4">{subtrees}</root>')
    p = tmp_path / "t.xml"
    p.write_text(f'<root BTCPP_format="4" main_tree_to_execute="T"><Include file="sub.xml"/>'
                 f'<BehaviorTree ID="T"><Sequence name="T">{body}</Sequence></BehaviorTree></root>')
    return p


USE = '<BehaviorTree ID="Use"><Sequence name="Use"><Reader name="R" thing="{thing}"/></Sequence></BehaviorTree>'


@pytest.mark.parametrize("body, subtrees", [
    ('<Writer name="W" thing="{thing}"/><Reader name="R" thing="{thing}"/>', ""),
    # A read before the write in tick order is "not yet", not a mis-wiring.
    ('<Reader name="R" thing="{thing}"/><Writer name="W" thing="{thing}"/>', ""),
    ('<Writer name="W" thing="{a}"/><SubTree ID="Use" name="U" thing="{a}"/>', USE),
    ('<SubTree ID="Use" name="U" thing="5"/>', USE),  # a constant given to the subtree
    ('<Writer name="W" thing="{thing}"/><Reader name="R" thing="{thing}" hint="{thing}"/>', ""),  # optional
    ('<Writer name="W" thing="{pose}"/>', ""),  # written for the views (the snapshot reads it)
])
def test_wired_trees_pass(tmp_path, body, subtrees):
    validate(tree(tmp_path, body, subtrees), NODES)


@pytest.mark.parametrize("body, subtrees, file, match", [
    ('<Writer name="W" thing="{thing}"/><Reader name="R" thing="{thingg}"/>', "", "t.xml",
     r'<Reader name="R"> thing="\{thingg\}": reads the blackboard key /thingg, which no node writes .*did you mean /thing\?'),
    # The subtree's key is mapped to a misspelt outer key: named with the SubTree that maps it.
    ('<Writer name="W" thing="{thing}"/><SubTree ID="Use" name="U" thing="{thingg}"/>', USE, "sub.xml",
     r'<Reader name="R"> thing="\{thing\}": reads the blackboard key /thingg \(mapped by t.xml: '
     r'<SubTree ID="Use" name="U"> thing="\{thingg\}"\)'),
    # Not mapped at all: the subtree's own key, which nothing inside it writes.
    ('<Writer name="W" thing="{thing}"/><SubTree ID="Use" name="U"/>', USE, "sub.xml",
     r"reads the blackboard key /U/thing, which no node writes"),
    ('<Writer name="W" thing="{thing}"/><Reader name="R"/>', "", "t.xml",
     r'<Reader name="R">: input port `thing` is not connected'),
    # An optional input nothing writes would be its default for ever.
    ('<Writer name="W" thing="{thing}"/><Reader name="R" thing="{thing}" hint="{thnig}"/>', "", "t.xml",
     r'<Reader name="R"> hint="\{thnig\}": reads the blackboard key /thnig, which no node writes .*did you mean /thing\?'),
    # An output nothing reads: its readers' key is misspelt, or it is.
    ('<Writer name="W" thing="{thingg}"/><Writer name="W2" thing="{thing}"/><Reader name="R" thing="{thing}"/>', "",
     "t.xml", r'<Writer name="W"> thing="\{thingg\}": writes the blackboard key /thingg, which no node reads and '
     r'the runner and the views do not either; did you mean /thing\?'),
    ('<Writer name="W" thing="{thing}"/><SubTree ID="Use" name="U" thing="{thing}"/>'
     '<Writer name="W2" thing="{thing2}"/>', USE, "t.xml", r'<Writer name="W2"> thing="\{thing2\}": writes .*/thing2'),
])
def test_a_key_nobody_writes_is_an_error_naming_key_node_and_file(tmp_path, body, subtrees, file, match):
    with pytest.raises(InputError, match=match) as e:
        validate(tree(tmp_path, body, subtrees), NODES)
    assert Path(e.value.file).name == file


def test_keys_the_runner_provides_count_as_written(tmp_path):
    key = sorted(runner_keys())[0]
    validate(tree(tmp_path, f'<Reader name="R" thing="{{{key}}}"/>'), NODES)


def _misspell_in_packaged_tree(tmp_path: Path) -> tuple[Path, str]:
    """A copy of the packaged trees where a key a <SubTree> hands on to a node that requires it is
    misspelt (the first such key found, so the test follows the tree as it changes); and the
    misspelt key."""
    from aroa_bt.app.tree import _read_tree_files, aroa_nodes

    nodes = aroa_nodes()
    for f in trees_dir().glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    main_file = tmp_path / "aroa.xml"
    roots = _read_tree_files(main_file)  # aroa.xml and the files it includes (others may reuse IDs)
    defs = {bt.attrib["ID"]: bt for r in roots.values() for bt in r.findall("BehaviorTree")}

    def required_inside(tree_id: str, key: str) -> bool:
        return any(e.tag in nodes and e.attrib.get(key) == f"{{{key}}}"
                   and nodes[e.tag].input_ports().get(key) is not None
                   and nodes[e.tag].input_ports()[key].required
                   for e in defs[tree_id].iter())

    root = roots[main_file]
    for sub in (e for e in root.iter() if e.tag == "SubTree"):
        for key, value in sub.attrib.items():
            if value == f"{{{key}}}" and required_inside(sub.attrib["ID"], key):
                sub.attrib[key] = f"{{{key}x}}"
                ET.ElementTree(root).write(main_file)
                return main_file, f"/{key}x"
    pytest.skip("the packaged aroa tree hands no required key to a subtree")


def test_a_misspelt_key_in_the_packaged_tree_stops_the_mission_at_load(tmp_path, capsys):
    bad, key = _misspell_in_packaged_tree(tmp_path)
    (tmp_path / "m.yaml").write_text("tree: aroa.xml\nwaypoints: [[0, 2]]\n")
    with pytest.raises(InputError, match=rf"reads the blackboard key {key} \(mapped by aroa.xml: <SubTree .*did you mean {key[:-1]}\?"):
        validate(bad)
    assert main(["run", str(tmp_path / "m.yaml"), "--fast", "--view", "quiet"]) == 2
    err = capsys.readouterr().err
    assert key in err and "SubTree" in err and "Traceback" not in err


@pytest.mark.parametrize("name", ["aroa", "thesis", "gauss"])
def test_the_packaged_trees_are_wired(name):
    validate(resolve_tree(name), nodes=aroa_nodes())  # checked afresh, not from the memo


def test_a_misspelt_output_in_the_packaged_tree_stops_the_mission_at_load(tmp_path, capsys):
    """SenseObstacles' ``scan="{scann}"``: before, it loaded and the rover stopped 10 s later with
    "no camera frame yet"; now nothing opens, and the error says where and what was meant."""
    for f in trees_dir().glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    xml = tmp_path / "aroa.xml"
    text = xml.read_text()
    assert text.count('scan="{scan}" camera="{camera}"') == 1
    xml.write_text(text.replace('scan="{scan}" camera="{camera}"', 'scan="{scann}" camera="{camera}"'))
    (tmp_path / "m.yaml").write_text("tree: aroa.xml\nwaypoints: [[0, 2]]\n")
    with pytest.raises(InputError, match=r'<SenseObstacles name="SenseObstacles"> scan="\{scann\}": writes the '
                       r'blackboard key /scann, which no node reads .*did you mean /scan\?') as e:
        load_mission(tmp_path / "m.yaml")
    assert Path(e.value.file) == xml
    assert main(["run", str(tmp_path / "m.yaml"), "--fast", "--view", "quiet"]) == 2
    err = capsys.readouterr().err
    assert str(xml) in err and "/scann" in err and "Traceback" not in err


def test_the_keys_the_views_read_are_known_to_the_check():
    """Every root key the runner and the snapshot name is one the check lets a tree write unread."""
    import re

    found: set[str] = set()
    for name in ("app/snapshot.py", "app/runner.py", "core/keys.py"):
        found |= set(re.findall(r'"/([a-z_]+)"', (ROOT / "aroa_bt" / name).read_text()))
    assert {"pose", "depth", "local_map"} <= found & OUTSIDE_READS  # the files were read
    assert found <= OUTSIDE_READS | runner_keys(), found - OUTSIDE_READS


def test_a_tree_name_typo_names_the_mission_key_and_the_runnable_trees(tmp_path):
    (tmp_path / "m.yaml").write_text("waypoints: [[0, 1]]\ntree: arao\n")
    with pytest.raises(InputError) as e:
        load_mission(tmp_path / "m.yaml")
    assert e.value.file == str(tmp_path / "m.yaml") and e.value.key == "tree"
    runnable = packaged_trees()
    assert "aroa" in runnable and "path_following" not in runnable
    assert f"({', '.join(runnable)})" in e.value.detail and "path_following" not in e.value.detail


def _count_parses(monkeypatch) -> dict[str, int]:
    counts: dict[str, int] = {}
    real = ET.parse

    def counting(source, *args, **kwargs):
        counts[Path(source).name] = counts.get(Path(source).name, 0) + 1
        return real(source, *args, **kwargs)

    monkeypatch.setattr(ET, "parse", counting)
    return counts


def test_a_check_reads_each_file_once(tmp_path, monkeypatch):
    for f in trees_dir().glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    counts = _count_parses(monkeypatch)
    validate(tmp_path / "aroa.xml")
    assert counts and set(counts.values()) == {1}, counts


def test_a_run_checks_its_tree_once(monkeypatch):
    """load_mission checks the tree; the run builds it (py_trees reads it once more) without a
    second check."""
    from aroa_bt.app.rig import build_rig
    from aroa_bt.app.runner import Run
    from aroa_bt.app.tree import _validated

    _validated.clear()
    counts = _count_parses(monkeypatch)
    mission = load_mission(ROOT / "missions" / "nothing_in_front.yaml")
    checked = dict(counts)
    rig = build_rig(mission, fast=True)
    try:
        Run(mission, rig)
    finally:
        rig.close()
    # The build is py_trees' own read of the main file (it reads included files itself too).
    assert counts["aroa.xml"] == checked["aroa.xml"] + 1 == 2, counts


def test_an_edited_tree_is_checked_again(tmp_path):
    for f in trees_dir().glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    validate(tmp_path / "aroa.xml")
    bad, key = _misspell_in_packaged_tree(tmp_path)  # rewrites the copy checked above
    with pytest.raises(InputError, match=key):
        validate(bad)
