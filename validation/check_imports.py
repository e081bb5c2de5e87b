"""Checks that the validation modules import each other without a cycle.

Reads every ``validation/*.py`` (without running it), collects the imports of sibling modules,
wherever they stand in the file, and exits 1 naming a cycle if there is one. The layering it
guards: ``compare`` and ``mitsuba_whitted`` at the bottom, ``reference`` above them, the
scripts on top (see ``reference``'s module doc).

Usage:  python3 validation/check_imports.py
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def import_graph() -> dict[str, set[str]]:
    modules = {p.stem: p for p in HERE.glob("*.py")}
    graph = {}
    for name, path in modules.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                found.add(node.module.split(".")[0])
        graph[name] = {m for m in found if m in modules and m != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle as a list of modules (first = last), or None."""
    state = {}  # name -> "open" while on the depth-first path, "done" after

    def visit(name, path):
        state[name] = "open"
        for dep in sorted(graph[name]):
            if state.get(dep) == "open":
                return path[path.index(dep):] + [dep]
            if dep not in state:
                cycle = visit(dep, path + [dep])
                if cycle:
                    return cycle
        state[name] = "done"
        return None

    for name in sorted(graph):
        if name not in state:
            cycle = visit(name, [name])
            if cycle:
                return cycle
    return None


def main() -> int:
    graph = import_graph()
    for name in sorted(graph):
        print(f"{name}: {', '.join(sorted(graph[name])) or '-'}")
    cycle = find_cycle(graph)
    if cycle:
        print("import cycle: " + " -> ".join(cycle))
        return 1
    print("no import cycle")
    return 0


if __name__ == "__main__":
    sys.exit(main())
