"""The package has no import circles (issue 11 sec. 5 for shimmy_fmu.analysis; issue 22 for the
whole package): the module graph of every ``import`` / ``from ... import`` statement of every module
of shimmy_fmu (its ``equations/`` and ``fmu_build/`` folders included), at module level and inside
functions alike, read from the source with ast, is acyclic.

An edge A -> B means A names module B in an import: ``from .b import x`` and ``import pkg.b`` give an
edge to ``b``; ``from . import b`` gives an edge to ``b`` when ``b`` is a module of the package and to
the package's ``__init__`` otherwise (a name it exports); ``from pkg import name`` gives an edge to
``pkg``'s ``__init__``.  Imports that name no module of ours (numpy, casadi, ...) are ignored.
"""

from __future__ import annotations

import ast
from pathlib import Path

import shimmy_fmu
import shimmy_fmu.equations
import shimmy_fmu.fmu_build

ROOTS = {"shimmy_fmu": Path(shimmy_fmu.__file__).parent,
         "shimmy_fmu.equations": Path(shimmy_fmu.equations.__file__).parent,
         "shimmy_fmu.fmu_build": Path(shimmy_fmu.fmu_build.__file__).parent}


def _modules() -> dict[str, Path]:
    """Dotted name -> file of every module of the package (``pkg`` for ``pkg/__init__.py``)."""
    mods: dict[str, Path] = {}
    for prefix, root in ROOTS.items():
        for p in root.rglob("*.py"):
            rel = p.relative_to(root).with_suffix("").parts
            if "__pycache__" in rel or any(not part.isidentifier() for part in rel):
                continue
            if rel and rel[-1] == "__init__":
                rel = rel[:-1]
            name = ".".join((prefix, *rel))
            # the FMU runtime's template folders are data, not modules; equations/ mapped twice is not
            if name.startswith("shimmy_fmu.equations") and prefix == "shimmy_fmu":
                continue
            mods.setdefault(name, p)
    return mods


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, p in mods.items():
        is_pkg = p.name == "__init__.py"
        pkg = name if is_pkg else name.rpartition(".")[0]
        deps: set[str] = set()

        def add(target: str) -> None:
            while target and target not in mods:       # a name inside a module: the module itself
                target = target.rpartition(".")[0]
            if target and target != name:
                deps.add(target)

        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg
                    for _ in range(node.level - 1):
                        base = base.rpartition(".")[0]
                    base = f"{base}.{node.module}" if node.module else base
                elif node.module and node.module.startswith("shimmy_fmu"):
                    base = node.module
                else:
                    continue
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    add(sub if sub in mods else base)
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("shimmy_fmu"):
                        add(a.name)
        graph[name] = deps
    return graph


def _cycles(g: dict[str, set[str]]) -> list[list[str]]:
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(n, path):
        state[n] = 1
        for m in sorted(g.get(n, ())):
            if state.get(m) == 1:
                cycles.append(path[path.index(m):] + [m])
            elif m not in state:
                visit(m, path + [m])
        state[n] = 2

    for n in sorted(g):
        if n not in state:
            visit(n, [n])
    return cycles


def test_graph_sees_known_edges():
    """The parser must see edges we know of, module-level and lazy (else the circle test could not
    fail), and must find a circle when one is put in."""
    g = _graph()
    a = "shimmy_fmu.analysis"
    assert f"{a}.dde.linear" in g[f"{a}.dde.backend"]               # from . import linear as dl
    assert f"{a}.fastfn" in g[f"{a}.dde.simulate"]                    # absolute, module level
    assert f"{a}.dde.simulate" in g[f"{a}.simulate"]                  # lazy, inside a function
    assert "shimmy_fmu.cli.common" in g["shimmy_fmu.cli.branch"]        # from . import common as C
    assert "shimmy_fmu.fmu_build.spec" in g["shimmy_fmu.fmu_build.native_build"]
    assert "shimmy_fmu.harness.scenario" in g["shimmy_fmu.harness.ssp"]
    bad = {k: set(v) for k, v in g.items()}
    bad["shimmy_fmu.harness.scenario"].add("shimmy_fmu.harness.ssp")
    assert _cycles(bad)


def test_no_import_cycles():
    cycles = _cycles(_graph())
    assert not cycles, f"import circles in shimmy_fmu: {cycles}"


def test_cli_command_modules_import_no_sibling_command():
    """Issue 22: the command modules of shimmy_fmu.cli import shimmy_fmu.cli.common, never each other."""
    g = _graph()
    cmds = {n for n in g if n.startswith("shimmy_fmu.cli.") and n not in ("shimmy_fmu.cli.common", "shimmy_fmu.cli.__main__")}
    assert len(cmds) >= 8
    for n in cmds:
        assert not (g[n] & (cmds | {"shimmy_fmu.cli"})), (n, g[n] & cmds)
