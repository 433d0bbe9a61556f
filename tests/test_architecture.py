"""The package's layers, read from its source: imports point down the layers, no module imports
another module's private name, and no two modules import each other (directly or around a loop),
function-level imports included. CI also checks the layers with import-linter (its contracts are
in pyproject.toml); this test covers what import-linter does not: private names and cycles within
a layer."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx
import pytest
import tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "armfuzzy"
#: Lowest first; a module may import its own layer and those below it.
LAYERS = ("core", "robot", "control", "sim", "studies", "report", "cli")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def _imports(modules: dict[str, Path]):
    """(importer, imported module, name or None, line) for every armfuzzy import."""
    for module, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        is_package = path.name == "__init__.py"
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("armfuzzy"):
                        yield module, alias.name, None, node.lineno
            elif isinstance(node, ast.ImportFrom):
                target = _resolve(module, is_package, node)
                if not target.startswith("armfuzzy"):
                    continue
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    if sub in modules:  # "from .pkg import module"
                        yield module, sub, None, node.lineno
                    else:
                        yield module, target, alias.name, node.lineno


def _layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


@pytest.fixture(scope="module")
def graph():
    modules = _modules()
    return modules, list(_imports(modules))


def test_every_module_sits_in_a_layer(graph):
    modules, _ = graph
    loose = [m for m in modules if m != "armfuzzy" and _layer(m) is None]
    assert loose == []


def test_imports_point_down_the_layers(graph):
    _, imports = graph
    upward = [
        f"{src}:{line} imports {dst}"
        for src, dst, _, line in imports
        if src != "armfuzzy" and _layer(dst) is not None and _layer(dst) > _layer(src)
    ]
    assert upward == []


def test_no_module_imports_another_modules_private_name(graph):
    """``from x import _name`` across modules, or a private module of another subpackage."""
    _, imports = graph
    bad = []
    for src, dst, name, line in imports:
        if name is not None and name.startswith("_") and name != "__version__":
            bad.append(f"{src}:{line} imports {dst}.{name}")
        leaf = dst.rsplit(".", 1)[-1]
        if leaf.startswith("_") and leaf != "__init__":
            if dst.rsplit(".", 1)[0] != src.rsplit(".", 1)[0]:
                bad.append(f"{src}:{line} imports the private module {dst}")
    assert bad == []


def test_no_import_cycles(graph):
    modules, imports = graph
    g = nx.DiGraph()
    g.add_nodes_from(modules)
    for src, dst, _, _ in imports:
        # A package's __init__ re-exports its modules; it is not one of their dependencies.
        if dst in modules and src != dst and not (dst == "armfuzzy" or src == "armfuzzy"):
            g.add_edge(src, dst)
    cycles = list(nx.simple_cycles(g))
    assert cycles == []


def test_import_linter_contract_names_the_same_layers():
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c for c in contracts["contracts"] if c["type"] == "layers")["layers"]
    assert layers == [f"armfuzzy.{name}" for name in reversed(LAYERS)]


def test_the_checks_catch_what_they_look_for(tmp_path):
    """The helpers find an upward import, a private name and a cycle in a made-up package."""
    pkg = tmp_path / "armfuzzy"
    for sub in ("core", "sim"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "core" / "a.py").write_text("from ..sim.b import _hidden\n")
    (pkg / "sim" / "b.py").write_text("def f():\n    from ..core import a\n")
    modules = {_module_name_in(p, tmp_path): p for p in sorted(pkg.rglob("*.py"))}
    found = list(_imports(modules))
    assert ("armfuzzy.core.a", "armfuzzy.sim.b", "_hidden", 1) in found
    assert ("armfuzzy.sim.b", "armfuzzy.core.a", None, 2) in found
    assert _layer("armfuzzy.sim.b") > _layer("armfuzzy.core.a")


def _module_name_in(path: Path, root: Path) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
