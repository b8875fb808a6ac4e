"""One tree shape, twice: py_trees (through the project's XML parser) and BehaviorTree.CPP (behaviortreepy).

py_trees' dialect names memory on Sequence/Fallback; BehaviorTree.CPP has no such attribute, so its
copy drops it. Leaves: A succeeds, B fails, R keeps running.
"""

from __future__ import annotations

import re
import socket
from pathlib import Path

import py_trees
from py_trees.parsers import behaviour_tree_xml as bt_xml
from py_trees.ports import PortsMixin

SHAPE = """<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence name="Top" memory="true">
      <A name="a1"/>
      <Fallback name="Mission" memory="false">
        <B name="check"/>
        <SubTree ID="Work" name="Job"/>
      </Fallback>
      <SubTree ID="Work"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Work">
    <Sequence name="S" memory="true">
      <Inverter name="Not"><B name="in0"/></Inverter>
      <A name="in1"/>
      <R name="run"/>
    </Sequence>
  </BehaviorTree>
</root>
"""



def _leaf(status: py_trees.common.Status) -> type:
    class Leaf(PortsMixin, py_trees.behaviour.Behaviour, register=False):
        INPUT_PORTS: dict = {}
        OUTPUT_PORTS: dict = {}

        def __init__(self, name: str, **ports) -> None:
            super().__init__(name=name, **ports)

        def update(self) -> py_trees.common.Status:
            return status

    return Leaf


Status = py_trees.common.Status
LEAVES = {"A": _leaf(Status.SUCCESS), "B": _leaf(Status.FAILURE), "R": _leaf(Status.RUNNING)}


def py_trees_tree(tmp: Path, text: str = SHAPE) -> tuple[py_trees.behaviour.Behaviour, Path]:
    file = tmp / "shape.xml"
    file.write_text(text)
    py_trees.blackboard.Blackboard.clear()
    return bt_xml.parse_behaviour_tree_xml(str(file), node_registry=dict(LEAVES)), file


def btcpp_text(text: str = SHAPE) -> str:
    return re.sub(r' memory="(true|false)"', "", text)


def btcpp_tree(text: str = SHAPE):
    import behaviortreepy as bt

    f = bt.BehaviorTreeFactory()
    f.register_simple_action("A", lambda node: bt.NodeStatus.SUCCESS)
    f.register_simple_action("B", lambda node: bt.NodeStatus.FAILURE)
    f.register_simple_stateful_action("R", lambda node: bt.NodeStatus.RUNNING, lambda node: bt.NodeStatus.RUNNING)
    f.register_behavior_tree_from_text(btcpp_text(text))
    main = re.search(r'main_tree_to_execute="([^"]+)"', text).group(1)
    return f, f.create_tree(main)


def free_port_pair() -> int:
    """A port P with P and P+1 free (BehaviorTree.CPP's publisher binds both)."""
    for _ in range(50):
        with socket.socket() as a:
            a.bind(("127.0.0.1", 0))
            port = a.getsockname()[1]
            if port >= 65535:
                continue
            with socket.socket() as b:
                try:
                    b.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
        return port
    raise RuntimeError("no two free neighbouring ports")


def btcpp_copy(file: Path) -> tuple[str, set[str], set[str]]:
    """A BehaviorTree.CPP tree of the same shape as a project tree file (its includes merged).

    Leaves keep their tags without ports (BehaviorTree.CPP would need their port models);
    py_trees' Selector is BehaviorTree.CPP's Fallback. Returns the XML, the leaf tags and the
    decorator tags BehaviorTree.CPP does not know.
    """
    import xml.etree.ElementTree as ET

    from aroa_bt.app.groot.model import BTCPP_BUILTINS, behaviour_trees

    main = ET.parse(file).getroot().attrib["main_tree_to_execute"]
    out = ET.Element("root", BTCPP_format="4", main_tree_to_execute=main)
    leaves: set[str] = set()
    decorators: set[str] = set()

    def copy(src: ET.Element, parent: ET.Element) -> None:
        if src.tag.lower() in ("subtree", "subtreeplus"):
            ET.SubElement(parent, "SubTree", {k: v for k, v in src.attrib.items() if k in ("ID", "name")})
            return
        tag = "Fallback" if src.tag == "Selector" else src.tag
        elem = ET.SubElement(parent, tag, {"name": src.attrib["name"]} if "name" in src.attrib else {})
        if len(src) == 0:
            leaves.add(tag)
        elif len(src) == 1 and tag not in BTCPP_BUILTINS:
            decorators.add(tag)
        for child in src:
            copy(child, elem)

    for tree_id, bt in behaviour_trees(file).items():
        copy(list(bt)[0], ET.SubElement(out, "BehaviorTree", ID=tree_id))
    return ET.tostring(out, encoding="unicode"), leaves, decorators


def btcpp_tree_of(file: Path):
    import behaviortreepy as bt

    text, leaves, decorators = btcpp_copy(file)
    f = bt.BehaviorTreeFactory()
    for tag in leaves:
        f.register_simple_action(tag, lambda node: bt.NodeStatus.SUCCESS)
    for tag in decorators:
        f.register_simple_decorator(tag, lambda status, node: status)
    f.register_behavior_tree_from_text(text)
    return f, f.create_tree(re.search(r'main_tree_to_execute="([^"]+)"', text).group(1))


#: Subtrees in subtrees, unnamed, and named as their tree: BehaviorTree.CPP's three ways to name a path.
NESTED = """<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence memory="true">
      <SubTree ID="Outer" name="Outer"/>
      <SubTree ID="Outer" name="X"/>
      <SubTree ID="Outer"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Outer">
    <Sequence name="O" memory="true">
      <SubTree ID="Inner" name="Inner"/>
      <SubTree ID="Inner" name="Y"/>
      <SubTree ID="Inner"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Inner">
    <A name="leaf"/>
  </BehaviorTree>
</root>
"""
