"""Trees as data: BehaviorTree.CPP XML read by py_trees' own parser, with the AROA behaviours.

The parser (``py_trees.parsers.behaviour_tree_xml``, marked experimental upstream; the version is
pinned in pyproject.toml) builds composites, decorators, ``<SubTree>`` with port remapping and
``<Include>``. Before handing a file to it this module checks what a person can get wrong (malformed
XML, an unknown node, a port that does not exist, a missing subtree) so the error names the file and
the node. The context (drivers, clock, parameters) reaches the behaviours through the parser's node
registry.
"""

from __future__ import annotations

import collections
import difflib
import functools
import importlib.resources
import inspect
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import py_trees
from py_trees.parsers import behaviour_tree_xml as bt_xml
from py_trees.ports import PortsMixin
from py_trees.ports_utils import convert_str_to_type

from aroa_bt.behaviours import (acting, avoidance, battery, detours, following, homing, localising, map_route, path,
                                 recovery, safety, sensing, ticking, timing, waypoint_actions, zones)
from aroa_bt.behaviours.base import AroaBehaviour
from aroa_bt.behaviours.context import Context
from aroa_bt.core import keys
from aroa_bt.core.errors import InputError
from aroa_bt.core.params import Params

_STRUCTURAL = {"behaviortree", "subtree", "subtreeplus", "root", "include", "import",
               "treenodesmodel"}


def aroa_nodes() -> dict[str, type]:
    """Every node class the AROA trees can use, by XML tag."""
    nodes: dict[str, type] = {}
    for module in (sensing, localising, safety, acting, path, avoidance, following, detours, map_route, recovery,
                   timing, waypoint_actions, battery, homing, zones):
        for name, cls in inspect.getmembers(module, inspect.isclass):
            if (cls.__module__ == module.__name__ and issubclass(cls, PortsMixin)
                    and not name.startswith("_") and cls is not AroaBehaviour):
                nodes[name] = cls
    return nodes


def handlers(file: Path) -> dict[str, str]:
    """What the nodes of tree ``file`` (and of the files it includes) do for a mission: each
    ``HANDLES`` (a waypoint's key or action, ``aroa_bt.behaviours.waypoint_actions``) or ``DOES``
    (a mission key's meaning: keepout and slow zones, going home) -> the tag."""
    nodes = aroa_nodes()
    tags = {e.tag for root in _read_tree_files(file).values() for e in root.iter()}
    return {getattr(nodes[t], attr): t for t in sorted(tags) if t in nodes
            for attr in ("HANDLES", "DOES") if hasattr(nodes[t], attr)}


def registry(context: Context) -> dict[str, functools.partial]:
    """The parser's node registry with the context injected into every node."""
    return {tag: functools.partial(cls, context=context) for tag, cls in aroa_nodes().items()}


def trees_dir() -> Path:
    return Path(str(importlib.resources.files("aroa_bt.trees")))


def resolve_tree(name_or_path: str | Path, relative_to: Path | None = None) -> Path:
    """A tree by name (``aroa`` -> the packaged ``trees/aroa.xml``) or by path."""
    p = Path(name_or_path)
    candidates = []
    if p.suffix == ".xml" or "/" in str(name_or_path):
        if not p.is_absolute() and relative_to is not None:
            candidates.append(relative_to / p)
        candidates.append(p)
    else:
        candidates.append(trees_dir() / f"{name_or_path}.xml")
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise InputError(candidates[0], None, f"no such tree (packaged trees: {', '.join(packaged_trees())})")


def packaged_trees() -> list[str]:
    """The names of the packaged trees that can run: those with a ``main_tree_to_execute`` (a file
    of subtrees only, such as path_following, is included by them and cannot run alone)."""
    names = []
    for f in sorted(trees_dir().glob("*.xml")):
        try:
            if "main_tree_to_execute" in ET.parse(f).getroot().attrib:
                names.append(f.stem)
        except ET.ParseError:
            continue
    return names


def _read_xml(file: Path) -> ET.Element:
    try:
        return ET.parse(file).getroot()
    except ET.ParseError as e:
        line, col = e.position
        raise InputError(file, f"line {line}, column {col}", f"malformed XML: {e.msg if hasattr(e, 'msg') else e}") from None
    except OSError as e:
        raise InputError(file, None, f"cannot read the tree ({e.strerror})") from None


