"""Analytic limits, smoothness and compile behaviour of the JAX core."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax
from ttpjax.mtf import Detector, Gaussian

GRID = ttpjax.default_grid()
TARGET = ttpjax.Target(size_m=3.0, contrast=0.2)
TASK = ttpjax.Task(v50=20.0)
ATM = ttpjax.Atmosphere.from_transmission(0.85, 3.0)


def _imager(**changes):
    im = ttpjax.report_4_5_imager(sampled=True)
    for name, value in changes.items():
        im = eqx.tree_at(lambda m, n=name: getattr(m, n), im, jnp.asarray(value, float))
    return im


def test_noise_free_limit_is_eye_over_mtf():
    curves = ttpjax.system_curves(_imager(noise_psd=0.0).system(), GRID)
    h, v = ttpjax.ctf_sys(curves)
    ok = np.asarray(curves.mtf_h) > 1e-6
    want = np.asarray(curves.ctf_eye / curves.mtf_h)
    # Same formula term by term: only rounding separates them.
    np.testing.assert_allclose(np.asarray(h)[ok], want[ok], rtol=1e-12)


def test_infinite_contrast_gain_removes_only_eye_term():
    curves = ttpjax.system_curves(_imager().system(), GRID)
    h_inf, _ = ttpjax.ctf_sys(curves, kappa=1e12)
    sensor = np.asarray(curves.ctf_eye / curves.mtf_h * np.sqrt(curves.noise_h))
    ok = np.asarray(curves.mtf_h) > 1e-6
    np.testing.assert_allclose(np.asarray(h_inf)[ok], sensor[ok], rtol=1e-10)
    h1, _ = ttpjax.ctf_sys(curves, kappa=1.0)
    assert np.all(np.asarray(h1)[ok] > np.asarray(h_inf)[ok])


def test_glare_raises_ctf_by_display_modulation():
    c0 = ttpjax.system_curves(_imager().system(), GRID)
    c1 = ttpjax.system_curves(_imager(glare_fL=1.0).system(), GRID)
    h0, h1 = np.asarray(ttpjax.ctf_sys(c0)[0]), np.asarray(ttpjax.ctf_sys(c1)[0])
    visible = h1 < 1e100  # away from the e^700 clip of invisible frequencies
    np.testing.assert_allclose(h1[visible] / h0[visible], (5.0 + 1.0) / (5.0 - 1.0), rtol=1e-12)


def test_ttp_and_probability_fall_with_range():
    r = jnp.geomspace(0.2, 20.0, 40)
    perf = ttpjax.evaluate(_imager(), TARGET, TASK, r, atmosphere=ATM)
    assert np.all(np.diff(np.asarray(perf.ttp)) < 0)
    assert np.all(np.diff(np.asarray(perf.probability)) < 0)
    assert np.all((np.asarray(perf.probability) >= 0) & (np.asarray(perf.probability) <= 1))


def _p_of(params, range_km):
    lum, smag, psd, contrast = params
    im = eqx.tree_at(
        lambda m: (m.luminance_fL, m.magnification, m.noise_psd), _imager(), (lum, smag, psd)
    )
    return ttpjax.probability(im, ttpjax.Target(3.0, contrast), TASK, range_km[None],
                              atmosphere=ATM)[0]


_value_and_grad_p = jax.jit(jax.value_and_grad(_p_of))  # one compile for all cases below


def test_no_band_gives_zero_and_finite_gradient():
    # Contrast far below the CTF everywhere: TTP = 0, P = 0, gradients finite.
    val, grad = _value_and_grad_p(jnp.array([5.0, 10.0, 0.0054**2, 1e-6]), jnp.asarray(2.0))
    assert float(val) == 0.0
    assert np.all(np.isfinite(np.asarray(grad)))


@pytest.mark.parametrize("range_km", [0.05, 1.0, 3.0, 30.0])  # P near 1, middle, near 0
def test_gradients_finite_everywhere(range_km):
    x = jnp.array([5.0, 10.0, 0.0054**2, 0.2])
    val, grad = _value_and_grad_p(x, jnp.asarray(range_km))
    assert np.isfinite(float(val)) and np.all(np.isfinite(np.asarray(grad)))


def test_diffraction_and_detector_chain_is_finite_beyond_cutoff(debug_nans):
    # Optics cutoff inside the grid: MTF exactly 0 beyond it must not give NaN or inf.
    from ttpjax.mtf import Diffraction

    im = eqx.tree_at(lambda m: m.h_pre, _imager(), (Diffraction(4.0, 20.0), Detector(0.067)))

    def p(lum):
        return ttpjax.probability(eqx.tree_at(lambda m: m.luminance_fL, im, lum), TARGET, TASK,
                                  jnp.array([1.0]))[0]

    assert np.isfinite(float(jax.grad(p)(5.0)))


def test_range_at_probability_is_root_and_differentiable():
    r50, ok = ttpjax.range_at_probability(_imager(), TARGET, TASK, 0.5, atmosphere=ATM)
    assert bool(ok)
    p = ttpjax.probability(_imager(), TARGET, TASK, jnp.array([float(r50)]), atmosphere=ATM)
    assert float(p[0]) == pytest.approx(0.5, abs=1e-10)

    def f(lum):
        return ttpjax.range_at_probability(_imager(luminance_fL=lum), TARGET, TASK, 0.5,
                                           atmosphere=ATM)[0]

    h = 1e-4
    fd = (f(5.0 + h) - f(5.0 - h)) / (2 * h)
    # Implicit-function derivative vs central difference of the same function.
    assert float(jax.grad(f)(5.0)) == pytest.approx(float(fd), rel=1e-5)


def test_ttp_is_smooth_in_parameters_no_staircase():
    # A staircase (grid-snapped band edge) would make the finite difference jump with h.
    def ttp(lum):
        return ttpjax.evaluate(_imager(luminance_fL=lum), TARGET, TASK, jnp.array([1.0])).ttp[0]

    g = float(jax.grad(ttp)(5.0))
    for h in (1e-3, 1e-5):
        fd = float((ttp(5.0 + h) - ttp(5.0 - h)) / (2 * h))
        assert fd == pytest.approx(g, rel=1e-4)


def test_boost_gain_one_is_identity_and_peak_normalised():
    from ttpjax.mtf import Boost

    pitch = 1 / 15
    base = _imager()
    boosted = eqx.tree_at(lambda m: (m.h_post, m.v_post), base,
                          ((Gaussian.from_coefficient(0.035), Boost(1.0, pitch)),) * 2)
    c0 = ttpjax.system_curves(base.system(), GRID)
    c1 = ttpjax.system_curves(boosted.system(), GRID)
    np.testing.assert_allclose(np.asarray(ttpjax.ctf_sys(c1)[0]), np.asarray(ttpjax.ctf_sys(c0)[0]),
                               rtol=1e-12)
    strong = eqx.tree_at(lambda m: (m.h_post, m.v_post), base,
                         ((Gaussian.from_coefficient(0.035), Boost(8.0, pitch)),) * 2)
    cs = ttpjax.system_curves(strong.system(), GRID)
    peak_h = float(jnp.max(jnp.abs(cs.mtf_h)))
    assert peak_h > 1.0
    assert float(cs.gain) == pytest.approx(1.0 / peak_h**2, rel=1e-3)  # 2-D peak p_H p_V


def test_band_limit_cuts_ttp():
    r = jnp.array([1.0])
    full = ttpjax.evaluate(_imager(), TARGET, TASK, r)
    cut = ttpjax.evaluate(_imager(), TARGET, TASK, r, band_limit_h=3.0, band_limit_v=3.0)
    assert float(cut.ttp[0]) < float(full.ttp[0])
    assert float(cut.n_johnson[0]) == pytest.approx(3.0 * 3.0 / 1.0, rel=1e-12)


def test_vmap_sweep_of_1000_designs_compiles_once():
    traces = []

    def one(lum, psd):
        traces.append(1)
        im = eqx.tree_at(lambda m: (m.luminance_fL, m.noise_psd), _imager(), (lum, psd))
        return ttpjax.probability(im, TARGET, TASK, jnp.array([1.0, 2.0]))

    sweep = jax.jit(jax.vmap(one))
    rng = np.random.default_rng(0)
    for _ in range(2):
        lum = jnp.asarray(rng.uniform(1.0, 10.0, 1000))
        psd = jnp.asarray(rng.uniform(1e-6, 1e-4, 1000))
        out = sweep(lum, psd)
        assert out.shape == (1000, 2) and np.all(np.isfinite(np.asarray(out)))
    assert len(traces) == 1


def test_bad_ranges_rejected():
    for bad in ([0.0], [-1.0], [np.nan], []):
        with pytest.raises(ValueError, match="range_km"):
            ttpjax.evaluate(_imager(), TARGET, TASK, bad)
