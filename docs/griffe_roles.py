"""Griffe extension for the docs build: Sphinx roles in docstrings become Markdown.

The docstrings cite other objects as ``:func:`ttpjax.evaluate``` or ``:class:`~a.b.C```
(the reStructuredText form, readable in ``help()``). mkdocstrings renders Markdown, so a
role with a full ``ttpjax.`` path becomes a cross-reference (``[C][a.b.C]``; a top-level name
such as ``ttpjax.evaluate`` links to the module that defines it) and any other role, or a
private module's name, becomes inline code.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import griffe


def _public() -> dict:
    """ttpjax's table of top-level names (read from the source: the build imports nothing)."""
    init = Path(__file__).resolve().parents[1] / "ttpjax" / "__init__.py"
    for node in ast.parse(init.read_text()).body:
        if isinstance(node, ast.AnnAssign | ast.Assign):
            targets = [node.target] if isinstance(node, ast.AnnAssign) else node.targets
            if any(getattr(t, "id", None) == "_PUBLIC" for t in targets):
                return ast.literal_eval(node.value)
    raise LookupError("ttpjax/__init__.py has no _PUBLIC table")


_PUBLIC = _public()
_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|obj|exc|const):`(~?)([^`]+?)`")


def _markdown(match: re.Match) -> str:
    tilde, target = match.groups()
    target = target.strip()
    shown = target.rsplit(".", 1)[-1] if tilde else target
    parts = target.split(".")
    if parts[0] != "ttpjax" or any(p.startswith("_") for p in parts):
        return f"`{shown}`"
    if len(parts) == 2 and _PUBLIC.get(parts[1], parts[1]) != parts[1]:
        target = f"ttpjax.{_PUBLIC[parts[1]]}.{parts[1]}"
    return f"[`{shown}`][{target}]"


class SphinxRoles(griffe.Extension):
    """Rewrite the Sphinx roles of every docstring as Markdown."""

    def on_object(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = _ROLE.sub(_markdown, obj.docstring.value)
