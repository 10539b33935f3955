"""Chunk and pad: evaluate a batch in chunks of one width, so one executable serves them all.

A batch of n rows is split into chunks of equal width; the last chunk is padded with the
batch's last row (a valid input, so the padding evaluates to finite values) and the
padding is dropped from the result. Every call then has the same shapes: one compile,
and at most one chunk alive on the device at a time.

* :func:`pad_rows` pads an array's leading axis to a multiple of a width (numpy or JAX);
* :func:`equal_width` is the width of the fewest equal chunks of at most a given width;
* :func:`map_chunks` runs a compiled function chunk by chunk from the host (numpy out);
* :func:`map_in_passes` maps a one-row function over the leading axis inside a trace, in
  vectorised passes (``jax.lax.map``).

No units: rows are whatever the caller batches (designs, ranges in km).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import _jax  # noqa: F401  (float64 on)

__all__ = ["equal_width", "map_chunks", "map_in_passes", "pad_rows"]


def pad_rows(x, width: int):
    """``x`` with its leading axis padded to a multiple of ``width`` by repeating its last row.

    Args:
        x: a numpy or JAX array with at least one row.
        width: the chunk width (>= 1).

    Returns:
        An array of the same kind, ``ceil(n / width) * width`` rows.
    """
    pad = -x.shape[0] % width
    if not pad:
        return x
    xp = np if isinstance(x, np.ndarray) else jnp
    return xp.concatenate([x, xp.repeat(x[-1:], pad, axis=0)])


def equal_width(n: int, max_width: int) -> int:
    """Width of the fewest chunks of at most ``max_width`` rows that cover ``n``, all one
    width (200 rows at most 64 wide: 4 chunks of 50, not 3 of 64 and a remainder of 8)."""
    chunks = -(-n // max_width)
    return -(-n // chunks)


def map_chunks(call, columns, width: int):
    """``call(*chunk)`` on chunks of ``width`` rows of the numpy ``columns`` (equal leading
    axes), the last padded (:func:`pad_rows`); the outputs (a pytree of arrays, leading
    axis the chunk) concatenated as numpy with the padding dropped.

    Args:
        call: a function of one chunk of each column (JAX arrays) -> a pytree of arrays.
        columns: numpy arrays with one common leading length n >= 1.
        width: rows per call.

    Returns:
        The pytree of numpy arrays with leading axis n.
    """
    n = columns[0].shape[0]
    padded = [pad_rows(np.asarray(c), width) for c in columns]
    out = []
    for i in range(0, padded[0].shape[0], width):
        res = call(*(jnp.asarray(c[i:i + width]) for c in padded))
        out.append(jax.tree.map(np.asarray, res))
    return jax.tree.map(lambda *parts: np.concatenate(parts)[:n], *out)


def map_in_passes(fn, xs, max_width: int):
    """``fn`` (one row -> a pytree) mapped over the leading axis of ``xs`` inside a trace, in
    passes of :func:`equal_width` rows vectorised together (``jax.lax.map`` with that
    ``batch_size``); the last pass padded, the padding dropped from the result."""
    n = xs.shape[0]
    width = equal_width(n, max_width)
    padded = pad_rows(xs, width)
    out = jax.lax.map(fn, padded, batch_size=width)
    return jax.tree.map(lambda y: y[:n], out) if padded.shape[0] != n else out