def _read_tree_files(file: Path) -> dict[Path, ET.Element]:
    """The root element of ``file`` and of every file it includes, each read once."""
    roots: dict[Path, ET.Element] = {}
    pending = [file]
    while pending:
        f = pending.pop()
        if f in roots:
            continue
        roots[f] = root = _read_xml(f)
        for inc in root:
            if inc.tag.lower() in ("include", "import"):
                src = inc.attrib.get("file") or inc.attrib.get("src") or inc.attrib.get("path")
                if not src:
                    raise InputError(f, f"<{inc.tag}>", "expected a `file` attribute naming the XML to include")
                target = (f.parent / src).resolve()
                if not target.is_file():
                    raise InputError(f, f"<{inc.tag} file=\"{src}\">", f"included file not found ({target})")
                pending.append(target)
    return roots


def _tree_index(roots: dict[Path, ET.Element]) -> dict[str, tuple[Path, ET.Element]]:
    """Every BehaviorTree by ID, with the file that defines it."""
    return {bt.attrib.get("ID", ""): (f, bt) for f, root in roots.items() for bt in root.findall("BehaviorTree")}


def _node_label(elem: ET.Element) -> str:
    name = elem.attrib.get("name")
    return f"<{elem.tag} name=\"{name}\">" if name else f"<{elem.tag}>"


def runner_keys() -> frozenset[str]:
    """The blackboard keys the runner writes before the first tick (at the root of the
    blackboard): a tree may read them without a node writing them. The runner's own list, read
    late because the runner imports this module."""
    from aroa_bt.core.keys import RUNNER_KEYS

    return frozenset(RUNNER_KEYS)


#: Tree files that passed ``validate``, with what they were when they did (paths, sizes, times)
#: and their pins.
_validated: dict[Path, tuple[tuple, list["Pin"]]] = {}


def _stamp(files: Iterable[Path]) -> tuple:
    out = []
    for f in sorted(files):
        st = f.stat()
        out.append((f, st.st_mtime_ns, st.st_size))
    return tuple(out) + (runner_keys(),)


def _still_valid(file: Path) -> bool:
    memo = _validated.get(file)
    if memo is None:
        return False
    stamp = memo[0]
    try:
        return _stamp(f for f, _, _ in stamp[:-1]) == stamp
    except OSError:
        return False


def validate(file: Path, nodes: dict[str, type] | None = None) -> list["Pin"]:
    """Check a tree file before parsing; raises InputError naming the file and the node. Returns
    the tree's pins (``pinned_parameters``).

    Each file is read once; a tree checked before and unchanged since is not checked again (a
    mission is checked when it loads, and its run builds the same tree)."""
    memo = nodes is None
    if memo and _still_valid(file):
        return list(_validated[file][1])
    nodes = nodes if nodes is not None else aroa_nodes()
    roots = _read_tree_files(file)
    index = _tree_index(roots)
    for f, root in roots.items():
        for bt in root.findall("BehaviorTree"):
            for elem in bt.iter():
                if elem is bt:
                    if len(list(bt)) != 1:
                        raise InputError(f, f"<BehaviorTree ID=\"{bt.attrib.get('ID')}\">",
                                         f"expected exactly one root node, found {len(list(bt))}")
                    continue
                _check_node(f, elem, nodes, index)
    main = roots[file].attrib.get("main_tree_to_execute")
    if main is None:
        raise InputError(file, "<root>", "expected a `main_tree_to_execute` attribute")
    if main not in index:
        raise InputError(file, f"main_tree_to_execute=\"{main}\"", f"no BehaviorTree with that ID (defined: {', '.join(sorted(index))})")
    _check_subtree_cycles(index, main)
    _check_wiring(index, main, nodes)
    pins = _pins(index, main, nodes)
    if memo:
        _validated[file] = (_stamp(roots), pins)
    return list(pins)


#: Blackboard keys read after each tick outside the tree (the snapshot the views read holds every
#: key of ``aroa_bt.core.keys``): a tree's node may write them without another node reading them.
OUTSIDE_READS = frozenset(v[1:] for v in vars(keys).values() if isinstance(v, str) and v.startswith("/"))


