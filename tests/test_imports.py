"""The import graph of ``src/phri``: no cycle, and the layers import only downwards.

The graph is read from the source with :mod:`ast`, not by importing, so that a
module whose import fails still shows its edges and nothing runs. Every
``import`` and ``from ... import`` statement counts, **including those inside
functions**: a deferred import still makes the module depend on the other at run
time, and deferring one is a way to hide a cycle or a layering breach, not to fix
it. Statements in docstrings (doctest examples) are not code and do not count.

Edges, for a statement in module ``M``:

* ``import a.b.c`` → ``a.b.c``; ``from a.b import n`` → ``a.b.n`` when that is a module, else ``a.b``;
  relative imports are resolved against ``M``'s package;
* importing ``a.b.c`` also runs the ``__init__`` of each package above it, so there is
  an edge to each of those packages too (a package is the module of its ``__init__``,
  whose own imports are its edges), except to the packages that ``M`` itself lies in:
  those are already being imported when ``M`` runs, and re-exporting submodules from
  a package ``__init__`` is the usual pattern.

Only edges between phri's own modules are kept.
"""

from __future__ import annotations

import ast
from pathlib import Path

import phri

SRC = Path(phri.__file__).parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(SRC.rglob("*.py"))}
PACKAGES = {_module_name(p) for p in SRC.rglob("__init__.py")}


def _imported(module: str, tree: ast.AST) -> set[str]:
    """The phri modules that the statements of ``module`` name."""
    package = module if module in PACKAGES else module.rpartition(".")[0]
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            for alias in node.names:
                child = f"{source}.{alias.name}"
                names.add(child if child in MODULES else source)
    return {n for n in names if n == "phri" or n.startswith("phri.")}


def _known(name: str) -> str:
    """The longest prefix of ``name`` that is a phri module (``import phri.x.y`` of an attribute)."""
    while name not in MODULES and "." in name:
        name = name.rpartition(".")[0]
    return name


def import_graph() -> dict[str, set[str]]:
    """Module -> the phri modules it imports (see the module docstring for the rules)."""
    graph: dict[str, set[str]] = {}
    for module, path in MODULES.items():
        edges: set[str] = set()
        for target in map(_known, _imported(module, ast.parse(path.read_text(), str(path)))):
            parts = target.split(".")
            for k in range(1, len(parts) + 1):
                node = ".".join(parts[:k])
                inside = module == node or module.startswith(node + ".")
                if node != module and (k == len(parts) or not inside):
                    edges.add(node)
        graph[module] = edges
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.get(v, ()):
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _path(graph: dict[str, set[str]], start: str, goal) -> list[str] | None:
    """A shortest import chain from ``start`` to a module for which ``goal`` holds (breadth first)."""
    previous: dict[str, str | None] = {start: None}
    queue = [start]
    for v in queue:
        if goal(v) and v != start:
            chain = [v]
            while previous[chain[-1]] is not None:
                chain.append(previous[chain[-1]])
            return chain[::-1]
        for w in sorted(graph.get(v, ())):
            if w not in previous:
                previous[w] = v
                queue.append(w)
    return None


def test_the_graph_sees_the_known_edges():
    graph = import_graph()
    assert {"phri.sensors.base", "phri.sensors.netft_protocol"} <= graph["phri.sensors.netft"]
    assert "phri.sensors.netft" in graph["phri.sensors"]  # a package __init__ is a module with edges
    assert "phri.sensors" in graph["phri.online.runner"]  # importing phri.sensors.base runs phri/sensors/__init__
    assert "phri.sensors" not in graph["phri.sensors.replay"]  # ... but not from inside the package
    assert "phri.io" in graph["phri.sensors.replay"]  # an import inside a function counts


def test_no_import_cycle_in_phri():
    graph = import_graph()
    cycles = _cycles(graph)
    chains = [" -> ".join((_path(graph, c[0], lambda m, c=c: c[0] in graph[m]) or [c[0]]) + [c[0]]) for c in cycles]
    assert not cycles, "import cycles (each a chain back to its start):\n" + "\n".join(chains)


def test_online_imports_nothing_from_grinding():
    graph = import_graph()
    chains = []
    for module in sorted(m for m in graph if m == "phri.online" or m.startswith("phri.online.")):
        chain = _path(graph, module, lambda m: m == "phri.grinding" or m.startswith("phri.grinding."))
        if chain:
            chains.append(" -> ".join(chain))
    assert not chains, "phri.online reaches phri.grinding:\n" + "\n".join(chains)


def test_sensors_and_io_sit_below_the_models_and_online():
    graph = import_graph()
    for low in ("phri.sensors", "phri.io"):
        for module in sorted(m for m in graph if m == low or m.startswith(low + ".")):
            chain = _path(graph, module, lambda m: m.split(".")[1:2] in (["online"], ["models"], ["grinding"], ["cli"],
                                                                      ["experiments"]))
            assert chain is None, " -> ".join(chain)
