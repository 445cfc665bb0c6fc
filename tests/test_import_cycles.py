"""No import cycles among the project's modules (issue 12's target).

The import graph is read from the source with ``ast`` (nothing is imported, so no ROS is needed): an edge
for every ``import`` and ``from ... import`` of a project module, at module level or inside a function
alike (a function-level import only defers a cycle, it does not remove it). The test fails naming every
cycle it finds as ``a -> b -> ... -> a``.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"


def project_modules() -> dict[str, Path]:
    """Dotted name -> file of every module of every src/ package (their test/ dirs excluded)."""
    modules = {}
    for setup in sorted(SRC.glob("*/setup.py")):
        pkg_root = setup.parent
        for path in sorted(pkg_root.glob("*/**/*.py")):
            rel = path.relative_to(pkg_root)
            if rel.parts[0] in ("test", "build", "install") or not (pkg_root / rel.parts[0] / "__init__.py").is_file():
                continue
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def imported_modules(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules ``name`` imports: ``from pkg import mod`` counts as ``pkg.mod`` where that is a
    module, else as ``pkg``; relative imports are resolved against ``name``'s package."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:  # import a.b.c of a package a.b: the deepest known module
                target = target.rpartition(".")[0]
            if target and target != name:
                out.add(target)
    return out


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm), each as its
    shortest cycle ``[a, b, ..., a]`` through its first module and then the component's other modules."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(v: str) -> None:  # recursion depth is bounded by the module count (a few hundred)
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_cycle_through(sorted(c), graph) + sorted(c - set(_cycle_through(sorted(c), graph)))
            for c in components]


def _cycle_through(component: list[str], graph: dict[str, set[str]]) -> list[str]:
    """A shortest path from the component's first module back to itself, inside the component."""
    start, members = component[0], set(component)
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:  # back at the start: walk the path found so far backwards
                    path = [v]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [*reversed(path), start]
                if w not in previous:
                    previous[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start}")  # a strongly connected component always has one


def project_import_graph() -> dict[str, set[str]]:
    modules = project_modules()
    known = set(modules)
    return {name: imported_modules(name, path, known) for name, path in modules.items()}


def test_the_walk_sees_the_project():
    graph = project_import_graph()
    assert "quad_common.params" in graph and "quad_plant.plant_node" in graph
    # the plant node imports the shared parameter module: the walk follows imports
    assert any(dep.startswith("quad_common") for dep in graph["quad_plant.plant_node"])


def test_cycle_finder_names_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"} - {"e"}}
    assert import_cycles(graph) == [["a", "b", "c", "a"]]
    assert import_cycles({"a": {"b", "c"}, "b": {"a"}, "c": {"a"}}) == [["a", "b", "a", "c"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    cycles = import_cycles(project_import_graph())
    assert not cycles, "import cycles among the project's modules:\n" + "\n".join(
        " -> ".join(c[:c.index(c[0], 1) + 1]) + (f" (and with them: {', '.join(c[c.index(c[0], 1) + 1:])})"
                                                 if c[c.index(c[0], 1) + 1:] else "") for c in cycles)
