"""The config-path grammar: one way to name, read and replace a value of a scenario config.

Used by ``--set`` and ``--grid`` on the command line, by sweeps, by the design layer's free
parameters, couplings and constraints, and by the Python API.

Grammar
    A path is dotted keys with list indices: ``imager.display.luminance_fL``,
    ``imager.h_pre[0].sigma_mrad``. A dotted segment made of digits only is a list index
    too: ``imager.h_pre.0.sigma_mrad`` is the same path as ``imager.h_pre[0].sigma_mrad``
    (so digit-only dict keys cannot be named; scenario keys never are). The first segment
    is a key. :func:`format_path` writes the bracket form.

Reading and writing
    :func:`get_value` reads a value; :func:`set_value` returns a copy of the config with
    one value replaced, copying only the tables and lists along the path (the rest is
    shared, never mutated), so it works on configs holding JAX tracers. With
    ``create=True`` missing tables along the path are created (overrides of a raw TOML
    scenario, where optional tables may be absent).

Errors
    One format, a :class:`ttpjax.params.ParameterError` (a ValueError):
    ``<path>: no such key 'k' in <prefix> (did you mean <path>?); valid keys: a, b, ...``
    (the suggestion from :mod:`difflib`, when a key is close to a valid one), and
    likewise for an index out of range (the valid indices) or a value that is not a table.

Units: none (paths name values; the values keep the units their keys carry).
"""

from __future__ import annotations

import difflib
import re

from .params import ParameterError

__all__ = ["format_path", "get_value", "numeric_paths", "parse_path", "set_value"]

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")
_EXAMPLE = "'imager.display.luminance_fL' or 'imager.h_pre[0].sigma_mrad'"


def parse_path(path: str) -> tuple:
    """Tokens of a path: ``'imager.h_pre[0].sigma_mrad'`` -> ``('imager', 'h_pre', 0,
    'sigma_mrad')``; ``'imager.h_pre.0.sigma_mrad'`` gives the same tokens.

    Args:
        path: a dotted key path, list indices in brackets or as digit-only segments.

    Returns:
        A tuple of str (keys) and int (list indices); the first is a key.
    """
    if not isinstance(path, str) or not path:
        raise ParameterError(f"config path {path!r}: expected a dotted key path such as "
                             f"{_EXAMPLE}")
    out, pos = [], 0
    for m in _TOKEN.finditer(path):
        gap = path[pos:m.start()]
        if gap not in ("", ".") or (gap == "." and pos == 0) or (
                gap == "" and pos > 0 and m.group(1) is not None):
            raise ParameterError(f"config path {path!r}: cannot parse near {path[pos:]!r}; "
                                 f"expected e.g. {_EXAMPLE}")
        if m.group(1) is not None:
            key = m.group(1)
            out.append(int(key) if key.isdigit() else key)
        else:
            out.append(int(m.group(2)))
        pos = m.end()
    if pos != len(path) or not out or not isinstance(out[0], str):
        raise ParameterError(f"config path {path!r}: cannot parse; expected e.g. {_EXAMPLE}")
    return tuple(out)


def format_path(tokens) -> str:
    """The bracket form of path tokens: ``('imager', 'h_pre', 0, 'gain')`` ->
    ``'imager.h_pre[0].gain'``."""
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) else (f".{t}" if out else t)
    return out


def _error(path, toks, i, node):
    """The ParameterError for token ``i`` of ``toks`` not found in ``node``."""
    tok, prefix = toks[i], format_path(toks[:i]) or "the top level"
    if isinstance(node, dict):
        keys = [str(k) for k in node]
        if not isinstance(tok, str):
            what = f"index [{tok}] into a table"
        else:
            what = f"no such key {tok!r}"
        close = difflib.get_close_matches(str(tok), keys, n=1) if isinstance(tok, str) else []
        hint = (f" (did you mean {format_path((*toks[:i], close[0], *toks[i + 1:]))}?)"
                if close else "")
        return ParameterError(f"{path}: {what} in {prefix}{hint}; valid keys: "
                              f"{', '.join(keys) if keys else '(none)'}")
    if isinstance(node, list):
        valid = f"valid indices: 0 to {len(node) - 1}" if node else "the list is empty"
        what = (f"index [{tok}] out of range" if isinstance(tok, int)
                else f"key {tok!r} given for a list")
        return ParameterError(f"{path}: {what} in {prefix} (length {len(node)}; {valid})")
    return ParameterError(f"{path}: {prefix} is a value ({node!r:.40}), not a table or list")


def _child(node, tok):
    """Whether ``tok`` names an existing entry of ``node``."""
    if isinstance(node, dict):
        return isinstance(tok, str) and tok in node
    if isinstance(node, list):
        return isinstance(tok, int) and tok < len(node)
    return False


def get_value(config, path: str):
    """The value at ``path`` of a (nested dict and list) config.

    Args:
        config: a scenario config (validated or raw).
        path: a config path (see the module docstring).

    Returns:
        The value; ParameterError naming the path, the missing key and the valid keys when
        absent.
    """
    toks = parse_path(path)
    node = config
    for i, tok in enumerate(toks):
        if not _child(node, tok):
            raise _error(path, toks, i, node)
        node = node[tok]
    return node


def set_value(config, path: str, value, *, create: bool = False):
    """A copy of ``config`` with the value at ``path`` replaced (copy on write).

    Only the tables and lists along the path are copied; everything else is shared with
    ``config``, which is never mutated. A new key may be added to an existing table; an
    index must exist.

    Args:
        config: a scenario config (may hold JAX arrays or tracers).
        path: a config path (see the module docstring).
        value: the new value.
        create: create missing tables along the path (else ParameterError).

    Returns:
        The new config.
    """
    toks = parse_path(path)

    def put(node, i):
        tok, last = toks[i], i == len(toks) - 1
        if isinstance(node, dict) and isinstance(tok, str):
            if last:
                child = None
            elif tok in node:
                child = node[tok]
            elif create:
                child = {}
            else:
                raise _error(path, toks, i, node)
            out = dict(node)
        elif isinstance(node, list) and _child(node, tok):
            child = None if last else node[tok]
            out = list(node)
        else:
            raise _error(path, toks, i, node)
        out[tok] = value if last else put(child, i + 1)
        return out

    return put(config, 0)


def numeric_paths(config, section: str | None = "imager") -> list[str]:
    """Every scalar float leaf under ``section`` (the whole config for None), bracket form.

    Ints, bools, strings and lists of numbers are skipped; lists of tables are entered.
    """
    out = []

    def walk(node, prefix):
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{prefix}.{k}" if prefix else k)
        elif isinstance(node, list):
            if all(isinstance(v, dict) for v in node):
                for i, v in enumerate(node):
                    walk(v, f"{prefix}[{i}]")
        elif isinstance(node, float) and not isinstance(node, bool):
            out.append(prefix)

    walk(get_value(config, section) if section else config, section or "")
    return out
