"""A jit with a cheap dispatch, for the eager ``evaluate`` and ``range_at_probability``.

``eqx.filter_jit`` partitions, hashes and compares its whole argument tree on every call,
which for a front end's model costs more than the compiled model itself. Here
the arguments are flattened once into a static key (the tree structure and the non-array
leaves, which are cheap to hash and compare) and the array leaves, and ``jax.jit``
dispatches on those. As with ``eqx.filter_jit``, arrays are traced and everything else is
static; outputs are arrays. When the command line has enabled the program store
(:mod:`ttpjax._program_store`), an eager call runs the stored program instead of tracing.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax

from . import (
    _jax,  # noqa: F401  (float64 on)
    _program_store,
)


def flatten(args):
    """(static key, array leaves) of a tree of arguments."""
    leaves, treedef = jax.tree.flatten(args)
    fixed = tuple((i, x) for i, x in enumerate(leaves) if not eqx.is_array(x))
    return (treedef, fixed), [x for x in leaves if eqx.is_array(x)]


def unflatten(key, arrays):
    """The tree that :func:`flatten` split into ``key`` and ``arrays``."""
    treedef, fixed = key
    fixed, arrays = dict(fixed), iter(arrays)
    return jax.tree.unflatten(
        treedef, [fixed[i] if i in fixed else next(arrays) for i in range(treedef.num_leaves)])


def flat_jit(fn):
    """``fn`` compiled once per static key and array shapes. ``flat_jit(fn).flat(key,
    arrays)`` calls it on arguments already flattened by :func:`flatten` (a loop that
    changes only some arrays flattens once); ``flat_jit(fn).compile(*args)`` is an
    ahead-of-time executable for arguments like ``args``."""

    def flat(key, arrays):
        return fn(*unflatten(key, arrays))

    flat.__name__ = flat.__qualname__ = fn.__name__  # the name compile logs show
    jitted = jax.jit(flat, static_argnums=0)

    def run(key, arrays):
        if _program_store.active(arrays):
            return _program_store.program(fn, flat, key, arrays)(arrays)
        return jitted(key, arrays)

    @functools.wraps(fn)
    def call(*args):
        return run(*flatten(args))

    def compile(*args):
        """The executable of ``fn`` for the static key and array types of ``args``: a
        function of arguments that differ from ``args`` in array values only (it runs
        without jit's dispatch, e.g. from a host callback's thread)."""
        key, arrays = flatten(args)
        if _program_store.active(arrays):
            exe = _program_store.program(fn, flat, key, arrays)
        else:
            exe = jitted.lower(key, arrays).compile()
        return lambda *a: exe(flatten(a)[1])

    call.flat = run
    call.compile = compile
    return call
