"""The design search reaches its model through ``jax.pure_callback`` to one ahead-of-time
compiled value-and-gradient per problem structure.

Why: compiled into the solver loops, the model would be inlined at every call site of a
solver's line search, which multiplies XLA compile time; behind the callback it compiles
once, alone, and the loops compile around an opaque call.

The executables are kept by :func:`executable`, an LRU cache of :data:`MAX_EXECUTABLES`
entries keyed by :class:`Signature` (the problem's static structure and the shapes and
dtypes of the traced arguments): a search that differs from an earlier one only in numbers
(config values, constraint numbers, multipliers, starts) runs the same executable. A jitted
function called from inside the callback would miss the calling thread's jit cache and
compile the model again; the AOT executable does not. :func:`evaluation_count` counts the
model evaluations the callbacks ran.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._common import unit_value_and_grad

__all__ = ["MAX_EXECUTABLES", "Signature", "callback_objective", "evaluation_count",
           "executable", "host_value_and_grad", "reset_evaluation_count"]

#: Compiled model executables kept (least recently used dropped first).
MAX_EXECUTABLES = 8

_EVALS = {"n": 0}


def evaluation_count() -> int:
    """Objective evaluations (value + gradient) run through the callback since the last
    :func:`reset_evaluation_count`, counted at run time."""
    return _EVALS["n"]


def reset_evaluation_count():
    _EVALS["n"] = 0


def _as_device(tree):
    """The host's numpy arguments as JAX arrays (as the callback's host function sees them)."""
    return jax.tree.map(lambda a: jnp.asarray(np.asarray(a)), tree)


class Signature:
    """Hashable key of a compiled model: the problem's static part (structure) and the
    shapes and dtypes of ``(w, args)``; it carries the arguments for lowering."""

    def __init__(self, static, w, args, structure=None):
        self.static, self.w, self.args = static, w, args
        # a.dtype, not np.result_type(a): numpy >= 2.4 deprecates reading a jax array's dtype
        types = tuple((np.shape(a), np.dtype(getattr(a, "dtype", type(a))))
                      for a in jax.tree_util.tree_leaves((w, args)))
        self.key = (structure or self.structure(static), types)

    @staticmethod
    def structure(static):
        """The hashable part of the key that depends on the problem's structure only."""
        leaves, treedef = jax.tree_util.tree_flatten(static)
        return tuple(leaves), treedef

    def __hash__(self):
        return hash(self.key)

    def __eq__(self, other):
        return isinstance(other, Signature) and self.key == other.key


@functools.lru_cache(maxsize=MAX_EXECUTABLES)
def executable(signature: Signature):
    """The AOT-compiled :func:`~ttpjax.design.search._common.unit_value_and_grad` for a
    signature (compiled on the first call, then cached): a function of (w, args, static)."""
    s = signature
    return unit_value_and_grad.compile(s.w, s.args, s.static)


def prepare(static, w, args):
    """Compile (or find) the executable the callback will use for these arguments."""
    w, args = _as_device((w, args))
    executable(Signature(static, w, args))


def host_value_and_grad(static):
    """Host function for the callback: (f, df/dw) as numpy from the compiled model."""

    structure = Signature.structure(static)

    def host(w, args):
        _EVALS["n"] += 1
        w, args = _as_device((w, args))
        (f, _), g = executable(Signature(static, w, args, structure))(w, args, static)
        return np.asarray(f, np.float64), np.asarray(g, np.float64)

    return host


def callback_objective(static):
    """(f, value_and_grad) of w, args, evaluated through ``jax.pure_callback``.

    A custom JVP supplies the exact gradient to solvers that linearise (optimistix); the
    value-and-gradient form serves jaxopt.
    """
    host = host_value_and_grad(static)

    def call(w, args):
        shapes = (jax.ShapeDtypeStruct((), jnp.float64), jax.ShapeDtypeStruct(w.shape, w.dtype))
        return jax.pure_callback(host, shapes, w, args, vmap_method="sequential")

    @jax.custom_jvp
    def f(w, args):
        return call(w, args)[0]

    @f.defjvp
    def f_jvp(primals, tangents):
        w, args = primals
        tw = tangents[0]
        v, g = call(w, args)
        return v, jnp.dot(g, tw)

    return f, call
