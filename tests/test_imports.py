"""The import graph of ``lgpjax`` and ``predict``, read from the sources (ast): no cycle, no upward import.

A module's imports are every ``import`` / ``from ... import`` statement in it, wherever it stands
(top level or inside a function, since a deferred import still runs), except those under
``if TYPE_CHECKING:``, which never run. Importing ``a.b.c`` also runs the packages ``a`` and
``a.b``: an import of ``a.b.c`` from outside package ``a.b`` is an edge to ``a.b`` and to
``a.b.c`` (from inside ``a.b`` the package is already being imported, so no edge to it).

Layers (a package may import itself, the base and the packages listed for it):

  base      lgpjax (the version), lgpjax.errors, lgpjax.paths, lgpjax.fileio, lgpjax.config,
            lgpjax.backend (which machine the defaults are for; imports only jax)
  geometry  -> base
  symbolic  -> base, geometry
  nlp       -> base, geometry (the numpy-only circle helpers; geometry imports base only)
  data      -> base, geometry
  lgp       -> base, geometry, symbolic, nlp, data
  predict   -> base, geometry, data
  eval      -> base, geometry, symbolic, nlp, data, lgp, predict
  cli       -> anything (lgpjax.cli and lgpjax.__main__ dispatch to every command)
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from lgpjax.paths import REPO_ROOT

PACKAGES = ("lgpjax", "predict")
BASE = ("lgpjax", "lgpjax.errors", "lgpjax.paths", "lgpjax.fileio", "lgpjax.config", "lgpjax.backend")
ALLOWED: dict[str, tuple[str, ...]] = {
    "lgpjax.geometry": (),
    "lgpjax.symbolic": ("lgpjax.geometry",),
    "lgpjax.nlp": ("lgpjax.geometry",),
    "lgpjax.data": ("lgpjax.geometry",),
    "lgpjax.lgp": ("lgpjax.geometry", "lgpjax.symbolic", "lgpjax.nlp", "lgpjax.data"),
    "predict": ("lgpjax.geometry", "lgpjax.data"),
    "lgpjax.eval": ("lgpjax.geometry", "lgpjax.symbolic", "lgpjax.nlp", "lgpjax.data", "lgpjax.lgp", "predict"),
}
# the base modules among themselves: errors <- paths <- fileio <- config
BASE_ALLOWED: dict[str, tuple[str, ...]] = {
    "lgpjax": (),
    "lgpjax.errors": (),
    "lgpjax.backend": (),
    "lgpjax.paths": ("lgpjax.errors",),
    "lgpjax.fileio": ("lgpjax.errors", "lgpjax.paths"),
    "lgpjax.safe_yaml": ("lgpjax.errors", "lgpjax.fileio"),
    "lgpjax.config": ("lgpjax.errors", "lgpjax.paths", "lgpjax.fileio", "lgpjax.safe_yaml"),
}
ANYTHING = ("lgpjax.cli", "lgpjax.__main__")


def module_files(root: Path = REPO_ROOT) -> dict[str, Path]:
    """Dotted module name -> source file of every module of :data:`PACKAGES` (``pkg.__init__`` is ``pkg``)."""
    out = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _import_statements(tree: ast.AST):
    """Every Import / ImportFrom node, skipping the bodies of ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def _package_of(module: str, path: Path) -> str:
    return module if path.name == "__init__.py" else module.rpartition(".")[0]


