"""The package's layout is its architecture: one subpackage per layer, imports running one way, no circle.

The layers, lowest first: store, maps, search, algorithms, answers, engine, report, tuning; analysis sits on the
store alone. A layer imports only the layers below it (ALLOWED lists them) and the shared leaves (errors, geometry);
cli.py and the package's __init__ sit on top. Every import of every module is read from its source (module-level,
the lazy ones inside functions and those under TYPE_CHECKING alike), so a lazy import cannot hide an upward
dependency.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

import pytest

import slambench

PACKAGE = Path(slambench.__file__).parent

# What each layer may import, besides itself and the shared leaves below. Lowest layer first.
ALLOWED = {
    "store": set(),
    "maps": {"store"},
    "search": {"maps", "store"},
    "algorithms": {"search", "maps", "store"},
    "answers": {"algorithms", "search", "maps", "store"},
    "engine": {"answers", "algorithms", "search", "maps", "store"},
    "analysis": {"store"},
    "report": {"analysis", "answers", "search", "maps", "store"},
    "tuning": {"report", "analysis", "engine", "answers", "algorithms", "search", "maps", "store"},
}
SHARED_LEAVES = {"slambench", "slambench.errors", "slambench.geometry"}  # importable from every layer
TOP_MODULES = {"__init__", "cli", "errors", "geometry"}


def _modules() -> list[str]:
    names = ["slambench"]
    for info in pkgutil.walk_packages([str(PACKAGE)], prefix="slambench."):
        names.append(info.name)
    return sorted(names)


def _source(module: str) -> Path:
    path = PACKAGE.parent / Path(*module.split("."))
    return path / "__init__.py" if path.is_dir() else path.with_suffix(".py")


def _imports(module: str) -> set[str]:
    """The slambench modules `module` imports, resolved to module names (from x import y: x.y if a module)."""
    tree = ast.parse(_source(module).read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.split(".")[0] == "slambench"}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "slambench":
            assert node.level == 0, f"{module}: relative import"
            for alias in node.names:
                candidate = f"{node.module}.{alias.name}"
                found.add(candidate if _is_module(candidate) else node.module)
    return found - {module}


def _is_module(name: str) -> bool:
    path = PACKAGE.parent / Path(*name.split("."))
    return path.is_dir() or path.with_suffix(".py").is_file()


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in ALLOWED) else None


MODULES = _modules()
GRAPH = {module: _imports(module) for module in MODULES}


def test_every_module_belongs_to_a_layer_or_is_one_of_the_few_at_the_top():
    top = {module.split(".")[1] for module in MODULES if module.count(".") == 1 and module.split(".")[1] not in ALLOWED}
    assert top <= TOP_MODULES | {"cli"}
    assert len([path for path in PACKAGE.glob("*.py")]) <= 8
    assert set(ALLOWED) <= {path.name for path in PACKAGE.iterdir() if (path / "__init__.py").is_file()}


@pytest.mark.parametrize("module", [m for m in MODULES if _layer(m)])
def test_a_layer_imports_only_the_layers_below_it(module):
    layer = _layer(module)
    for imported in GRAPH[module]:
        if imported in SHARED_LEAVES:
            continue
        target = _layer(imported)
        assert target is not None, f"{module} imports {imported}, which is above every layer"
        assert target == layer or target in ALLOWED[layer], f"{module} ({layer}) imports {imported} ({target})"


def test_the_shared_leaves_import_nothing_of_ours_but_errors():
    for leaf in SHARED_LEAVES:
        assert GRAPH[leaf] <= {"slambench.errors"}, leaf


def test_no_import_circle_between_modules():
    # Depth-first search for a back edge in the module graph (lazy imports included).
    state: dict[str, int] = {}

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for imported in sorted(GRAPH.get(module, ())):
            if imported == "slambench":
                continue  # the package's own __init__: __version__ and the lazy public names
            if state.get(imported) == 1:
                raise AssertionError("import circle: " + " -> ".join([*path, module, imported]))
            if imported in GRAPH and state.get(imported) is None:
                visit(imported, [*path, module])
        state[module] = 2

    for module in MODULES:
        if state.get(module) is None:
            visit(module, [])


@pytest.mark.parametrize("module", MODULES)
def test_every_module_imports(module):
    assert importlib.import_module(module).__name__ == module


def test_every_subpackage_says_what_it_owns_and_may_import():
    for layer, allowed in ALLOWED.items():
        doc = importlib.import_module(f"slambench.{layer}").__doc__ or ""
        assert "May import" in doc, layer
        for other in allowed:
            assert other in doc, (layer, other)
