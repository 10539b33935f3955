"""Vectorisable sin(pi x), cos(pi x), arccos against 80-bit long-double numpy (x86 libm);
Bessel J0, J1 against scipy.special."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import special

from ttpjax._elementary import BESSEL_SWITCH, arccos, bessel_j0, bessel_j1, cos_pi, sin_pi

LONG = np.longdouble
PI = LONG("3.14159265358979323846264338327950288")
EPS = np.finfo(float).eps

needs_long_double = pytest.mark.skipif(
    np.finfo(LONG).eps > 1e-18, reason="reference needs 80-bit long double (x86)"
)


def _args():
    rng = np.random.default_rng(0)
    quarters = np.arange(-8.0, 8.25, 0.25)  # zeros, extrema and the reduction's seams
    return np.concatenate([rng.uniform(-4.0, 4.0, 20000), quarters, [0.0, -0.0, 1e-300]])


@needs_long_double
def test_sin_cos_pi_within_two_ulp():
    x = _args()
    want_s, want_c = np.sin(PI * x.astype(LONG)), np.cos(PI * x.astype(LONG))
    got_s, got_c = (np.asarray(jax.jit(f)(x)) for f in (sin_pi, cos_pi))
    assert float(np.max(np.abs(got_s - want_s))) <= 2 * EPS
    assert float(np.max(np.abs(got_c - want_c))) <= 2 * EPS
    # exact where the value is exact
    q = np.arange(-8.0, 8.5, 0.5)
    np.testing.assert_array_equal(np.asarray(sin_pi(q))[::2], 0.0 * q[::2])
    np.testing.assert_array_equal(np.abs(np.asarray(cos_pi(q))[::2]), 1.0)


@needs_long_double
def test_sin_pi_relative_accuracy_near_zero_and_large_arguments():
    x = 10.0 ** np.random.default_rng(1).uniform(-12, 0, 5000)
    rel = np.asarray(sin_pi(x)) / np.sin(PI * x.astype(LONG)) - 1.0
    assert float(np.max(np.abs(rel))) <= 2 * EPS
    # the reduction is exact: at large x the error is that of the small remainder, while
    # jnp.sin(pi x) loses |x| ulps rounding pi x
    big = np.random.default_rng(2).uniform(1e3, 1e4, 2000)
    want = np.sin(PI * big.astype(LONG))
    assert float(np.max(np.abs(np.asarray(sin_pi(big)) - want))) < 1e-14
    assert float(np.max(np.abs(np.sin(np.pi * big) - want))) > 1e-13


@needs_long_double
def test_arccos_within_two_ulp_including_the_ends():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-1, 1, 20000), 1.0 - 10.0 ** rng.uniform(-16, -1, 3000),
                        -1.0 + 10.0 ** rng.uniform(-16, -1, 3000), [-1.0, -0.5, 0.0, 0.5]])
    want = np.arccos(x.astype(LONG))
    got = np.asarray(jax.jit(arccos)(x))
    assert float(np.max(np.abs(got - want) / want)) <= 2 * EPS
    assert float(arccos(1.0)) == 0.0 and float(arccos(-1.0)) == np.pi


def test_derivatives_are_exact_and_differentiable_again():
    x = jnp.asarray(np.random.default_rng(4).uniform(-3.0, 3.0, 200))
    d_sin = jax.vmap(jax.grad(sin_pi))(x)
    d2_cos = jax.vmap(jax.grad(jax.grad(cos_pi)))(x)
    np.testing.assert_allclose(d_sin, np.pi * np.cos(np.pi * x), rtol=0, atol=1e-14)
    np.testing.assert_allclose(d2_cos, -np.pi**2 * np.cos(np.pi * x), rtol=0, atol=1e-13)
    a = x / 3.5
    np.testing.assert_allclose(jax.vmap(jax.grad(arccos))(a), -1.0 / np.sqrt(1.0 - a**2),
                               rtol=1e-14)




@jax.jit
def _bessels(x):
    return bessel_j0(x), bessel_j1(x), bessel_j0(-x), bessel_j1(-x)


def test_bessel_j0_j1_against_scipy():
    # 0..60 densely (the series, the switch at 15 and the Hankel region), sparser to 2000
    x = np.concatenate([np.linspace(0.0, 60.0, 60001), np.linspace(60.0, 2000.0, 2001),
                        BESSEL_SWITCH * (1 + np.array([-1e-12, 0.0, 1e-12]))])
    j0, j1, j0_neg, j1_neg = (np.asarray(v) for v in _bessels(x))
    for got, want in ((j0, special.j0(x)), (j1, special.j1(x))):
        # the series' rounding below the switch (largest term ~3e5 times eps) and scipy's
        # own ~1e-16 bound the absolute error; relative 5e-9 away from the zeros
        assert float(np.max(np.abs(got - want))) < 5e-11
        away = np.abs(want) > 1e-2
        assert float(np.max(np.abs(got - want)[away] / np.abs(want[away]))) < 5e-9
    np.testing.assert_array_equal(j0_neg, j0)  # J0 even
    np.testing.assert_array_equal(j1_neg, -j1)  # J1 odd


@jax.jit
@jax.vmap
def _bessel_derivatives(x):
    return (jax.grad(bessel_j0)(x), jax.grad(bessel_j1)(x),
            jax.grad(jax.grad(bessel_j0))(x))


def test_bessel_derivatives_are_exact(debug_nans):
    x = np.concatenate([[0.0, 1e-6], np.linspace(0.01, 40.0, 400)])
    d_j0, d_j1, d2_j0 = _bessel_derivatives(jnp.asarray(x))
    np.testing.assert_allclose(d_j0, -special.j1(x), rtol=0, atol=5e-11)  # J0' = -J1
    np.testing.assert_allclose(d_j1, special.jvp(1, x), rtol=0, atol=5e-11)
    np.testing.assert_allclose(d2_j0, special.jvp(0, x, 2), rtol=0, atol=5e-11)
