"""The groot package's modules import one another one way: no module imports one that imports it
back, at the top or inside a function (a cycle that a late import hides still ties the two)."""

from __future__ import annotations

import ast
from pathlib import Path

import aroa_bt.groot

PACKAGE = Path(aroa_bt.groot.__file__).parent


def _imports(path: Path) -> set[str]:
    """The groot modules ``path`` imports, wherever the import statement is."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module.startswith("aroa_bt.groot."):
                out.add(node.module.rsplit(".", 1)[1])
            elif node.module == "aroa_bt.groot":
                out.update(a.name for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name.rsplit(".", 1)[1] for a in node.names if a.name.startswith("aroa_bt.groot."))
    return out


def test_the_groot_modules_import_each_other_one_way() -> None:
    graph = {p.stem: _imports(p) - {p.stem} for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    assert "publisher" in graph["options"]  # the graph is read (options starts the publisher)

    def cycle_from(start: str) -> list[str] | None:
        stack = [(start, [start])]
        while stack:
            node, path = stack.pop()
            for nxt in graph.get(node, ()):
                if nxt == start:
                    return path + [start]
                if nxt not in path:
                    stack.append((nxt, path + [nxt]))
        return None

    cycles = [c for c in (cycle_from(m) for m in sorted(graph)) if c]
    assert not cycles, f"import cycles: {[' -> '.join(c) for c in cycles]}"
