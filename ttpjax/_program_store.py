"""Exported programs on disk, for the command line: a second run neither traces nor compiles.

Why: JAX's persistent compilation cache (:mod:`ttpjax._compile_cache`) skips XLA's
compile, but a command still traces and lowers its model, and for the gradient of a range
that takes longer than running it. This store keeps the program (:func:`jax.export`,
serialised StableHLO) of each entry point that goes through
:func:`ttpjax._dispatch.flat_jit` and of each compiled sweep
(:class:`ttpjax.sweep.CompiledSweep`); the executable it compiles to comes from the
compilation cache.

A program is stored under a digest of everything its trace depends on: the function (a
function of ttpjax, by its module, name, code and the values it closes over), the static
part of its arguments (their tree structure and non-array leaves, written out by
:func:`_text`: containers, arrays and dataclasses element by element, other values by a
``repr`` that round-trips), the shape, dtype and weak type of every array leaf, the source
of the ``ttpjax`` package, the jax and jaxlib versions, the platform and the float64
setting. Calls whose static part has no faithful text (a function from outside ttpjax, an
object shown by its address, an elided repr) are not stored: they compile as usual. A
stored file that cannot be read (another version, a truncated write) is compiled again and
replaced.

The store is off unless :func:`enable` names a directory; the command line enables it
beside the compilation cache, with its XLA compiler options, those :func:`accepted_options`
keeps: :data:`ttpjax._compile_cache.FAST_COMPILE_OPTIONS` for its programs, and
:data:`ttpjax._compile_cache.SWEEP_COMPILE_OPTIONS` for a sweep's, which runs many times
(:func:`program`'s ``throughput``). Python callers are left alone.
"""

from __future__ import annotations

import copyreg
import dataclasses
import functools
import hashlib
import io
import os
import pickle
import re
import sys
import tempfile
import types
from pathlib import Path

import jax
import jaxlib
import numpy as np

try:  # a private name: without it no tree with a Module is stored (the round trip fails)
    from equinox._module._flatten import MISSING as _EQX_MISSING
except ImportError:
    _EQX_MISSING = None

from . import _jax  # noqa: F401  (float64 on)

#: Bumped when the stored file's layout changes.
FORMAT = 1

_STATE = {"dir": None, "requested": {}}
#: (function, static key, array types) -> (compiled program, output tree): this process's
#: programs, read or exported once.
_PROGRAMS: dict = {}
_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")
#: The modules whose functions may be part of a key (their code is in the source digest).
_CODE_IN_DIGEST = ("ttpjax.",)


def enable(path, compiler_options=None, throughput_options=None) -> None:
    """Keep programs in ``path`` (created when needed) and compile them with those of XLA's
    ``compiler_options`` (a dict, or None for XLA's defaults) that this jaxlib accepts, and
    the programs that run many times (:func:`program`'s ``throughput``) with those of
    ``throughput_options`` (default ``compiler_options``). What this jaxlib accepts
    (:func:`accepted_options`) is checked at the first compile, not here, where JAX may not
    have started, so that a command can still choose its CPU devices; ``path`` None turns
    the store off."""
    _STATE["dir"] = None if path is None else Path(path)
    options = dict(compiler_options or {})
    _STATE["requested"] = {False: options, True: options if throughput_options is None
                           else dict(throughput_options)}


def _compiler_options(throughput: bool) -> dict | None:
    """The accepted compiler options of :func:`enable` (None for none) of a program that
    runs many times (``throughput``) or not."""
    return accepted_options(_STATE["requested"].get(throughput, {})) or None


def accepted_options(options: dict) -> dict:
    """The subset of the XLA compiler ``options`` that this jaxlib accepts (each tried once
    per process, :func:`_accepts`)."""
    return {key: value for key, value in options.items() if _accepts(key, value)}


@functools.cache
def _accepts(key: str, value) -> bool:
    """Whether this jaxlib accepts the XLA compiler option ``key=value``, tried on a
    one-operation program (an unknown option raises; a jaxlib that dropped one compiles as
    it does by default)."""
    try:
        jax.jit(lambda x: x + 1.0).lower(1.0).compile(compiler_options={key: value})
    except Exception:  # noqa: BLE001  (jaxlib's error type for an unknown option varies)
        return False
    return True