def _check_wiring(index: dict[str, tuple[Path, ET.Element]], main: str, nodes: dict[str, type]) -> None:
    """Every ``{key}`` a port names is both written and read: an input port reads a key that some
    node's output port writes or that the runner provides (``runner_keys``), whether the port is
    required or optional (an optional input nothing writes is its default for ever); an output port
    writes a key that some node reads or the runner and the views read (``OUTSIDE_READS``). A
    misspelt key (``scan="{scann}"``) would otherwise be read as "nothing yet" for ever.

    Keys resolve as py_trees' parser resolves them: ``{key}`` is the key of the tree it appears in;
    a ``<SubTree>`` attribute ``inner="{outer}"`` maps the subtree's ``{inner}`` to the outer key,
    and a subtree key that is not mapped is the subtree's own.
    """
    written = {f"/{k}" for k in runner_keys()}
    read = {f"/{k}" for k in OUTSIDE_READS}
    Use = tuple[str, str, Path, ET.Element, str]  # key, how it was mapped, file, node, port
    reads: list[Use] = []
    writes: list[Use] = []

    def resolve(value: str, table: dict[str, tuple[str, str]], ns: str) -> tuple[str, str] | None:
        """(absolute key, how it got there) of a ``{key}`` value; None for a constant."""
        if not (value.startswith("{") and value.endswith("}")):
            return None
        name = value[1:-1]
        if name not in table:
            table[name] = (ns.rstrip("/") + "/" + name, "")
        return table[name]

    def walk(elem: ET.Element, file: Path, table: dict[str, tuple[str, str]], ns: str) -> None:
        tag = elem.tag
        if tag in nodes:
            ins, outs = nodes[tag].input_ports(), nodes[tag].output_ports()
            for port, value in elem.attrib.items():
                key = resolve(value, table, ns) if port in ins or port in outs else None
                if key is None:
                    continue
                if port in outs:
                    written.add(key[0])
                    writes.append((key[0], key[1], file, elem, port))
                if port in ins:
                    read.add(key[0])
                    reads.append((key[0], key[1], file, elem, port))
            for port, info in ins.items():
                if port not in elem.attrib and info.required and not info.has_default:
                    raise InputError(file, _node_label(elem), f"input port `{port}` is not connected: expected "
                                     f"{port}=\"{{key}}\" naming a blackboard key that a node writes")
        elif tag.lower() in ("subtree", "subtreeplus"):
            sid = elem.attrib["ID"]
            sub_file, bt = index[sid]
            inner: dict[str, tuple[str, str]] = {}
            attrs = {k: v for k, v in bt.attrib.items() if k not in ("ID", "name")}
            attrs.update((k, v) for k, v in elem.attrib.items() if k not in ("ID", "name"))
            for k, v in attrs.items():
                via = f" (mapped by {file.name}: <{tag} ID=\"{sid}\"{_name_attr(elem)}> {k}=\"{v}\")"
                key = resolve(v, table, ns)
                if key is None:  # a constant given to the subtree: always there
                    key = (f"={v}", "")
                    written.add(key[0])
                inner[k] = (key[0], via + key[1])
            walk(bt, sub_file, inner, ns.rstrip("/") + "/" + (elem.attrib.get("name") or f"{sid}@{id(elem)}"))
            return
        for child in elem:
            walk(child, file, table, ns)

    main_file, main_bt = index[main]
    walk(main_bt, main_file, {}, "/")
    unread = [w for w in writes if w[0] not in read]
    unwritten = [r for r in reads if r[0] not in written]
    # A misspelling leaves a write unread and a read unwritten: the side with fewer uses of its
    # key is the odd one out (SenseObstacles' scan="{scann}" beside the many readers of {scan}).
    uses = collections.Counter(u[0] for u in writes + reads)
    odd_write = min(unread, key=lambda w: uses[w[0]], default=None)
    odd_read = min(unwritten, key=lambda r: uses[r[0]], default=None)
    if odd_write is not None and (odd_read is None or uses[odd_write[0]] < uses[odd_read[0]]):
        key, via, file, elem, port = odd_write
        raise InputError(file, f"{_node_label(elem)} {port}=\"{elem.attrib[port]}\"",
                         f"writes the blackboard key {key}{via}, which no node reads and the runner and the "
                         f"views do not either{_closest(key, read)}")
    if odd_read is not None:
        key, via, file, elem, port = odd_read
        known = sorted(k for k in written if not k.startswith("="))
        raise InputError(file, f"{_node_label(elem)} {port}=\"{elem.attrib[port]}\"",
                         f"reads the blackboard key {key}{via}, which no node writes and the runner does not "
                         f"provide{_closest(key, written)} (written: {', '.join(known)})")


