"""Properties of the TTP band integral (metric.band_prep / band_eval) on real CTF_sys curves.

Its values are checked against the adaptive-quadrature reference in test_parity; here:
exact zero without a band, continuity when the target level crosses a node value, the
band limit, and the derivative with respect to the curve against central differences.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax
from ttpjax import metric as M
from ttpjax.ctf import log_ctf_sys, system_curves
from ttpjax.performance import as_system
from ttpjax.scenarios import load

GRID = ttpjax.default_grid()


def _curve(name, overrides=None):
    curves = system_curves(as_system(load(name, overrides).imager), GRID)
    lnctf = log_ctf_sys(curves.log_eye_h, curves.noise_h, curves.gain, curves.contrast_gain)
    return lnctf, curves.magnification


def weighted_bands(prep, levels, magnification, limit, weights, dense):
    """sum w TTP + sum sqrt(w) F_J at ``levels``, by band_eval or (``dense``) the
    every-interval rule level by level: one scalar whose gradient tests both outputs."""
    if dense:
        ttp, fj = jax.vmap(lambda lv: M._band_eval_dense(prep, lv, magnification, GRID,
                                                         limit))(levels)
    else:
        ttp, fj = M.band_eval(prep, levels, magnification, GRID, limit)
    return jnp.sum(weights * ttp) + jnp.sum(jnp.sqrt(weights) * fj)


def test_no_band_is_exactly_zero_and_ttp_is_continuous_across_nodes():
    lnctf, smag = _curve("report-4.5")
    prep = M.band_prep(lnctf, GRID)
    ttp, f_j = M.band_eval(prep, float(lnctf.min()) - 0.1, smag, GRID)
    assert float(ttp) == 0.0 and float(f_j) == 0.0
    for offset in (5, 20, -15):  # a level crossing a node value: no jump
        node = float(lnctf[jnp.argmin(lnctf) + offset])
        below, above = (M.band_eval(prep, node + d, smag, GRID)[0] for d in (-1e-9, 1e-9))
        assert 0.0 <= float(above - below) < 1e-6 * float(above)


def test_band_limit_cuts_the_band_and_is_continuous():
    lnctf, smag = _curve("exp25-mwir")
    prep = M.band_prep(lnctf, GRID)
    level = float(lnctf.min()) + 3.0
    full, f_j = M.band_eval(prep, level, smag, GRID)
    limits = float(f_j) * np.array([0.3, 0.6, 0.9, 1.5])
    cut = [float(M.band_eval(prep, level, smag, GRID, lim)[0]) for lim in limits]
    assert np.all(np.diff(cut) > 0.0) and cut[-1] == float(full)  # above F_J: no cut
    node = float(smag * np.exp(GRID.s[int(jnp.argmin(lnctf)) + 10]))  # limit on a node
    a, b = (float(M.band_eval(prep, level, smag, GRID, node * (1 + d))[0]) for d in (-1e-9, 1e-9))
    assert abs(b - a) < 1e-6 * b


@pytest.mark.slow
def test_gradient_with_respect_to_the_curve_matches_finite_differences():
    lnctf, smag = _curve("exp25-mwir")
    level = float(lnctf.min()) + 2.0
    wiggle = jnp.sin(jnp.arange(lnctf.size) / 7.0)

    def ttp(shift):
        return M.band_eval(M.band_prep(lnctf + shift * wiggle, GRID), level, smag, GRID)[0]

    g = float(jax.grad(ttp)(0.0))
    h = 1e-5
    fd = float((ttp(h) - ttp(-h)) / (2 * h))
    assert np.isfinite(g) and abs(g - fd) <= 1e-6 * abs(fd)


# --- the fast band evaluation equals the every-interval rule -------------------------

LEVELS = jnp.log(jnp.geomspace(0.003, 0.9, 40))


def _wiggly(lnctf):
    """A curve with several dips below the levels (several separate bands)."""
    return lnctf + 1.5 * jnp.sin(6.0 * jnp.asarray(GRID.s))


def _bumped(lnctf, where):
    """The curve with a bump (a Gaussian in s, 2.5 high) at each fraction ``where`` of the
    stretch in band at the highest level: it splits that band in two at the levels below
    the bump's top, and the bands join above it."""
    s = jnp.asarray(GRID.s)
    in_band = np.asarray(s)[np.asarray(lnctf < LEVELS[-1])]
    lo, hi = in_band[0], in_band[-1]
    return lnctf + sum(2.5 * jnp.exp(-((s - (lo + f * (hi - lo))) / 0.15) ** 2) for f in where)


def _bands_at(curve, level):
    """How many separate runs of nodes lie below ``level``."""
    below = np.asarray(curve < level).astype(int)
    return int(np.sum(np.diff(np.concatenate([[0], below])) == 1))