def enabled() -> bool:
    """Whether the store is on (:func:`enable` named a directory)."""
    return _STATE["dir"] is not None


def active(arrays) -> bool:
    """Whether a call with these array leaves goes through the store: it is on and no
    leaf is a tracer (a call inside a transformation is traced in line by its caller)."""
    return enabled() and not any(isinstance(a, jax.core.Tracer) for a in arrays)


def _types(arrays):
    return tuple((tuple(np.shape(a)), str(a.dtype), bool(getattr(a, "weak_type", False)))
                 for a in arrays)


_SOURCE = {}


def _source_digest() -> str:
    """A digest of the ttpjax package's source files (its code and embedded scenarios)."""
    if "digest" not in _SOURCE:
        root = Path(__file__).resolve().parent
        h = hashlib.sha256()
        for path in sorted(root.rglob("*")):
            if path.suffix in (".py", ".toml") and path.is_file():
                h.update(str(path.relative_to(root)).encode())
                h.update(path.read_bytes())
        _SOURCE["digest"] = h.hexdigest()
    return _SOURCE["digest"]


class _Unfaithful(Exception):
    """A static value without a text that determines it."""


def _text(x) -> str:
    """A text of a static value that two values share only if they trace alike, or
    _Unfaithful.

    Containers, arrays and dataclasses (equinox Modules too) are written element by element
    and field by field; a function of ttpjax by its qualified name, its code and the values
    it closes over and defaults to (the code's module globals are in the source digest);
    anything else by ``repr``, refused where that shows an address or elides elements.
    """
    if isinstance(x, (tuple, list)):
        return f"{type(x).__name__}({', '.join(_text(v) for v in x)})"
    if isinstance(x, dict):
        return f"dict({', '.join(f'{_text(k)}: {_text(v)}' for k, v in x.items())})"
    if isinstance(x, jax.tree_util.PyTreeDef):
        return _tree_text(x)
    if isinstance(x, types.FunctionType):
        if not x.__module__.startswith(_CODE_IN_DIGEST):
            raise _Unfaithful(x)  # a user's function: its code is not in the digest
        cells = tuple(c.cell_contents for c in x.__closure__ or ())
        return (f"function {x.__module__}.{x.__qualname__} {_code_text(x.__code__)}"
                f"{_text(cells)}{_text(x.__defaults__ or ())}{_text(x.__kwdefaults__ or {})}")
    if isinstance(x, type):
        return f"type {x.__module__}.{x.__qualname__}"
    if isinstance(x, (np.ndarray, jax.Array)):  # every element (a Module's repr elides them)
        x = np.asarray(x)
        return f"array({_text(x.tolist())}, {x.dtype}, {x.shape})"
    if dataclasses.is_dataclass(x):  # Modules too: every field, shown in its repr or not
        fields = ", ".join(f"{f.name}={_text(getattr(x, f.name, None))}"
                           for f in dataclasses.fields(x))
        return f"{type(x).__module__}.{type(x).__qualname__}({fields})"
    with np.printoptions(threshold=sys.maxsize, floatmode="unique"):
        text = repr(x)
    if _ADDRESS.search(text) or "..." in text:
        raise _Unfaithful(x)
    return text


def _code_text(code) -> str:
    """A text of a code object: its bytecode, names and constants (two lambdas of one
    function share a qualified name, not their code)."""
    consts = ", ".join(_code_text(c) if isinstance(c, types.CodeType) else _text(c)
                       for c in code.co_consts)
    return f"code({code.co_code.hex()}; {' '.join(code.co_names)}; {consts})"


def _tree_text(treedef) -> str:
    """A text of a tree structure: each node's type, its static data and its children."""
    if treedef.num_nodes == 1 and treedef.num_leaves == 1:
        return "*"
    kind, data = treedef.node_data()
    children = ", ".join(_tree_text(c) for c in treedef.children())
    return f"{kind.__module__}.{kind.__qualname__}[{_text(data)}]({children})"


def _static_text(fn, key, avals) -> str | None:
    """The text the digest is taken of, or None when the static part has no faithful
    text."""
    try:
        static = _text((fn, key))
    except _Unfaithful:
        return None
    return "\n".join([
        f"format {FORMAT}", static, repr(avals),
        _source_digest(), f"jax {jax.__version__} jaxlib {jaxlib.__version__}",
        f"platform {jax.default_backend()} x64 {jax.config.jax_enable_x64}"])