def _closest(key: str, keys: Iterable[str]) -> str:
    close = difflib.get_close_matches(key, sorted(k for k in keys if not k.startswith("=")), n=1)
    return f"; did you mean {close[0]}?" if close else ""


def _name_attr(elem: ET.Element) -> str:
    name = elem.attrib.get("name")
    return f" name=\"{name}\"" if name else ""


def _check_node(file: Path, elem: ET.Element, nodes: dict[str, type], index: dict[str, object]) -> None:
    tag = elem.tag
    if tag in nodes:
        cls = nodes[tag]
        is_decorator = issubclass(cls, py_trees.decorators.Decorator)
        if is_decorator and len(elem) != 1:
            raise InputError(file, _node_label(elem), f"a decorator takes exactly one child, found {len(elem)}")
        if not is_decorator and len(elem):
            raise InputError(file, _node_label(elem), f"{tag} is a leaf: it takes no children, found {len(elem)}")
        ports = set(cls.input_ports()) | set(cls.output_ports())
        extra = set(inspect.signature(cls.__init__).parameters) - {"self", "name", "context", "child", "kwargs"}
        for attr, value in elem.attrib.items():
            if attr != "name" and attr not in ports and attr not in extra:
                known = ", ".join(sorted(ports | extra)) or "none"
                raise InputError(file, f"{_node_label(elem)} {attr}=", f"no such port (ports of {tag}: {known})")
            if attr in ports:
                _check_port_value(file, elem, cls, attr, value)
        return
    low = tag.lower()
    if low in ("subtree", "subtreeplus"):
        sid = elem.attrib.get("ID")
        if sid not in index:
            raise InputError(file, f"<SubTree ID=\"{sid}\">", f"no BehaviorTree with that ID (defined: {', '.join(sorted(index))})")
        return
    if low in bt_xml.COMPOSITE_NODES_TAGS:
        allowed = {"name", "policy"} if low == "parallel" else {"name", "memory"}
        _check_attributes(file, elem, allowed)
        memory = elem.attrib.get("memory")
        if memory is not None and memory.lower() not in ("true", "false"):
            raise InputError(file, f"{_node_label(elem)} memory=\"{memory}\"", "expected true or false")
        return
    if low in bt_xml.DECORATOR_NODES:
        params = set(inspect.signature(bt_xml.DECORATOR_NODES[low].__init__).parameters) - {"self", "child"}
        _check_attributes(file, elem, params)
        if len(elem) != 1:
            raise InputError(file, _node_label(elem), f"a decorator takes exactly one child, found {len(elem)}")
        return
    if low in _STRUCTURAL:
        return
    raise InputError(file, _node_label(elem),
                     f"unknown node (AROA nodes: {', '.join(sorted(nodes))}; built-in: Sequence, Selector, "
                     "Fallback, Parallel and the py_trees decorators)")


def _check_attributes(file: Path, elem: ET.Element, allowed: set[str]) -> None:
    for attr in elem.attrib:
        if attr not in allowed:
            raise InputError(file, f"{_node_label(elem)} {attr}=", f"no such attribute (expected: {', '.join(sorted(allowed))})")


def _check_subtree_cycles(index: dict[str, tuple[Path, ET.Element]], main: str) -> None:
    """A tree that instantiates itself, directly or not, would never finish building."""

    def visit(tree_id: str, path: tuple[str, ...]) -> None:
        f, bt = index[tree_id]
        for elem in bt.iter():
            if elem.tag.lower() in ("subtree", "subtreeplus"):
                sid = elem.attrib.get("ID", "")
                if sid in path + (tree_id,):
                    raise InputError(f, f"<SubTree ID=\"{sid}\">", "a subtree that contains itself: "
                                     + " -> ".join(path + (tree_id, sid)))
                if sid in index:
                    visit(sid, path + (tree_id,))

    visit(main, ())


