"""Spectral integrals (Eqs 8.1, 8.17): the product of piecewise-linear spectra integrated
exactly by the JAX front ends (Gauss-Legendre points per interval), by the numpy twin in
ttpjax.spectra and by the reference (polynomial coefficients), against each other, against
rational arithmetic, and their gradient."""

from fractions import Fraction

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ttpjax import spectra as S
from ttpjax.imagers.reflective import spectral_integral
from ttpjax.reference import imagers_reflective as RR


def _grid(rng, n, start=0.4, stop=1.0):
    """A random strictly increasing wavelength grid (um) from start to stop, n nodes."""
    steps = rng.uniform(0.2, 1.0, n - 1)
    return start + (stop - start) * np.concatenate([[0.0], np.cumsum(steps) / steps.sum()])


_SPECTRAL = jax.jit(spectral_integral, static_argnums=0)


def _jax_integral(lam, *factors):
    return float(_SPECTRAL(tuple(float(x) for x in lam), *map(jnp.asarray, factors)))


def test_spectral_integral_matches_the_exact_reference():
    """JAX ``spectral_integral`` (Gauss-Legendre points per interval) equals the reference's
    independent exact integral (products of the per-interval linear polynomials, integrated
    analytically) to 1e-12 on random piecewise-linear spectra: 1-8 factors, grids of 2-121
    nodes, smooth and cutoff spectra; and the numpy twin ``spectra.piecewise_linear_integral``
    too. One factor is the trapezoid rule. Measured <= 1.0e-15 (run with -s)."""
    rng = np.random.default_rng(817)
    worst = 0.0
    for n in (2, 3, 7, 50, 121):
        for m in range(1, 9):
            lam = _grid(rng, n)
            factors = [rng.uniform(0.0, 1.0, n) * 10.0 ** rng.uniform(-9, 1) for _ in range(m)]
            cut = rng.integers(0, n)
            factors[0][cut:] = 0.0  # a cutoff: zero from a random node on
            if not np.any(factors[0]):
                factors[0][0] = 1.0
            ref = RR.spectral_integral(lam, *factors)
            for val in (_jax_integral(lam, *factors), S.piecewise_linear_integral(lam, *factors)):
                assert val == pytest.approx(ref, rel=1e-12), (n, m)
                worst = max(worst, abs(val / ref - 1.0))
            if m == 1:
                assert ref == pytest.approx(float(np.trapezoid(factors[0], lam)), rel=1e-13)
    # an Eq 8.17 integrand on the default grid (starlight, sharp GaAs red cutoff)
    lam = S.default_grid_um()
    eq817 = (S.illumination_per_fc("starlight", lam), S.clear_path_1km(lam),
             S.olive_paint(lam), S.gaas_gen3(lam), np.full(lam.shape, 0.8))
    val, ref = _jax_integral(lam, *eq817), RR.spectral_integral(lam, *eq817)
    assert val == pytest.approx(ref, rel=1e-12)
    worst = max(worst, abs(val / ref - 1.0))
    print(f"spectral_integral JAX vs reference: worst relative difference {worst:.1e}")


def test_spectral_integral_gradient_is_exact():
    """d/dy_i[k] of the integral is the integral with y_i replaced by the hat function of
    node k (it is linear in each factor): jax.grad equals that reference integral."""
    rng = np.random.default_rng(818)
    lam = _grid(rng, 30)
    factors = [rng.uniform(0.1, 1.0, lam.size) for _ in range(6)]
    lam_t = tuple(float(x) for x in lam)
    g = jax.grad(lambda y: spectral_integral(lam_t, *factors[:2], y, *factors[3:]))(
        jnp.asarray(factors[2]))
    hat = np.eye(lam.size)
    expect = [RR.spectral_integral(lam, *factors[:2], hat[k], *factors[3:])
              for k in range(lam.size)]
    np.testing.assert_allclose(np.asarray(g), expect, rtol=1e-12)


def _exact_polynomial_integral(coefs, a, b):
    """int_a^b prod_i (c_i0 + c_i1 l) dl in rational arithmetic (no rounding)."""
    prod = [Fraction(1)]
    for c0, c1 in coefs:
        c0, c1 = Fraction(c0), Fraction(c1)
        nxt = [Fraction(0)] * (len(prod) + 1)
        for j, c in enumerate(prod):
            nxt[j] += c * c0
            nxt[j + 1] += c * c1
        prod = nxt
    a, b = Fraction(a), Fraction(b)
    return float(sum(c * (b ** (j + 1) - a ** (j + 1)) / (j + 1) for j, c in enumerate(prod)))


@pytest.mark.parametrize("m", range(1, 9))
def test_spectral_integral_is_exact_for_degree_m_polynomials(m):
    """m linear factors a_i + b_i lambda: their product, a degree-m polynomial, integrated by
    both paths equals its exact integral (rational arithmetic) to 1e-13 relative, whatever
    the grid (each factor is exactly linear between the nodes). JAX uses n = m // 2 + 1
    Gauss points per interval (exact to degree 2n - 1 >= m); n - 1 points would not be:
    their error is > 1e-9 (measured >= 7e-7)."""
    rng = np.random.default_rng(800 + m)
    lam = _grid(rng, 4, 0.4, 1.0)
    # rising (root below the grid) or falling (root above it) factors, positive on the grid
    rising = rng.uniform(size=m) < 0.5
    roots = np.where(rising, rng.uniform(0.3, 0.39, m), rng.uniform(1.01, 1.1, m))
    coefs = [(-r, 1.0) if up else (r, -1.0) for r, up in zip(roots, rising)]
    exact = _exact_polynomial_integral(coefs, lam[0], lam[-1])
    factors = [c0 + c1 * lam for c0, c1 in coefs]
    assert _jax_integral(lam, *factors) == pytest.approx(exact, rel=1e-13)
    assert RR.spectral_integral(lam, *factors) == pytest.approx(exact, rel=1e-13)
    n = S.nodes_for_factors(m)
    assert 2 * n - 1 >= m and (n == 1 or 2 * (n - 1) - 1 < m)
    if n > 1:  # one node fewer: not exact for degree m
        t, w = S.gauss_legendre_unit(n - 1)
        h = np.diff(lam)
        x = lam[:-1, None] + h[:, None] * t[None, :]
        prod = np.prod([c0 + c1 * x for c0, c1 in coefs], axis=0)
        fewer = float(np.sum(h[:, None] * w[None, :] * prod))
        assert abs(fewer / exact - 1.0) > 1e-9