def _read(path: Path, text: str):
    """(exported program, output tree) stored at ``path`` for ``text``, or None."""
    try:
        with open(path, "rb") as f:
            stored_text, tree, blob = pickle.load(f)
        if stored_text != text:
            return None
        return jax.export.deserialize(bytearray(blob)), pickle.loads(tree)
    except Exception:  # missing, unreadable or from another version: export again
        return None


def _equinox_missing():
    """equinox's marker of a field without a value, as its Modules flatten it: a pickled
    tree structure of a Module must unpickle to that very object."""
    return _EQX_MISSING


def _dumps(obj) -> bytes:
    """``pickle.dumps`` that writes equinox's marker as a reference to it."""
    buffer = io.BytesIO()
    pickler = pickle.Pickler(buffer)
    pickler.dispatch_table = dict(copyreg.dispatch_table)
    if _EQX_MISSING is not None:
        pickler.dispatch_table[type(_EQX_MISSING)] = lambda _: (_equinox_missing, ())
    pickler.dump(obj)
    return buffer.getvalue()


def _write(path: Path, text: str, blob, out_tree) -> None:
    try:
        tree = _dumps(out_tree)
        if pickle.loads(tree) != out_tree:  # a node whose data does not survive pickling
            return
        data = pickle.dumps((text, tree, bytes(blob)))
    except Exception:  # an output tree that does not pickle: this process keeps it
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError:  # a read-only or full disk: the store is an optimisation
        return


def _export(flat, key, arrays, sharding=None):
    """(exported program, output tree) of ``flat(key, arrays)`` traced now."""
    out_trees = []

    def leaves(*arrays):
        out, tree = jax.tree.flatten(flat(key, list(arrays)))
        out_trees.append(tree)
        return out

    leaves.__name__ = leaves.__qualname__ = flat.__name__  # the name compile logs show

    exported = jax.export.export(_jit(leaves, sharding))(*arrays)
    return exported, out_trees[0]


def _jit(f, sharding):
    return jax.jit(f) if sharding is None else jax.jit(f, in_shardings=sharding,
                                                       out_shardings=sharding)


def program(fn, flat, key, arrays, sharding=None, throughput=False):
    """The compiled program of ``flat(key, arrays)`` (:func:`ttpjax._dispatch.flat_jit`'s
    call of ``fn``), read from the store or exported and stored on the first call: a
    function of array leaves of the same types that returns ``flat``'s output tree.

    ``arrays`` may be shapes (``jax.ShapeDtypeStruct``); ``sharding``: the one sharding of
    every input and output (a sweep's chunks over its devices), or None; ``throughput``:
    the program runs many times (a sweep's chunks), so it is compiled with
    :func:`enable`'s ``throughput_options``."""
    avals = _types(arrays) + (() if sharding is None else (repr(sharding),))
    memo, text = (fn, key, avals, throughput), None
    try:
        hash(memo)
    except TypeError:  # a key of dicts (a sweep's config): known by its text
        text = _static_text(fn, key, avals)
        memo = None if text is None else text
    found = None if memo is None else _PROGRAMS.get(memo)
    if found is None:
        text = text or _static_text(fn, key, avals)
        path = stored = None
        if text is not None:
            digest = hashlib.sha256(text.encode()).hexdigest()
            path = _STATE["dir"] / f"{digest}.ttpjax-program"
            stored = _read(path, text)
        if stored is None:
            exported, out_tree = _export(flat, key, arrays, sharding)
            blob = exported.serialize()
            if path is not None:
                _write(path, text, blob, out_tree)
            # run what a later process reads: a deserialised program's outputs carry no
            # weak types, and a model called on them must see the same types in every run
            stored = jax.export.deserialize(blob), out_tree
        exported, out_tree = stored
        lowered = _jit(exported.call, sharding).lower(*arrays)
        found = (lowered.compile(compiler_options=_compiler_options(throughput)), out_tree)
        if memo is not None:
            _PROGRAMS[memo] = found
    compiled, out_tree = found
    return lambda arrays: jax.tree.unflatten(out_tree, compiled(*arrays))
