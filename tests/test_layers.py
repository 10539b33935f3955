"""Imports run one way: no cycles, no upward import, function-local imports only where allowed.

The layers are the ``layers`` contract of ``[tool.importlinter]`` in pyproject.toml (which
``make lint`` checks with ``lint-imports``); this test reads the same table and applies it
to every import statement of the package, function-local ones included, from the source
(``ast``), so it needs neither import-linter nor JAX.
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
JAX_PACKAGES = {"jax", "jaxlib", "equinox", "optimistix", "jaxopt"}

@dataclass(frozen=True)
class Import:
    importer: str  # ttpjax module
    target: str  # ttpjax module, or the top-level name of another package
    line: int
    local: bool  # inside a function

    @property
    def internal(self) -> bool:
        return self.target == "ttpjax" or self.target.startswith("ttpjax.")


def _modules() -> dict[str, Path]:
    out = {}
    for path in (ROOT / "ttpjax").rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(module: str, path: Path) -> list[Import]:
    """Every import statement of ``module``, resolved to ttpjax modules or package names."""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found = []

    def add(target: str, node, local: bool):
        if not (target == "ttpjax" or target.startswith("ttpjax.")):
            target = target.split(".")[0]
        else:
            while target not in MODULES:  # `from .mod import name`: the module is mod
                target = target.rsplit(".", 1)[0]
        found.append(Import(module, target, node.lineno, local))

    def visit(node, local: bool):
        for child in ast.iter_child_nodes(node):
            inner = local or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                ast.Lambda))
            if isinstance(child, ast.Import):
                for alias in child.names:
                    add(alias.name, child, local)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package[: len(package) - child.level + 1]
                    source = ".".join(base + ([child.module] if child.module else []))
                else:
                    source = child.module
                for alias in child.names:
                    sub = f"{source}.{alias.name}"
                    add(sub if sub in MODULES else source, child, local)
            visit(child, inner)

    visit(ast.parse(path.read_text()), False)
    return found


IMPORTS = [imp for m, p in sorted(MODULES.items()) for imp in _imports(m, p)]


def _layers() -> list[list[str]]:
    (contract,) = [c for c in PYPROJECT["tool"]["importlinter"]["contracts"]
                   if c["id"] == "layers"]
    out = []
    for layer in contract["layers"]:
        names = layer.replace("|", ":").split(":")
        out.append([n.strip().strip("()") for n in names])
    return out


LAYERS = _layers()


def layer_of(module: str) -> int | None:
    """Index of the layer holding ``module`` (0 is the top), by its longest listed prefix."""
    best, index = "", None
    for i, names in enumerate(LAYERS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > len(best):
                best, index = name, i
    return index


def _edges(skip=frozenset()) -> dict[str, set[str]]:
    graph = {m: set() for m in MODULES}
    for imp in IMPORTS:
        if imp.internal and imp.target != "ttpjax" and imp.target != imp.importer \
                and (imp.importer, imp.target) not in skip:
            graph[imp.importer].add(imp.target)
    return graph


def _cycles(graph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def connect(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return out


def _upward(skip=frozenset()) -> list[str]:
    return [f"{i.importer}:{i.line} imports {i.target} (layer {layer_of(i.target)} above "
            f"{layer_of(i.importer)})"
            for i in IMPORTS
            if i.internal and i.target != "ttpjax" and (i.importer, i.target) not in skip
            and layer_of(i.target) < layer_of(i.importer)]


def test_the_table_is_read():
    """The contract has the documented stack, top to bottom."""
    assert LAYERS[0][0] == "ttpjax.cli"
    assert layer_of("ttpjax.design") < layer_of("ttpjax.performance") < layer_of("ttpjax.ctf")
    assert layer_of("ttpjax.ctf") < layer_of("ttpjax.mtf") < layer_of("ttpjax._numerics")
    assert layer_of("ttpjax.imagers.thermal") == layer_of("ttpjax.imagers")
    assert len(IMPORTS) > 200  # the parser sees the package's imports


def test_every_module_has_a_layer():
    """A new module must be placed in the contract (pyproject.toml) before it is imported."""
    missing = sorted(m for m in MODULES if m != "ttpjax" and layer_of(m) is None)
    assert not missing, f"not in [tool.importlinter] layers: {missing}"


def test_no_import_cycles():
    cycles = _cycles(_edges())
    assert not cycles, f"import cycles among ttpjax modules: {cycles}"


def test_no_upward_imports():
    bad = _upward()
    assert not bad, "\n".join(bad)


def _required() -> set[str]:
    names = set()
    for dep in PYPROJECT["project"]["dependencies"]:
        name = dep.split(">")[0].split("=")[0].split("<")[0].split("[")[0].strip()
        names.add(name.replace("-", "_"))
    return names | ({"jaxlib"} if "jax" in names else set())


def _local_violations() -> set[tuple[str, str]]:
    """Function-local imports outside cli.py that are not of an optional dependency."""
    allowed = {"ttpjax.cli", "ttpjax.__main__"}
    stdlib, required = set(sys.stdlib_module_names), _required()
    out = set()
    for imp in IMPORTS:
        if not imp.local or imp.importer in allowed:
            continue
        if imp.internal or imp.target in stdlib or imp.target in required:
            out.add((imp.importer, imp.target))
    return out


def test_function_local_imports_only_in_cli_or_for_optional_dependencies():
    """Local imports hide the dependency graph; only cli.py (to keep ``ttpjax --help`` from
    starting JAX) and optional dependencies need them."""
    new = sorted(_local_violations())
    assert not new, f"function-local imports (move them to the top of the module): {new}"


def _closure(module: str) -> set[str]:
    """ttpjax modules that importing ``module`` runs at import time (module-level imports,
    and the packages above each module, whose ``__init__`` runs first)."""
    top = {}
    for imp in IMPORTS:
        if not imp.local and imp.internal:
            top.setdefault(imp.importer, set()).add(imp.target)
    seen, todo = set(), [module]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        parts = m.split(".")
        todo += [".".join(parts[:k]) for k in range(1, len(parts))]
        todo += sorted(top.get(m, ()))
    return seen


def _uses_jax(module: str) -> bool:
    return any(i.importer == module and i.target in JAX_PACKAGES for i in IMPORTS)


def test_every_jax_module_turns_float64_on():
    """Whichever module is imported first, ttpjax._jax (jax_enable_x64) runs before use."""
    jax_modules = [m for m in MODULES if _uses_jax(m) and m != "ttpjax._jax"]
    assert len(jax_modules) > 15
    missing = sorted(m for m in jax_modules
                     if any(not i.local for i in IMPORTS if i.importer == m
                            and i.target in JAX_PACKAGES)
                     and "ttpjax._jax" not in _closure(m))
    assert not missing, f"modules that use JAX without importing ttpjax._jax: {missing}"


def test_reference_path_reaches_no_jax():
    """ttpjax.reference imports no JAX package and no JAX-using ttpjax module, at any depth."""
    reference = [m for m in MODULES if m == "ttpjax.reference" or
                 m.startswith("ttpjax.reference.")]
    graph, reached, todo = _edges(), set(), list(reference)
    while todo:
        m = todo.pop()
        if m not in reached:
            reached.add(m)
            todo += sorted(graph[m])
    bad = sorted(m for m in reached if _uses_jax(m) or m == "ttpjax._jax")
    assert not bad, f"the reference path reaches JAX through {bad}"
