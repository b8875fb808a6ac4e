"""Imports point down: the core values, then perception, the drivers and the behaviours, then the
application and its views. Read from the source (wherever an import statement stands: a late
import inside a function ties two modules as much as one at the top), over every module."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import aroa_bt
import aroa_bt.behaviours
import aroa_bt.drivers

#: The layers, bottom first. A module imports only from the layers below its own, or from its own
#: package; the layers in one tuple are side by side and do not import one another.
LAYERS = (
    ("aroa_bt.core",),
    ("aroa_bt.perception",),
    ("aroa_bt.drivers",),
    ("aroa_bt.behaviours", "aroa_bt.calibration"),
    ("aroa_bt.app",),
    ("aroa_bt.testing", "aroa_bt.cli"),
)
ROOTS = {"aroa_bt": Path(aroa_bt.__file__).parent, "aroa_bt.behaviours": Path(aroa_bt.behaviours.__file__).parent,
         "aroa_bt.drivers": Path(aroa_bt.drivers.__file__).parent}


def _modules() -> dict[str, Path]:
    out: dict[str, Path] = {}
    for name, root in ROOTS.items():
        for path in root.rglob("*.py"):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join([name, *parts])] = path
    # behaviours/ and drivers/ are installed under aroa_bt but are not below aroa_bt/ on disk.
    return out


MODULES = _modules()


def _imports(module: str, path: Path) -> set[str]:
    """The project's modules that ``module`` imports (a package's name for ``from pkg import mod``
    resolves to the module where there is one)."""
    out: set[str] = set()
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            if not base.startswith("aroa_bt"):
                continue
            for alias in node.names:
                full = f"{base}.{alias.name}"
                out.add(full if full in MODULES else base)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("aroa_bt"))
    return {m for m in out if m in MODULES and m != module}


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def _layer(module: str) -> tuple[int, str] | None:
    for rank, packages in enumerate(LAYERS):
        for package in packages:
            if module == package or module.startswith(package + "."):
                return rank, package
    return None


def test_every_module_has_a_layer():
    # The package's own __init__ holds only the version.
    assert [m for m in MODULES if m != "aroa_bt" and _layer(m) is None] == []
    assert GRAPH["aroa_bt"] == set()


def test_imports_point_down():
    wrong = []
    for module, imported in GRAPH.items():
        if module == "aroa_bt":
            continue
        rank, package = _layer(module)
        for other in imported:
            if other == "aroa_bt":
                continue
            other_rank, other_package = _layer(other)
            if other_rank > rank or (other_rank == rank and other_package != package):
                wrong.append(f"{module} -> {other}")
    assert wrong == []


def test_no_import_cycles():
    def cycle_from(start: str) -> list[str] | None:
        stack = [(start, [start])]
        seen: set[str] = set()
        while stack:
            node, path = stack.pop()
            for nxt in GRAPH.get(node, ()):
                if nxt == start:
                    return path + [start]
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, path + [nxt]))
        return None

    cycles = {" -> ".join(c) for c in (cycle_from(m) for m in sorted(GRAPH)) if c}
    assert cycles == set()


@pytest.mark.parametrize("module", ["aroa_bt.core.waypoints", "aroa_bt.app.runner", "aroa_bt.behaviours.detours"])
def test_the_graph_is_read(module):
    # A test that reads no imports would pass on anything.
    assert GRAPH[module], module