def imported_names(module: str, path: Path) -> set[str]:
    """Absolute dotted names of what ``module`` imports (``from x import y`` gives ``x`` and ``x.y``)."""
    names: set[str] = set()
    for node in _import_statements(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
            continue
        base = node.module or ""
        if node.level:
            package = _package_of(module, path).split(".")
            anchor = package[: len(package) - (node.level - 1)]
            base = ".".join(anchor + ([base] if base else []))
        names.add(base)
        names.update(f"{base}.{alias.name}" for alias in node.names if alias.name != "*")
    return names


def import_graph(root: Path = REPO_ROOT) -> dict[str, set[str]]:
    """Module -> the project modules its import statements run (module docstring)."""
    files = module_files(root)
    graph: dict[str, set[str]] = {}
    for module, path in files.items():
        own_package = _package_of(module, path)
        edges: set[str] = set()
        for name in imported_names(module, path):
            parts = name.split(".")
            for k in range(1, len(parts) + 1):
                target = ".".join(parts[:k])
                if target not in files or target == module:
                    continue
                # a package the importer lies inside is already being imported
                if own_package == target or own_package.startswith(target + "."):
                    continue
                edges.add(target)
        graph[module] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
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
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def layer(module: str) -> str:
    """The layer of ``module``: a base module itself, ``cli``, or its package of :data:`ALLOWED`."""
    if module in ANYTHING:
        return "cli"
    if module in BASE_ALLOWED:
        return module
    for package in sorted(ALLOWED, key=len, reverse=True):
        if module == package or module.startswith(package + "."):
            return package
    raise AssertionError(f"module {module} belongs to no layer: add it to ALLOWED in {__file__}")


def upward_imports(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """``(importer, imported)`` pairs that :data:`ALLOWED` / :data:`BASE_ALLOWED` do not allow."""
    bad = []
    for module, targets in sorted(graph.items()):
        here = layer(module)
        if here == "cli":
            continue
        for target in sorted(targets):
            there = layer(target)
            if here in BASE_ALLOWED:
                ok = there in BASE_ALLOWED[here]
            else:
                ok = there == here or there in BASE or there in ALLOWED[here]
            if not ok:
                bad.append((module, target))
    return bad


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


def test_the_reader_sees_every_kind_of_import_and_skips_type_checking_ones(tmp_path):
    root = _tree(tmp_path, {
        "lgpjax/__init__.py": "",
        "lgpjax/errors.py": "",
        "lgpjax/geometry/__init__.py": "from lgpjax.geometry.scene import Scene\n",
        "lgpjax/geometry/scene.py": "from typing import TYPE_CHECKING\nimport numpy\nif TYPE_CHECKING:\n"
                                    "    from lgpjax.lgp.task import Task\nfrom lgpjax.errors import E\n",
        "lgpjax/lgp/__init__.py": "",
        "lgpjax/lgp/task.py": "def f():\n    from . import planner\n    import lgpjax.geometry.scene\n",
        "lgpjax/lgp/planner.py": "from .task import f\nfrom ..geometry import scene\n",
        "predict/__init__.py": "",
        "predict/rollout.py": "from lgpjax.lgp.planner import plan\n",
    })
    graph = import_graph(root)
    assert graph["lgpjax.geometry.scene"] == {"lgpjax.errors"}  # numpy is not ours; TYPE_CHECKING skipped
    assert graph["lgpjax.lgp.task"] == {"lgpjax.lgp.planner", "lgpjax.geometry", "lgpjax.geometry.scene"}
    assert graph["lgpjax.lgp.planner"] == {"lgpjax.lgp.task", "lgpjax.geometry", "lgpjax.geometry.scene"}
    assert graph["predict.rollout"] == {"lgpjax", "lgpjax.lgp", "lgpjax.lgp.planner"}  # the packages run too
    assert cycles(graph) == [["lgpjax.lgp.planner", "lgpjax.lgp.task"]]
    assert upward_imports(graph) == [("predict.rollout", "lgpjax.lgp"), ("predict.rollout", "lgpjax.lgp.planner")]


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph()


def test_every_module_is_in_a_layer_and_every_import_resolves(graph):
    assert len(graph) > 100 and {"lgpjax.geometry.scene", "lgpjax.lgp.planner", "predict.rollout"} <= set(graph)
    for module in graph:
        layer(module)
    assert "lgpjax.geometry.scene" in graph["lgpjax.symbolic.deduction"]  # a real edge is seen


def test_no_import_cycle_between_modules(graph):
    found = cycles(graph)
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_no_cycle_between_the_modules_of_the_planner_package(graph):
    planner = {m: {t for t in ts if t.startswith("lgpjax.lgp.")} for m, ts in graph.items()
               if m.startswith("lgpjax.lgp.")}
    found = cycles(planner)
    assert not found, "import cycles in lgpjax/lgp/:\n" + "\n".join(" <-> ".join(c) for c in found)


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_no_upward_import(graph, package):
    bad = [(a, b) for a, b in upward_imports(graph) if layer(a) == package]
    assert not bad, f"{package} imports what it may not:\n" + "\n".join(f"{a} -> {b}" for a, b in bad)


def test_the_base_modules_import_only_below_them(graph):
    bad = [(a, b) for a, b in upward_imports(graph) if layer(a) in BASE_ALLOWED]
    assert not bad, "\n".join(f"{a} -> {b}" for a, b in bad)