def _valleys(curve, levels):
    """Valleys of the curve with the nodes above max(levels) + 1 flattened, counted in
    numpy: one more than the strict maxima of its values with repeats dropped."""
    c = np.minimum(np.asarray(curve), float(np.max(levels)) + 1.0)
    c = c[np.concatenate([[True], np.diff(c) != 0.0])]
    return 1 + int(np.sum((c[1:-1] > c[:-2]) & (c[1:-1] > c[2:])))


def _valley_curves():
    """(curve, valleys, or None for many): one band; two and three valleys, each with as
    many separate bands at some of LEVELS (bumps on a single band, and exp25-mwir at a 45
    um pitch: its detector MTF's zero inside the band); and a curve of many valleys."""
    lnctf, _ = _curve("lwir-staring")
    return [(lnctf, 1), (_bumped(lnctf, [0.5]), 2), (_bumped(lnctf, [0.6, 0.8]), 3),
            (_curve("exp25-mwir", ["imager.pitch_um=45"])[0], 2), (_wiggly(lnctf), None)]


def _both(prep, levels, smag, limit):
    dense = jax.vmap(lambda lv: M._band_eval_dense(prep, lv, smag, GRID, limit))(levels)
    return dense, M.band_eval(prep, levels, smag, GRID, limit)


def test_band_eval_equals_the_every_interval_rule_single_and_several_bands():
    """band_eval integrates only the cut intervals of each valley of the curve (O(log n)
    per valley and level); the result must be the every-interval rule's, to rounding, on
    one to many valleys, with no band limit, a limit inside an interval and a limit on a
    node."""
    _, smag = _curve("lwir-staring")
    node_limit = float(smag * np.exp(GRID.s[120]))
    for curve, valleys in _valley_curves():
        prep = M.band_prep(curve, GRID)
        assert int(M._valley_count(curve, LEVELS)) == _valleys(curve, LEVELS)
        if valleys is None:
            assert _valleys(curve, LEVELS) > 3
        else:
            assert _valleys(curve, LEVELS) == valleys
            assert max(_bands_at(curve, lv) for lv in np.asarray(LEVELS)) == valleys
        for limit in (None, 0.05, 0.5, node_limit):
            (ttp_d, fj_d), (ttp, fj) = _both(prep, LEVELS, smag, limit)
            assert jnp.all(ttp_d > 0.0) | (limit is not None)
            np.testing.assert_allclose(ttp, ttp_d, rtol=1e-14, atol=0.0)
            np.testing.assert_allclose(fj, fj_d, rtol=1e-14, atol=0.0)


@pytest.mark.slow
def test_band_eval_batch_mixing_single_and_several_bands():
    """A vmapped batch runs as many valleys as its curve with the most (a curve with fewer
    adds empty ones); every curve's result is still its own every-interval value."""
    lnctf, smag = _curve("report-4.5")
    curves = jnp.stack([lnctf, _wiggly(lnctf), lnctf + 0.3])
    preps = jax.vmap(lambda c: M.band_prep(c, GRID))(curves)
    ttp, fj = jax.vmap(lambda p: M.band_eval(p, LEVELS, smag, GRID))(preps)
    for i in range(curves.shape[0]):
        prep = jax.tree.map(lambda x: x[i], preps)
        ttp_d, fj_d = _both(prep, LEVELS, smag, None)[0]
        np.testing.assert_allclose(ttp[i], ttp_d, rtol=1e-14)
        np.testing.assert_allclose(fj[i], fj_d, rtol=1e-14)


@pytest.mark.slow
def test_band_eval_gradient_equals_the_every_interval_rule():
    """The custom JVP (local derivatives of the cut pieces) against autodiff of the
    every-interval rule, reverse and forward mode, for a curve scale/offset, the levels,
    the magnification and the band limit, on a single band and on two, three and many
    valleys (the curve is traced, so one compiled function covers them all)."""
    lnctf, smag = _curve("report-4.5")
    weights = jnp.arange(1.0, LEVELS.size + 1.0)

    def objective(x, curve, dense):
        prep = M.band_prep(curve * x[0] + x[1], GRID)
        return weighted_bands(prep, LEVELS + x[2], smag * x[3], 0.5 * x[4], weights, dense)

    x0 = jnp.asarray([1.0, 0.01, 0.02, 1.0, 1.0])
    want, got = (jax.jit(jax.grad(objective), static_argnums=2) for _ in range(2))
    fwd = jax.jit(jax.jacfwd(objective), static_argnums=2)
    for curve in [lnctf] + [c for c, _ in _valley_curves()[1:]]:
        w = want(x0, curve, True)
        assert np.all(np.abs(np.asarray(w)) > 0.0)
        np.testing.assert_allclose(got(x0, curve, False), w, rtol=1e-12)
        np.testing.assert_allclose(fwd(x0, curve, False), w, rtol=1e-12)
