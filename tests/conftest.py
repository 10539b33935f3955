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
