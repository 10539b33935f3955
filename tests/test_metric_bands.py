"""Bands narrower than one grid interval in the TTP band integral (metric.band_eval).

Such a band ("dip") lies between two nodes above the target level, where the interval's
cubic interpolant of ln CTF_sys dips below it. Checked: the value against an analytic
integral (a parabola-shaped ln CTF_sys, which the cubic reproduces exactly) and against an
independent numpy/scipy quadrature of the interpolated curve, continuity and monotonicity as
the level rises from the interpolant's minimum into a normal band, derivatives against
central differences, the valley rule against the every-interval rule on curves with several
dips, and the numpy reference path on a physical system.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import erf

import ttpjax
from tests.test_metric import weighted_bands
from ttpjax import metric as M
from ttpjax.ctf import log_ctf_sys, system_curves
from ttpjax.grids import make_grid
from ttpjax.performance import as_system
from ttpjax.scenarios import load

GRID = ttpjax.default_grid()
S = np.asarray(GRID.s)
H = GRID.step
SMAG = 3.0


def _curve(name, grid=GRID):
    system = as_system(load(name).imager)
    c = system_curves(system, grid)
    return log_ctf_sys(c.log_eye_h, c.noise_h, c.gain, c.contrast_gain), c.magnification, system


def _parabola(k=120, t0=0.37, depth=math.log(0.02), curvature=0.5):
    """ln CTF_sys = depth + curvature (s - s0)^2 with s0 at t0 inside interval k."""
    s0 = S[k] + t0 * H
    return jnp.asarray(depth + curvature * (S - s0) ** 2), s0


def _parabola_ttp(level, s0, depth, curvature):
    """Analytic TTP and F_J of the parabola at ``level``: SMAG e^(level/2) times
    int exp(s - ln CTF/2) ds over |s - s0| < w, w = sqrt((level - depth)/curvature)."""
    w = math.sqrt((level - depth) / curvature)
    a = curvature / 2.0  # exp(s0 + tau - a tau^2), completed square about tau = 1/(2a)
    c = 1.0 / (2.0 * a)
    integral = (math.exp(s0 + 1.0 / (4.0 * a)) * 0.5 * math.sqrt(math.pi / a)
                * (erf(math.sqrt(a) * (w - c)) - erf(math.sqrt(a) * (-w - c))))
    return SMAG * math.exp(0.5 * (level - depth)) * integral, SMAG * math.exp(s0 + w)


def test_contrast_just_above_the_minimum_of_a_parabola_is_the_analytic_integral():
    """C = min CTF_sys (1 + 1e-6): a band ~0.02 of an interval wide, inside one interval."""
    depth, curvature = math.log(0.02), 0.5
    lnctf, s0 = _parabola(depth=depth, curvature=curvature)
    prep = M.band_prep(lnctf, GRID)
    assert float(lnctf.min()) > depth + 3e-4  # every node is above the levels
    for rel in (1e-6, 1e-4):
        level = depth + math.log1p(rel)
        want_ttp, want_fj = _parabola_ttp(level, s0, depth, curvature)
        for got in (M.band_eval(prep, level, SMAG, GRID),
                    M._band_eval_dense(prep, level, SMAG, GRID)):
            assert float(got[0]) > 0.0
            np.testing.assert_allclose(float(got[0]), want_ttp, rtol=1e-8)
            np.testing.assert_allclose(float(got[1]), want_fj, rtol=1e-12)


def _numpy_dip_ttp(lnctf, k, level, smag):
    """Independent TTP of the band inside interval k of the 4-node cubic interpolant of
    lnctf (numpy polynomial roots, scipy quad), with F_J."""
    cubic = np.polynomial.Polynomial.fit([-1.0, 0.0, 1.0, 2.0], np.asarray(lnctf[k - 1:k + 3]), 3,
                                         domain=[-1, 2], window=[-1, 2])
    crit = [r.real for r in cubic.deriv().roots() if abs(r.imag) < 1e-14 and 0 < r.real < 1]
    t_min = min(crit, key=cubic)
    roots = sorted(r.real for r in (cubic - level).roots() if abs(r.imag) < 1e-12)
    t_a = max(r for r in roots if r < t_min)
    t_b = min(r for r in roots if r > t_min)
    assert 0.0 < t_a < t_b < 1.0

    def integrand(t):
        return H * math.exp(S[k] + H * t + 0.5 * (level - cubic(t)))

    val = quad(integrand, t_a, t_b, epsabs=0.0, epsrel=1e-13)[0]
    return smag * val, smag * math.exp(S[k] + H * t_b), cubic(t_min)


@pytest.mark.slow
def test_contrast_just_above_the_interpolated_minimum_matches_a_numpy_quadrature():
    """On a real CTF_sys: the minimum of CTF_sys is the interpolant's, inside an interval,
    below every node; C = that minimum (1 + 1e-6) gives the small TTP of the quadrature."""
    lnctf, smag, _ = _curve("report-4.5")
    prep = M.band_prep(lnctf, GRID)
    k = int(np.argmin(np.asarray(M._interior_min(prep.coef)[1])))
    cubic_min = float(M._interior_min(prep.coef)[1][k])
    assert cubic_min < float(lnctf.min())
    for rel in (1e-6, 3e-5):  # the dip is 7e-5 deep
        level = cubic_min + math.log1p(rel)
        want_ttp, want_fj, p_min = _numpy_dip_ttp(lnctf, k, level, smag)
        np.testing.assert_allclose(cubic_min, p_min, rtol=1e-14)
        ttp, fj = M.band_eval(prep, level, smag, GRID)
        assert 0.0 < float(ttp) < 0.1
        np.testing.assert_allclose(float(ttp), want_ttp, rtol=1e-7)
        np.testing.assert_allclose(float(fj), want_fj, rtol=1e-12)


def _sweep(prep, levels, smag, rule):
    return jax.vmap(lambda lv: rule(prep, lv, smag, GRID))(jnp.asarray(levels))


@pytest.mark.slow
def test_ttp_rises_continuously_from_the_minimum_into_a_normal_band():
    """From the interpolant's minimum through the dip regime into a band that crosses grid
    nodes: TTP is 0 at and below the minimum, ~ sqrt(level - minimum) above it, increasing,
    and without a jump where the level crosses a node value."""
    lnctf, smag, _ = _curve("report-4.5")
    prep = M.band_prep(lnctf, GRID)
    p_min = float(jnp.min(M._interior_min(prep.coef)[1]))
    eps = np.array([1e-12, 1e-10, 1e-8])
    low = _sweep(prep, np.concatenate([[p_min - 1e-3, p_min], p_min + eps]), smag, M.band_eval)[0]
    assert float(low[0]) == 0.0 and float(low[1]) == 0.0
    ratio = np.asarray(low[2:]) / np.sqrt(eps)  # TTP / sqrt(level - p_min): a constant
    np.testing.assert_allclose(ratio, ratio[-1], rtol=1e-3)
    levels = p_min + np.geomspace(1e-9, 0.3, 400)
    ttp = np.asarray(_sweep(prep, levels, smag, M.band_eval)[0])
    assert np.all(np.diff(ttp) > 0.0)
    nodes = np.sort(np.asarray(lnctf))
    crossed = nodes[(nodes > levels[0]) & (nodes < levels[-1])][:6]
    assert crossed.size >= 4
    for node in crossed:  # no jump: the rise over +-d shrinks with d (a step would not)
        rise = [np.diff(np.asarray(_sweep(prep, [node - d, node + d], smag, M.band_eval)[0]))[0]
                for d in (1e-8, 1e-10)]
        assert 0.0 < rise[1] and 90.0 < rise[0] / rise[1] < 110.0


def _central(fun, x, h):
    """Fourth-order central difference (TTP ~ sqrt(level - p_min) curves strongly)."""
    return (8.0 * (fun(x + h) - fun(x - h)) - fun(x + 2 * h) + fun(x - 2 * h)) / (12.0 * h)


@pytest.mark.slow
def test_gradients_in_the_dip_regime_match_central_differences_and_are_finite():
    """d TTP / d ln C and d TTP / d(curve) against central differences in the dip regime and
    past the first node; exactly at the minimum and below it the gradients are finite (0)."""
    lnctf, smag, _ = _curve("report-4.5")
    p_min = float(jnp.min(M._interior_min(M.band_prep(lnctf, GRID).coef)[1]))
    wiggle = jnp.sin(jnp.arange(lnctf.size) / 7.0)

    def ttp(level, shift=0.0):
        return M.band_eval(M.band_prep(lnctf + shift * wiggle, GRID), level, smag, GRID)[0]

    d_level = jax.jit(jax.grad(ttp, argnums=0))
    d_curve = jax.jit(jax.grad(ttp, argnums=1))
    for dl in (1e-6, 1e-4, 0.02):
        level = p_min + dl
        h = dl * 1e-2
        np.testing.assert_allclose(float(d_level(level)), float(_central(ttp, level, h)),
                                   rtol=1e-5)
        fd = float(_central(lambda x: ttp(level, x), 0.0, h))
        np.testing.assert_allclose(float(d_curve(level, 0.0)), fd, rtol=1e-5)
    for level in (p_min, p_min - 1e-6, p_min - 1.0):
        assert float(ttp(level)) == 0.0
        assert np.isfinite(float(d_level(level))) and np.isfinite(float(d_curve(level, 0.0)))
    grad_curve = jax.grad(lambda c, lv: M.band_eval(M.band_prep(c, GRID), lv, smag, GRID)[0])
    for level in (p_min, p_min + 1e-6):
        assert np.all(np.isfinite(np.asarray(grad_curve(lnctf, level))))


def _dips(seed):
    """A random curve with several dips of nearly equal depth: a flat parabola plus a
    cosine of 2.5 to 4.5 intervals' period, random phase and amplitude."""
    rng = np.random.default_rng(seed)
    period = rng.uniform(2.5, 4.5) * H
    amp = rng.uniform(0.01, 0.1)
    lnctf = (math.log(0.01) + 2e-5 * (S - S[110]) ** 2
             + amp * np.cos(2.0 * math.pi * S / period + rng.uniform(0, 2 * math.pi)))
    return jnp.asarray(lnctf)


