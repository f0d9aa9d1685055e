"""The package's imports flow one way: dynamics -> envs -> agents -> training / evaluation -> paper
-> commands (all above the base modules ``jointgym.jsonio`` and ``jointgym.outfiles``), with no
import circle.

Every import of a ``jointgym`` module counts, wherever it is written: at module level, inside a
function (a lazy import), under ``if TYPE_CHECKING:`` (a type is a dependency too) and
``importlib.import_module("jointgym....")`` with a literal name. ``python tests/test_import_layers.py``
prints what it finds.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import networkx as nx

PACKAGE = Path(__file__).resolve().parents[1] / "jointgym"

#: subpackage -> layer; a module may import from its own layer or below. The package root
#: (``jointgym/__init__.py``, which registers the environments) and ``jointgym.cli`` sit on top.
LAYERS = {"dynamics": 0, "envs": 1, "agents": 2, "training": 3, "evaluation": 3, "paper": 4, "commands": 5,
          # the base every layer may use: the one JSON writer, the output-file opener (numpy; the
          # figure writer loads matplotlib when called)
          # and the command-line parser
          "jsonio": -1, "outfiles": -1, "archives": -1, "argparsing": -1}
TOP = max(LAYERS.values()) + 1

#: upward imports found on main (Dec 2026) in code other work is changing. Listed, not allowed: the
#: test fails on any other upward import, and on an entry here that no longer happens (delete it).
#: upward imports known and accepted (none remain)
KNOWN_UPWARD: set[tuple[str, str]] = set()


def module_files(package: Path = PACKAGE) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` and compiled extension under ``package``."""
    modules = {}
    for path in sorted(package.rglob("*")):
        if path.suffix not in (".py", ".so") or "__pycache__" in path.parts:
            continue
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        parts[-1] = parts[-1].split(".")[0]  # _kernel.cpython-311-x86_64-linux-gnu -> _kernel
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The module that ``import name`` loads: ``name`` itself, else its longest known prefix."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The ``jointgym`` modules that ``module`` imports anywhere in its source."""
    if path.suffix != ".py":
        return set()
    is_package = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")[: len(module.split(".")) - node.level + is_package]
                base = ".".join(anchor + ([base] if base else []))
            # ``from a import b`` imports the submodule ``a.b`` when there is one
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                       for alias in node.names]
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and ast.unparse(node.func) in ("importlib.import_module", "import_module", "__import__")):
            targets = [node.args[0].value]
        for target in targets:
            if target == "jointgym" or target.startswith("jointgym."):
                resolved = _resolve(target, modules)
                if resolved is not None and resolved != module:
                    found.add(resolved)
    return found


def import_graph(package: Path = PACKAGE) -> nx.DiGraph:
    """Modules as nodes, ``a -> b`` when ``a`` imports ``b``."""
    modules = module_files(package)
    graph = nx.DiGraph()
    graph.add_nodes_from(modules)
    for module, path in modules.items():
        graph.add_edges_from((module, target) for target in imports_of(module, path, modules))
    return graph


def layer(module: str) -> int:
    parts = module.split(".")
    return LAYERS.get(parts[1], TOP) if len(parts) > 1 else TOP


def upward_imports(graph: nx.DiGraph) -> set[tuple[str, str]]:
    """Edges from a module to one in a higher layer."""
    return {(a, b) for a, b in graph.edges if layer(b) > layer(a)}


def module_cycles(graph: nx.DiGraph) -> list[list[str]]:
    """Every elementary import circle between modules."""
    return sorted(sorted(cycle) for cycle in nx.simple_cycles(graph))


def subpackage_cycles(graph: nx.DiGraph) -> list[list[str]]:
    """Import circles between subpackages (``agents -> training -> agents`` through different modules)."""
    packages = nx.DiGraph()
    for a, b in graph.edges:
        pa, pb = (".".join(m.split(".")[:2]) for m in (a, b))
        if pa != pb and pa in graph and pb in graph:
            packages.add_edge(pa, pb)
    return sorted(sorted(cycle) for cycle in nx.simple_cycles(packages))


def _chain(graph: nx.DiGraph, cycle: list[str]) -> str:
    """A circle written as the path the imports take."""
    path = nx.find_cycle(graph.subgraph(cycle))
    return " -> ".join([a for a, _ in path] + [path[0][0]])


def test_the_scanner_sees_lazy_relative_and_type_checking_imports(tmp_path):
    """A tiny package whose every kind of import closes a circle or goes up a layer."""
    root = tmp_path / "jointgym"
    for sub in ("dynamics", "envs", "paper"):
        (root / sub).mkdir(parents=True)
        (root / sub / "__init__.py").write_text("")
    (root / "__init__.py").write_text("")
    (root / "dynamics" / "a.py").write_text("def f():\n    from jointgym.envs import b\n")
    (root / "envs" / "b.py").write_text("from ..dynamics import a\n")
    (root / "paper" / "c.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from jointgym.paper.d import R\n")
    (root / "paper" / "d.py").write_text("import importlib\nimportlib.import_module('jointgym.paper.c')\n")
    graph = import_graph(root)
    assert upward_imports(graph) == {("jointgym.dynamics.a", "jointgym.envs.b")}
    assert module_cycles(graph) == [["jointgym.dynamics.a", "jointgym.envs.b"],
                                    ["jointgym.paper.c", "jointgym.paper.d"]]
    assert subpackage_cycles(graph) == [["jointgym.dynamics", "jointgym.envs"]]


def test_no_import_goes_up_a_layer():
    found = upward_imports(import_graph())
    assert found - KNOWN_UPWARD == set(), "imports from a lower layer to a higher one"
    assert KNOWN_UPWARD - found == set(), "no longer happens: delete from KNOWN_UPWARD"


def test_no_import_circle_between_modules():
    graph = import_graph()
    assert [_chain(graph, cycle) for cycle in module_cycles(graph)] == []


def test_no_import_circle_between_subpackages():
    """None apart from those the listed upward imports close."""
    graph = import_graph()
    graph.remove_edges_from(KNOWN_UPWARD)
    assert subpackage_cycles(graph) == []


if __name__ == "__main__":
    graph = import_graph()
    print(f"{graph.number_of_nodes()} modules, {graph.number_of_edges()} imports")
    for a, b in sorted(upward_imports(graph)):
        print(f"upward: {a} ({layer(a)}) -> {b} ({layer(b)})")
    for cycle in module_cycles(graph):
        print("module cycle:", _chain(graph, cycle))
    for cycle in subpackage_cycles(graph):
        print("subpackage cycle:", " <-> ".join(cycle))
    sys.exit(0)
