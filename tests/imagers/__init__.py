"""Tests of the imager front ends, and the checks they share."""

import jax
import numpy as np
import pytest


def check_gradient_against_central_differences(f, x0, *, rel=1e-5, abs=0.0, step=1e-5):
    """jax.value_and_grad of the scalar f at x0 is finite and equals central differences
    of the jitted f with a relative step ``step`` in each component; returns the gradient."""
    val, g = jax.jit(jax.value_and_grad(f))(x0)
    assert np.isfinite(float(val)) and np.all(np.isfinite(np.asarray(g)))
    fj = jax.jit(f)
    for i in range(x0.shape[0]):
        h = step * float(x0[i])
        fd = (float(fj(x0.at[i].add(h))) - float(fj(x0.at[i].add(-h)))) / (2 * h)
        assert float(g[i]) == pytest.approx(fd, rel=rel, abs=abs), i
    return np.asarray(g)