def _check_port_value(file: Path, elem: ET.Element, cls: type, port: str, value: str) -> None:
    """A port takes a ``{key}`` reference or, for an input, a constant of its type."""
    where = f"{_node_label(elem)} {port}=\"{value}\""
    if value.count("{") or value.count("}"):
        if not (value.startswith("{") and value.endswith("}") and value.count("{") == 1 and value.count("}") == 1
                and len(value) > 2):
            raise InputError(file, where, "expected a blackboard reference such as {pose}")
        return
    if port in cls.output_ports():
        raise InputError(file, where, "an output port takes a blackboard reference such as {goal}, not a constant")
    data_type = cls.input_ports()[port].data_type
    if data_type in (float, int, bool, str):
        ok, _ = convert_str_to_type(value, data_type)
        if ok:
            return
    name = getattr(data_type, "__name__", str(data_type))
    raise InputError(file, where, f"expected a {name} value or a blackboard reference such as {{{port}}}")


@dataclass(frozen=True)
class Pin:
    """A tunable port given a constant in the XML: the tree's value, whatever the parameter says."""

    param: str
    value: str
    file: Path
    node: str

    def __str__(self) -> str:
        return f"{self.file.name}: {self.node} {self.param}=\"{self.value}\""


def tunable_ports(cls: type) -> set[str]:
    """The ports of a node class that default to the parameter of the same name (``tunable``)."""
    names = {f.name for f in Params.schema()}
    return {p for p, info in cls.input_ports().items() if p in names and not info.required}


def pinned_parameters(file: Path) -> list[Pin]:
    """Every tunable the tree runs with a constant of its own instead of the parameter, in the
    trees that ``file``'s main tree instantiates; the tree is checked first (``validate``)."""
    return validate(file)


def _pins(index: dict[str, tuple[Path, ET.Element]], main: str, nodes: dict[str, type]) -> list[Pin]:
    pins: list[Pin] = []
    seen: set[str] = set()
    pending = [main]
    while pending:
        tree_id = pending.pop()
        if tree_id in seen:
            continue
        seen.add(tree_id)
        f, bt = index[tree_id]
        for elem in bt.iter():
            if elem.tag.lower() in ("subtree", "subtreeplus"):
                pending.append(elem.attrib["ID"])
            elif elem.tag in nodes:
                for port in sorted(tunable_ports(nodes[elem.tag]) & set(elem.attrib)):
                    value = elem.attrib[port]
                    if not value.startswith("{"):
                        pins.append(Pin(port, value, f, _node_label(elem)))
    return sorted(pins, key=lambda p: (p.file.name, p.node, p.param))


def load_tree(name_or_path: str | Path, context: Context, relative_to: Path | None = None) -> py_trees.behaviour.Behaviour:
    """Parse a tree into py_trees behaviours wired to ``context``, ticking as ``ticking.install`` makes them."""
    file = resolve_tree(name_or_path, relative_to)
    validate(file)
    py_trees.blackboard.Blackboard.clear()
    try:
        root = bt_xml.parse_behaviour_tree_xml(str(file), node_registry=registry(context))
    except InputError:
        raise
    except Exception as e:  # the parser raises many kinds; all mean the file is wrong
        raise InputError(file, None, f"cannot build the tree: {e}") from None
    ticking.install(root)  # the same ticks without py_trees' generators and debug strings
    return root


def groot_models(nodes: Iterable[tuple[str, type]] | None = None) -> str:
    """The Groot2 ``TreeNodesModel`` of the AROA nodes and their ports."""
    root = ET.Element("root", BTCPP_format="4")
    model = ET.SubElement(root, "TreeNodesModel")
    for tag, cls in sorted(nodes or aroa_nodes().items()):
        node = ET.SubElement(model, getattr(cls, "KIND", "Action"), ID=tag)
        for direction, ports in (("input_port", cls.input_ports()), ("output_port", cls.output_ports())):
            for pname, info in ports.items():
                p = ET.SubElement(node, direction, name=pname, type=getattr(info.data_type, "__name__", str(info.data_type)))
                p.text = info.description
        if tag == "Timeout":
            p = ET.SubElement(node, "input_port", name="duration", type="double", default="5.0")
            p.text = "seconds on the project's clock before the child is stopped and the node fails"
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"
