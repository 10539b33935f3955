"""Strict numerics for every test: float64, rank promotion raises, NaN debugging on demand.

One run shares one JAX compilation cache, in a temporary directory made for that run and
removed after it: a model that several test files (or both xdist workers) compile is
compiled once, and no run reads what an earlier run compiled.
"""

import gc
import os
import shutil
import tempfile

import jax
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

_CACHE_ENV = "TTPJAX_TEST_COMPILATION_CACHE"


def pytest_configure(config):
    if not hasattr(config, "workerinput"):  # the controlling process: the workers inherit
        os.environ[_CACHE_ENV] = tempfile.mkdtemp(prefix="ttpjax-test-xla-")
        config._ttpjax_cache = os.environ[_CACHE_ENV]
    jax.config.update("jax_compilation_cache_dir", os.environ[_CACHE_ENV])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def pytest_unconfigure(config):
    cache = getattr(config, "_ttpjax_cache", None)
    if cache is not None:
        shutil.rmtree(cache, ignore_errors=True)
        os.environ.pop(_CACHE_ENV, None)


#: JAX keeps every executable it has compiled, each code object in three memory maps, and
#: Linux allows a process 65530 maps by default (vm.max_map_count): a long test process
#: (an xdist worker of the slow suite) reaches that, and XLA then aborts the process when
#: a compile or a cache write cannot map memory. Past this many maps, the executables of
#: a finished test module are dropped (``jax.clear_caches``).
MAX_MEMORY_MAPS = 20_000


def _memory_maps():
    """How many memory maps this process has (0 where /proc is not there)."""
    try:
        with open("/proc/self/maps") as maps:
            return sum(1 for _ in maps)
    except OSError:
        return 0


@pytest.fixture(autouse=True, scope="module")
def bounded_memory_maps():
    """Drop JAX's compiled executables after a test module when the process has more than
    MAX_MEMORY_MAPS memory maps."""
    yield
    if _memory_maps() > MAX_MEMORY_MAPS:
        jax.clear_caches()
        gc.collect()


def _jax_flag(name, value):
    """Set a JAX config flag for one test, then put it back."""
    saved = getattr(jax.config, name)
    jax.config.update(name, value)
    try:
        yield
    finally:
        jax.config.update(name, saved)


@pytest.fixture
def no_compilation_cache():
    """The run's compilation cache off (no reads, no writes), for a test that asserts that
    something compiles or whose executables are not to be stored. JAX decides once per
    process whether it uses the cache, so the decision is reset on both sides of the flag."""
    from jax.experimental.compilation_cache import compilation_cache

    compilation_cache.reset_cache()
    try:
        yield from _jax_flag("jax_enable_compilation_cache", False)
    finally:
        compilation_cache.reset_cache()


@pytest.fixture
def debug_nans():
    """Turn on jax_debug_nans for a formula test (any NaN produced raises)."""
    yield from _jax_flag("jax_debug_nans", True)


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
