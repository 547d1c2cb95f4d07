"""The package's layout (issue 9): no import loops between etnav's modules and no module
over 500 lines.

The import graph is read from the source with :mod:`ast`, so it holds every import:
those at the top of a module and those inside functions (a lazy import is still a
dependency, and a loop through one is still a loop: 0.1.1's ``tuning.sweep`` imported
``reproduce`` lazily while ``reproduce`` imported ``tuning``).
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
MAX_LINES = 500

#: Modules allowed over MAX_LINES (none since the layout move of issue 9).
TOO_LONG_FOR_NOW: set[str] = set()


def _modules() -> dict[str, tuple[Path, bool]]:
    """``{dotted name: (file, is a package)}`` of every module of etnav."""
    out = {}
    for path in sorted((SRC / "etnav").rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


def _target(node: ast.ImportFrom, module: str, is_pkg: bool) -> str:
    """The absolute module name of a ``from ... import`` statement."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph() -> dict[str, set[str]]:
    """``{module: modules of etnav it imports}``; ``from pkg import name`` counts as an
    import of ``pkg.name`` where that is a module, else of ``pkg``."""
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, (path, is_pkg) in mods.items():
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = _target(node, name, is_pkg)
                deps |= {f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base
                         for a in node.names}
        graph[name] = {d for d in deps if d in mods and d != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each
    sorted; an empty list means no import loop."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_cycle_finder_finds_loops() -> None:
    # the finder itself: a loop through three modules, and none in a chain
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_graph_sees_relative_and_lazy_imports() -> None:
    g = import_graph()
    assert "etnav.study.store" in g["etnav.study.sweep"]  # from .store import ...
    assert "etnav.plots.paper" in g["etnav.study.reproduce"]  # lazy, inside a function
    assert "etnav.cli.simulate" in g["etnav.cli"]  # from . import simulate
    # etnav/__init__.py imports its public names on demand (importlib, by name): only
    # the cheap modules it imports eagerly are edges
    assert "etnav.errors" in g["etnav"]
    assert "etnav.simulate" in g["etnav.cli.simulate"]  # lazy, inside a function


def test_no_import_loops() -> None:
    assert cycles(import_graph()) == []


def test_cli_commands_import_the_app_not_the_package() -> None:
    # the commands register on etnav.cli.app; importing etnav.cli (which imports them)
    # from a command would be the 0.1.1 loop through cli.py
    g = import_graph()
    for cmd in ("etnav.cli.simulate", "etnav.cli.fleet", "etnav.cli.study", "etnav.cli.report"):
        assert "etnav.cli.app" in g[cmd]
        assert "etnav.cli" not in g[cmd]


def test_no_module_over_500_lines() -> None:
    sizes = {m: len(p.read_text(encoding="utf-8").splitlines())
             for m, (p, _) in _modules().items()}
    assert len(sizes) > 30  # the walk found the package
    too_long = {m: n for m, n in sizes.items() if n > MAX_LINES and m not in TOO_LONG_FOR_NOW}
    assert too_long == {}


#: The package's layers, bottom up (issue 9: "the folders show the layers"); a module may
#: import its own layer and those below. Layer 0 are the helpers every layer uses.
LAYERS = (
    {"errors", "_validate", "registry", "config", "_atomic", "_progress", "_version", "data",
     "_env", "_manifest", "_folder"},
    {"model"},  # the robot: unicycle, arcs, velocity bounds (NumPy)
    {"engine"},  # compiled kernels
    {"laws", "triggers", "stages"},  # the seams, side by side
    {"results"},
    {"simulate", "_sampled", "horizon"},  # the single-robot front door
    {"world"},  # maps, obstacles and the planner (its corridor runs simulate)
    {"fleet"},
    {"study", "plots"},  # the paper's figures take a sweep; reproduce draws them
    {"report", "ros"},  # the page of an output folder; ROS 2 bags and the live link
    {"cli", "__main__"},
)


def upward_imports(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """``(importer, imported)`` pairs where a module imports a higher layer's module
    (the package ``etnav`` itself, the front door of everything, is exempt)."""
    rank = {name: i for i, layer in enumerate(LAYERS) for name in layer}

    def layer(m: str) -> int:
        return rank[m.split(".")[1]]

    return sorted((a, b) for a, deps in graph.items() if a != "etnav"
                  for b in deps if b != "etnav" and layer(b) > layer(a))


def test_layer_check_finds_an_upward_import() -> None:
    assert upward_imports({"etnav.engine.kernel": {"etnav.laws.base"}}) == [
        ("etnav.engine.kernel", "etnav.laws.base")]
    assert upward_imports({"etnav.laws.base": {"etnav.engine.step"}}) == []


def test_modules_import_only_their_layer_and_below() -> None:
    g = import_graph()
    tops = {m.split(".")[1] for m in g if m != "etnav"}
    assert tops <= set().union(*LAYERS)  # every top-level module has a layer
    assert upward_imports(g) == []
