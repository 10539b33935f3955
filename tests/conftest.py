"""Strict numerics for every test: float64, rank promotion raises, NaN debugging on demand."""

import jax
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")


@pytest.fixture
def debug_nans():
    """Turn on jax_debug_nans for a formula test (any NaN produced raises)."""
    jax.config.update("jax_debug_nans", True)
    try:
        yield
    finally:
        jax.config.update("jax_debug_nans", False)


@pytest.fixture
def tight_reference():
    """The reference quadrature at tight tolerances, so that its central differences are
    accurate to better than 1e-7 relative (default epsrel 1e-7 would give ~1e-3 noise with a
    1e-4 relative step)."""
    import ttpjax.reference.model as rm

    # at 1e-13 scipy's quad may report round-off ("reference quad" IntegrationWarning): the
    # integral is then at machine precision, which is what we want; the gradient tests
    # ignore that warning.
    saved = rm._EPSREL_METRIC, rm._EPSREL, rm._EPSABS_T
    rm._EPSREL_METRIC, rm._EPSREL, rm._EPSABS_T = 1e-13, 1e-13, 1e-18
    yield rm
    rm._EPSREL_METRIC, rm._EPSREL, rm._EPSABS_T = saved
