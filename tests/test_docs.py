"""The API reference covers every public module and every top-level name."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
API = ROOT / "docs" / "api"


def _documented() -> set[str]:
    """Objects named in a ``::: ttpjax.x`` block of the API pages."""
    return {m for page in API.glob("*.md")
            for m in re.findall(r"^::: (ttpjax[\w.]*)\s*$", page.read_text(), re.M)}


def _public_modules() -> set[str]:
    out = set()
    for path in (ROOT / "ttpjax").rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if not any(p.startswith("_") for p in parts[1:]):
            out.add(".".join(parts))
    return out - {"ttpjax"}


def test_every_public_module_has_an_api_block():
    missing = sorted(_public_modules() - _documented())
    assert not missing, f"modules without a '::: module' block in docs/api/: {missing}"


def test_every_top_level_name_is_in_the_overview():
    """docs/api/index.md links each name of ttpjax.__all__ that is not a submodule."""
    init = ast.parse((ROOT / "ttpjax" / "__init__.py").read_text())
    (table,) = [ast.literal_eval(n.value) for n in init.body if isinstance(n, ast.Assign)
                and any(getattr(t, "id", None) == "_PUBLIC" for t in n.targets)]
    overview = (API / "index.md").read_text()
    missing = sorted(name for name, module in table.items() if name != module
                     and not re.search(rf"\[ttpjax\.{module}(\.\w+)*\.{name}\]", overview))
    assert not missing, f"top-level names missing from docs/api/index.md: {missing}"


def test_every_api_page_is_in_the_navigation():
    nav = (ROOT / "mkdocs.yml").read_text()
    missing = sorted(p.name for p in API.glob("*.md") if f"api/{p.name}" not in nav)
    assert not missing, f"API pages not in mkdocs.yml nav: {missing}"


def test_architecture_lists_every_module_and_the_layer_contract():
    """docs/architecture.md's module tree names every top-level module and subpackage,
    and its layer table is the import-linter contract's (pyproject.toml), layer by layer."""
    import tomllib

    text = (ROOT / "docs" / "architecture.md").read_text()
    tree = {m.group(1) for m in re.finditer(r"^      (\w+(?:\.py|/))\s", text, re.M)}
    package = {p.name + ("/" if p.is_dir() else "") for p in (ROOT / "ttpjax").iterdir()
               if (p.suffix == ".py" or (p / "__init__.py").exists())}
    assert package - tree == set(), f"modules missing from the tree: {sorted(package - tree)}"
    assert tree - package == set(), f"the tree names what is not there: {sorted(tree - package)}"
    block = text.split("## Layers", 1)[1].split("\n\n")[2]
    # one layer per line; a line ending in a comma continues on the next
    doc_layers = [set(re.findall(r"\w+", layer))
                  for layer in re.sub(r",\s*\n", ", ", block).splitlines()]
    contract = tomllib.loads((ROOT / "pyproject.toml").read_text())
    (layers,) = [c["layers"] for c in contract["tool"]["importlinter"]["contracts"]
                 if c["id"] == "layers"]
    code_layers = [{m.strip().removeprefix("ttpjax.") for m in layer.split(":")}
                   for layer in layers]
    assert doc_layers == code_layers
