"""CTF_sys (Eq 4.12) in its limits: no noise, infinite contrast gain, glare, a boost of gain
one and a normalised boost peak; finite at zero frequency and beyond the optics cutoff, and
continuous where a band edge falls on a grid node."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax
from tests.test_performance import GRID, _imager
from ttpjax.mtf import Detector, Diffraction, Gaussian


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


def test_zero_frequency_and_beyond_cutoff_are_finite(debug_nans):
    im = eqx.tree_at(lambda m: m.h_pre, _imager(), (Diffraction(4.0, 40.0), Detector(0.067)))
    f = jnp.asarray([0.0, 1e-9, 5.0, 10.0, 10.0 + 1e-9, 50.0, 1e4])  # cutoff at 10 cy/mrad
    curves = ttpjax.system_curves(im.system(), ttpjax.default_grid(), f)
    h, _ = ttpjax.ctf_sys(curves)
    assert np.all(np.isfinite(np.asarray(h))) and np.all(np.asarray(h) > 0)
    assert float(curves.mtf_h[-1]) == 0.0 and float(h[-1]) > 1e100  # invisible, not inf


@pytest.mark.slow
def test_crossing_exactly_on_a_grid_node_is_continuous():
    grid = ttpjax.default_grid()
    curves = ttpjax.system_curves(_imager().system(), grid)
    h, _ = ttpjax.ctf_sys(curves)
    k = int(np.argmin(np.abs(np.asarray(curves.frequency) - 6.0)))
    c_node = float(h[k])  # the upper band edge falls exactly on node k

    def ttp(c):
        return ttpjax.evaluate(_imager(), ttpjax.Target(3.0, c), ttpjax.Task(20.0),
                               jnp.array([1.0])).ttp[0]

    values = [float(ttp(c_node * (1 + e))) for e in (-1e-9, 0.0, 1e-9)]
    assert max(values) - min(values) < 1e-7 * values[1]
    assert np.isfinite(float(jax.grad(ttp)(c_node)))
