"""Lab figures (ttpjax.lab): bar-pattern amplitudes against closed forms, MRC and MRT
against the core's CTF_sys, and the thermal MRT's scaling with detector noise."""

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.integrate import quad  # noqa: E402
from scipy.special import ndtr  # noqa: E402

import ttpjax  # noqa: E402
from ttpjax import lab  # noqa: E402
from ttpjax.display import Display  # noqa: E402
from ttpjax.grids import default_grid  # noqa: E402
from ttpjax.imagers.thermal import staring_imager  # noqa: E402
from ttpjax.mtf import Gaussian  # noqa: E402
from ttpjax.reference.eye import eye_mtf  # noqa: E402
from ttpjax.system import NoiseSource, Observer, System  # noqa: E402

SIGMA = 0.1  # mrad
GRID = default_grid()


@eqx.filter_jit
def _curves(system, xi):
    return ttpjax.system_curves(system, GRID, frequency=xi)
XI = np.array([0.05, 0.3, 1.0, 2.0, 3.0])


def _gauss_system(density=1e-6, sigma_v=SIGMA):
    g, gv = Gaussian(SIGMA), Gaussian(sigma_v)
    return System((g,), (), (gv,), (), (NoiseSource(density, (), ()),), 5.0, 3.0,
                  Observer(10.0))


def _blurred_bars(x0, width, centres):
    """Gaussian-blurred unit bars of width W at the centres, evaluated at x0 (closed form)."""
    return sum(ndtr((x0 - c + width / 2) / SIGMA) - ndtr((x0 - c - width / 2) / SIGMA)
               for c in centres)


def test_bar_amplitudes_match_gaussian_closed_form():
    w = 0.5 / XI
    d3, _ = lab.bar_modulation(_gauss_system(), XI, 3)
    exact3 = [_blurred_bars(0, x, [0, -2 * x, 2 * x]) - _blurred_bars(x, x, [0, -2 * x, 2 * x])
              for x in w]
    np.testing.assert_allclose(np.asarray(d3), exact3, rtol=1e-6, atol=1e-9)
    d4, _ = lab.bar_modulation(_gauss_system(), XI, 4)
    c4 = lambda x: [-3 * x, -x, x, 3 * x]  # noqa: E731
    exact4 = [_blurred_bars(x, x, c4(x)) - _blurred_bars(2 * x, x, c4(x)) for x in w]
    np.testing.assert_allclose(np.asarray(d4), exact4, rtol=1e-6, atol=1e-9)


def test_bar_length_term_uses_the_other_direction_and_the_eye():
    sv = 0.05
    _, s_l = lab.bar_modulation(_gauss_system(sigma_v=sv), XI, 3)
    for x, val in zip(XI, np.asarray(s_l)):
        length = 5 * 0.5 / x

        def f(q, length=length):
            return (np.exp(-2 * np.pi**2 * sv**2 * q**2) * eye_mtf(q / 3.0, 5.0)
                    * length * np.sinc(length * q))

        ref = 2 * quad(f, 0, 60, limit=4000)[0]
        assert val == pytest.approx(ref, rel=2e-5)


def test_mrc_is_hsys_ctfsys_over_bar_modulation():
    sys = _gauss_system(density=3e-7)
    m = np.asarray(lab.mrc(sys, XI))
    d, s_l = (np.asarray(a) for a in lab.bar_modulation(sys, XI, 3))
    c = _curves(sys, jnp.asarray(XI))
    hc = np.asarray(ttpjax.ctf_sys(c)[0] * c.mtf_h)
    np.testing.assert_allclose(m * d * s_l, hc, rtol=1e-10)
    # a nearly perfect chart image and no noise: MRC -> naked-eye CTF / S_L (Delta A = 1)
    tiny = System((Gaussian(0.01),), (), (Gaussian(0.01),), (), (NoiseSource(0.0, (), ()),),
                  5.0, 3.0, Observer(10.0))
    xi = np.array([0.5, 1.0])
    d0, s_eye = lab.bar_modulation(tiny, xi, 3)
    np.testing.assert_allclose(np.asarray(d0), 1.0, rtol=1e-6)
    c0 = _curves(tiny, jnp.asarray(xi))
    np.testing.assert_allclose(np.asarray(lab.mrc(tiny, xi)),
                               np.asarray(c0.ctf_eye / s_eye), rtol=1e-5)
    # far beyond the blur's resolution the chart is not resolvable (MRC >> 1)
    assert float(lab.mrc(sys, np.array([20.0]))[0]) > 1e3


def _thermal(dstar=1e11, scn=10.0):
    return staring_imager(f_number=2.0, focal_length_cm=22.0, pitch_um=30.0,
                          dstar_cm_sqrtHz_per_W=dstar, scn_tmp_K=scn,
                          display=Display(5.0, magnification=9.0, reconstruction="bilinear"))


@pytest.mark.slow
def test_thermal_mrt_scales_with_detector_noise():
    xi = np.array([0.5, 1.5, 3.0])
    base = np.asarray(lab.mrt(_thermal(), xi, 10.0, include_eye_term=False))
    half = np.asarray(lab.mrt(_thermal(dstar=5e10), xi, 10.0, include_eye_term=False))
    np.testing.assert_allclose(half / base, 2.0, rtol=1e-10)  # noise-limited MRT ~ NETD
    # the noise-limited MRT does not depend on the gain state SCN_TMP
    other = np.asarray(lab.mrt(_thermal(scn=2.0), xi, 2.0, include_eye_term=False))
    np.testing.assert_allclose(other, base, rtol=1e-10)
    full = np.asarray(lab.mrt(_thermal(), xi, 10.0))
    assert np.all(full > base) and full[2] > full[1]  # rises towards the resolution limit
    # order of magnitude: the eye integrates ~1e3 pixel-frames of the 34 mK per-pixel noise
    # that Gamma_det implies (a 17 mK datasheet NETD) at low xi
    assert 2e-4 < base[0] < 0.01
