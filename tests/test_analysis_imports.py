"""shimmy_fmu.analysis has no import cycles (issue 11, sec. 5): the module graph of every
``from .x import`` / ``from shimmy_fmu.analysis.x import`` / ``import shimmy_fmu.analysis.x``
statement, module level and inside functions alike, read from the source (ast), is acyclic."""

from __future__ import annotations

import ast
from pathlib import Path

import shimmy_fmu.analysis as analysis


def _graph():
    root = Path(analysis.__file__).parent
    mods = {p.stem: p for p in root.glob("*.py")}
    graph = {}
    for name, p in mods.items():
        deps = set()
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level == 1:
                    deps |= {node.module.split(".")[0]} if node.module else {a.name for a in node.names}
                elif node.level == 0 and node.module and node.module.startswith("shimmy_fmu.analysis"):
                    rest = node.module[len("shimmy_fmu.analysis"):].lstrip(".")
                    deps |= {rest.split(".")[0]} if rest else {a.name for a in node.names}
            elif isinstance(node, ast.Import):
                deps |= {a.name.split(".")[2] for a in node.names if a.name.startswith("shimmy_fmu.analysis.")}
        graph[name] = {d for d in deps if d in mods and d not in (name, "__init__")}
    return graph


def test_graph_sees_known_edges():
    """The parser must see the edges we know of (else the acyclicity test could not fail)."""
    g = _graph()
    assert "dde_linear" in g["dde"] and "fastfn" in g["dde_simulate"] and "dde_simulate" in g["simulate"]


def test_no_import_cycles():
    g = _graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(n, path):
        state[n] = 1
        for m in sorted(g[n]):
            if state.get(m) == 1:
                cycles.append(path[path.index(m):] + [m])
            elif m not in state:
                visit(m, path + [m])
        state[n] = 2

    for n in sorted(g):
        if n not in state:
            visit(n, [n])
    assert not cycles, f"import cycles in shimmy_fmu.analysis: {cycles}"
