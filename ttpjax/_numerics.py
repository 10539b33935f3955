"""Grad-safe elementary functions (double-``where`` pattern, STYLE habit 5).

Each returns finite values *and* finite gradients over the whole real line, so that
``jax_debug_nans`` stays quiet at zero frequency, beyond cutoffs and at band edges.
"""

import jax
import jax.numpy as jnp
import numpy as np

from . import _jax  # noqa: F401  (float64 on)
from ._elementary import sin_pi

TINY = 1e-300


def safe_sinc(x):
    """sinc(x) = sin(pi x)/(pi x), with the limit 1 at x = 0 (value and gradient)."""
    small = jnp.abs(x) < 1e-4
    xs = jnp.where(small, 1.0, x)
    series = 1.0 - (jnp.pi * x) ** 2 / 6.0 + (jnp.pi * x) ** 4 / 120.0
    return jnp.where(small, series, sin_pi(xs) / (jnp.pi * xs))


def safe_log(x, floor=TINY):
    """log(max(x, floor)) with zero gradient below the floor."""
    ok = x > floor
    return jnp.where(ok, jnp.log(jnp.where(ok, x, 1.0)), jnp.log(floor))


def safe_sqrt(x):
    """sqrt(max(x, 0)) with zero gradient at and below zero."""
    ok = x > 0.0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, 1.0)), 0.0)


def safe_pow(x, p):
    """max(x, 0)**p for p > 0, with finite gradient at x = 0."""
    ok = x > 0.0
    return jnp.where(ok, jnp.where(ok, x, 1.0) ** p, 0.0)


def first_argmax(x):
    """Index of the first maximum of a 1-D array (as ``jnp.argmax`` for NaN-free x).

    A max and then a min over the indices that attain it: two plain reductions, which XLA
    CPU vectorises, where argmax is one variadic (value, index) reduction that it does not.
    """
    n = x.shape[-1]
    return jnp.min(jnp.where(x == jnp.max(x), jnp.arange(n), n))


def safe_div(num, den, fallback=0.0):
    """num/den where den != 0, else ``fallback`` (finite gradients either way)."""
    ok = den != 0.0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), fallback)


#: Rows per identity product in :func:`materialise_rows` (its cost grows as rows^2).
MATERIALISE_GROUP = 4


def materialise_rows(*rows):
    """The 1-D arrays ``rows``, each computed once (see :func:`materialise`).

    Shorter rows are zero-padded to the longest, stacked in groups of up to
    MATERIALISE_GROUP, passed through identity products and sliced back: an expensive
    elementwise result (a chain of MTFs) that feeds several consumers is then not
    recomputed in each. The derivative is the identity on each row (no padded
    cotangents in reverse mode).
    """
    return _materialise_rows(tuple(rows))


@jax.custom_jvp
def _materialise_rows(rows):
    size = max(r.shape[0] for r in rows)
    # groups of near-equal size (5 rows: 3 + 2, not 4 + 1)
    n_groups = -(-len(rows) // MATERIALISE_GROUP)
    bounds = [len(rows) * g // n_groups for g in range(n_groups + 1)]
    out = []
    for start, stop in zip(bounds[:-1], bounds[1:]):
        group = rows[start:stop]
        block = materialise(jnp.stack([jnp.pad(r, (0, size - r.shape[0])) for r in group]))
        out += [block[i, : r.shape[0]] for i, r in enumerate(group)]
    return tuple(out)


@_materialise_rows.defjvp
def _materialise_rows_jvp(primals, tangents):
    return _materialise_rows(primals[0]), tangents[0]


def as_float(x):
    """Leaf converter of the model's modules: ``x`` as a float array (float64 under x64).

    A value that is not a JAX tracer stays concrete even while a jit is being traced (it is
    converted at compile time), so that static checks such as ``MTF.is_identity`` can read
    it; a tracer (a swept or differentiated value) is converted as usual.
    """
    if isinstance(x, jax.core.Tracer):
        return jnp.asarray(x, float)
    with jax.ensure_compile_time_eval():
        return jnp.asarray(x, float)


def concrete(x):
    """numpy float copy of a concrete value, or None for a JAX tracer (or non-numeric).

    Validators use it to check user-given numbers while letting jit/grad/vmap through.
    """
    if x is None or isinstance(x, jax.core.Tracer):
        return None
    try:
        return np.asarray(x, dtype=float)
    except Exception:  # noqa: BLE001 - placeholders inside jax transformations
        return None


@jax.custom_jvp
def materialise(x):
    """x, through an identity matrix product along its (short) first axis: a no-op in value.

    A dot is a fusion boundary on XLA CPU. Without one, an elementwise chain whose result
    feeds several slices or a concatenation (tables, shifted copies) is fused into each
    consumer and recomputed there; measured 2.5x slower in a full pipeline.
    ``jax.lax.optimization_barrier`` does not stop that fusion. The derivative is the
    identity (custom JVP), so reverse mode does not pay for transposed products.
    """
    x = jnp.asarray(x)
    if x.shape[0] > 16:
        raise ValueError(f"materialise: a {x.shape[0]}-row identity product is not cheap")
    if x.shape[0] == 1:  # XLA removes a 1 x 1 identity product: use two rows
        return materialise(jnp.concatenate([x, jnp.zeros_like(x)]))[:1]
    return jnp.tensordot(jnp.eye(x.shape[0], dtype=x.dtype), x, axes=1)


@materialise.defjvp
def _materialise_jvp(primals, tangents):
    return materialise(primals[0]), tangents[0]