@pytest.mark.slow
def test_band_eval_equals_the_every_interval_rule_on_curves_with_several_dips():
    """Values and gradients (level, curve scale and offset, band limit) of band_eval against
    the every-interval rule, on random curves with several dips at once (many valleys) and
    on a single-band curve at levels below its nodes (a valley's dip piece)."""
    weights = jnp.arange(1.0, 41.0)

    def objective(x, curve, levels, dense):
        prep = M.band_prep(curve * x[0] + x[1], GRID)
        limit = SMAG * math.exp(S[140]) * x[3]
        return weighted_bands(prep, levels + x[2], SMAG, limit, weights, dense)

    grad = jax.jit(jax.grad(objective), static_argnums=3)
    x0 = jnp.asarray([1.0, 0.0, 0.0, 1.0])
    parabola, _ = _parabola()
    cases = [(_dips(seed), False) for seed in range(3)] + [(parabola, True)]
    for curve, single in cases:
        prep = M.band_prep(curve, GRID)
        p_min = M._interior_min(prep.coef)[1]
        lower = jnp.minimum(curve[:-1], curve[1:])
        is_dip = np.asarray(p_min < lower)
        # from below every dip to above the nodes of half of them (several at once)
        high = float(jnp.min(curve)) + 0.05 if single else float(jnp.median(lower[is_dip]))
        low = float(jnp.min(jnp.minimum(p_min, lower))) - 1e-4
        levels = (low + jnp.geomspace(1e-5, high - low, 40) if single  # several in the dip
                  else jnp.linspace(low, high, 40))
        assert bool(M._valley_count(curve, levels) == 1) is single
        assert is_dip.sum() >= (1 if single else 5)
        (ttp_d, fj_d), (ttp, fj) = (_sweep(prep, levels, SMAG, M._band_eval_dense),
                                    M.band_eval(prep, levels, SMAG, GRID))
        n_dips = jax.vmap(lambda lv: jnp.sum((curve[:-1] >= lv) & (curve[1:] >= lv)
                                             & (p_min < lv)))(levels)
        assert int(jnp.max(n_dips)) >= (1 if single else 3)
        # a dip's width t_b - t_a: rounding of t relatively larger on a narrow one
        np.testing.assert_allclose(ttp, ttp_d, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(fj, fj_d, rtol=1e-14, atol=0.0)
        want = grad(x0, curve, levels, True)
        assert np.all(np.abs(np.asarray(want)[:3]) > 0.0)
        np.testing.assert_allclose(grad(x0, curve, levels, False), want, rtol=1e-11)


@pytest.mark.slow
def test_a_band_inside_one_interval_matches_the_reference_path():
    """A physical system (report-4.5) whose CTF_sys dips just below the target contrast:
    the numpy reference (scan, exact minimum, brentq edges, adaptive quadrature) finds the
    same narrow band. On a 768-node grid (the interpolant's minimum within ~1e-9 of the
    exact one) the band is a third of an interval wide; TTP ~ sqrt(ln C - min ln CTF)
    doubles the relative error of the minimum's depth, hence 1e-3."""
    from ttpjax.reference.model import ReferenceSystem
    from ttpjax.system import system_spec

    grid = make_grid(768)
    lnctf, smag, system = _curve("report-4.5", grid)
    prep = M.band_prep(lnctf, grid)
    p_min = float(jnp.min(M._interior_min(prep.coef)[1]))
    level = p_min + 1e-5
    assert level < float(lnctf.min())
    ttp, fj = M.band_eval(prep, level, smag, grid)
    ref = ReferenceSystem(system_spec(system))
    bands = ref.bands("h", math.exp(level))
    assert len(bands) == 1 and math.log(bands[0][1] / bands[0][0]) < grid.step
    np.testing.assert_allclose(float(ttp), ref.ttp_h(math.exp(level)), rtol=1e-3)
    np.testing.assert_allclose(float(fj), bands[0][1], rtol=1e-6)
    # C = min CTF_sys (1 + 1e-6), each path at its own minimum (the reference's exact one
    # by bounded Brent on its CTF_sys; the interpolant's lies a few 1e-9 away, which would
    # be percents of the 1e-6): a small positive TTP with a finite derivative in ln C that
    # matches the reference's central difference
    from scipy.optimize import minimize_scalar

    def ref_lnctf(u):
        return ref._ln_ctf_scalar("h", math.exp(u), ref._kappa_eff(None), 1.0)

    u_lo, u_hi = math.log(bands[0][0]) - grid.step, math.log(bands[0][1]) + grid.step
    ref_min = minimize_scalar(ref_lnctf, bounds=(u_lo, u_hi), method="bounded",
                              options={"xatol": 1e-13 * abs(u_lo)}).fun
    ttp, d_ttp = jax.value_and_grad(lambda lv: M.band_eval(prep, lv, smag, grid)[0])(
        p_min + math.log1p(1e-6))
    level, h = ref_min + math.log1p(1e-6), 1e-8
    want = (ref.ttp_h(math.exp(level + h)) - ref.ttp_h(math.exp(level - h))) / (2.0 * h)
    assert 0.0 < float(ttp) < 1e-2 and np.isfinite(float(d_ttp))
    np.testing.assert_allclose(float(ttp), ref.ttp_h(math.exp(level)), rtol=1e-4)
    np.testing.assert_allclose(float(d_ttp), want, rtol=1e-4)


def test_band_edge_next_to_a_clipped_value_follows_the_rise_to_the_cutoff():
    """ln CTF_sys = q(s) - 1.5 ln(1 - xi/xi_c), the log-singular rise of a diffraction MTF
    to its cutoff xi_c (half an interval before a node), clipped at 700 beyond it: with the
    upper edge in the interval whose stencil reaches the clipped node (one-sided cubic), TTP
    and F_J against scipy quadrature and brentq on the exact curve."""
    from scipy.optimize import brentq

    j = 150
    s_c = S[j - 1] + 0.6 * H
    s0 = S[j] - 3.0

    def exact(s):
        x = math.exp(s - s_c)
        return 700.0 if x >= 1.0 else -5.0 + 0.5 * (s - s0) ** 2 - 1.5 * math.log1p(-x)

    lnctf = np.array([exact(s) for s in S])
    assert lnctf[j] == 700.0 and abs(lnctf[j - 1]) < M.CUBIC_SAFE
    prep = M.band_prep(jnp.asarray(lnctf), GRID)
    for level in np.linspace(lnctf[j - 2], lnctf[j - 1], 7)[1:-1]:
        lo = brentq(lambda s: exact(s) - level, s0 - 10.0, s0)
        hi = brentq(lambda s: exact(s) - level, s0, s_c - 1e-15)
        want = quad(lambda s: math.exp(s + 0.5 * (level - exact(s))), lo, hi, epsabs=0.0,
                    epsrel=1e-12, limit=200)[0]
        ttp, fj = M.band_eval(prep, float(level), SMAG, GRID)
        np.testing.assert_allclose(float(ttp), SMAG * want, rtol=1.5e-4)
        np.testing.assert_allclose(float(fj), SMAG * math.exp(hi), rtol=3e-3)
