"""Atmospheric turbulence (ttpjax.turbulence): Fried parameter, Cn^2 profiles and the MTF.

Checked against the closed forms (the long-exposure MTF at lambda f = r0, the r0 scaling
laws, the constant-profile path integral 3 Cn^2 L / 8), the definition of the HV 5/7
profile (r0 = 5 cm and isoplanatic angle 7 urad at 0.5 um, plane wave at zenith), and the
independent numpy reference (ttpjax.reference.turbulence: adaptive quadrature, the literal
bracket form); values and gradients finite at f = 0, at and beyond the diffraction cutoff.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate

import ttpjax  # noqa: F401  (x64)
from ttpjax import turbulence as T
from ttpjax.atmosphere import TurbulentImager, optics_pupil, turbulence_from_config
from ttpjax.params import ParameterError
from ttpjax.reference import turbulence as R


def _k(lam_um):
    return 2.0 * math.pi / (lam_um * 1e-6)


def test_long_exposure_at_r0_is_exp_minus_3_44():
    """(lambda f / r0)^(5/3) = 1 at lambda f = r0: MTF = exp(-3.44) (Fried 1966)."""
    path = T.TurbulencePath("long", 3e-14)
    lam, r_km = 4.0, 2.5
    r0 = float(path.fried_parameter_m(lam, r_km))
    f = r0 / (lam * 1e-6) / 1000.0  # cycles per radian -> cy/mrad
    m = path.mtf(lam, 150.0, r_km)
    np.testing.assert_allclose(float(m(f)), math.exp(-3.44), rtol=1e-13)


def test_horizontal_fried_parameter_closed_form_and_scaling():
    """r0 = (0.1587 k^2 Cn^2 R)^(-3/5) (0.423 x 3/8), and the laws r0 ~ R^(-3/5),
    Cn^2^(-3/5), lambda^(6/5)."""
    def r0(cn2, r_km, lam):
        return float(T.TurbulencePath("long", cn2).fried_parameter_m(lam, r_km))

    base = r0(1e-14, 2.0, 1.0)
    want = (0.423 * 3.0 / 8.0 * _k(1.0) ** 2 * 1e-14 * 2000.0) ** (-0.6)
    np.testing.assert_allclose(base, want, rtol=1e-14)
    np.testing.assert_allclose(r0(1e-14, 5.0, 1.0) / base, 2.5 ** -0.6, rtol=1e-13)
    np.testing.assert_allclose(r0(7e-14, 2.0, 1.0) / base, 7.0 ** -0.6, rtol=1e-13)
    np.testing.assert_allclose(r0(1e-14, 2.0, 3.0) / base, 3.0 ** 1.2, rtol=1e-13)


def test_hv57_is_five_cm_and_seven_microradians():
    """HV 5/7's definition (Andrews & Phillips 12.2): for a plane wave at zenith, 0.5 um,
    r0 = (0.423 k^2 int Cn^2 dh)^(-3/5) ~ 5 cm and theta0 = (2.91 k^2 int Cn^2 h^(5/3)
    dh)^(-3/5) ~ 7 urad (the names' 5 and 7, rounded: 2 % allowed)."""
    def cn2(h):
        return float(T.hv57_cn2(h))

    pts = [100.0, 1000.0, 5000.0, 10000.0]
    i0 = integrate.quad(cn2, 0.0, 40e3, points=pts, limit=200)[0]
    i53 = integrate.quad(lambda h: cn2(h) * h ** (5.0 / 3.0), 0.0, 40e3, points=pts,
                         limit=200)[0]
    k = _k(0.5)
    assert abs((0.423 * k**2 * i0) ** -0.6 / 0.05 - 1.0) < 0.02
    assert abs((2.91 * k**2 * i53) ** -0.6 / 7e-6 - 1.0) < 0.02
    assert float(T.hv57_cn2(0.0)) == pytest.approx(1.7e-14 + 2.7e-16, rel=1e-15)


def test_slant_integral_with_constant_profile_is_the_closed_form():
    """int_0^L C (1 - z/L)^(5/3) dz = 3 C L / 8 at any zenith and height."""
    for zen, h0, r_km in ((0.0, 0.0, 0.3), (45.0, 100.0, 7.0), (90.0, 10.0, 20.0)):
        got = T.slant_cn2_integral(r_km, zen, h0, profile=lambda h: 2e-15 + 0.0 * h)
        np.testing.assert_allclose(float(got), float(T.horizontal_cn2_integral(2e-15, r_km)),
                                   rtol=1e-13)


@pytest.mark.parametrize("zen,h0,r_km", [(0.0, 0.0, 20.0), (60.0, 2.0, 5.0),
                                         (85.0, 30.0, 10.0), (90.0, 5.0, 3.0),
                                         (30.0, 500.0, 0.2)])
def test_slant_integral_against_adaptive_quadrature(zen, h0, r_km):
    """The fixed composite Gauss-Legendre rule on HV 5/7 against scipy quad (reference);
    1e-8: the ground layer's 100 m scale near the sensor is the hardest part."""
    spec = {"profile": "hv57", "range_km": r_km, "zenith_deg": zen, "sensor_height_m": h0}
    got = float(T.slant_cn2_integral(r_km, zen, h0))
    np.testing.assert_allclose(got, R.path_integral(spec), rtol=1e-8)


def test_horizontal_hv57_equals_constant_at_the_sensor_height():
    """A horizontal path (zenith 90) reads the profile at the sensor's height only."""
    got = float(T.slant_cn2_integral(4.0, 90.0, 50.0))
    want = float(T.horizontal_cn2_integral(T.hv57_cn2(50.0), 4.0))
    np.testing.assert_allclose(got, want, rtol=1e-13)


CASES = [("long", "constant", "near"), ("short", "constant", "near"),
         ("short", "constant", "far"), ("short", "hv57", "near"), ("long", "hv57", "far")]


def _mtf(exposure, profile, field, lam=4.0, ap=100.0, r_km=3.0, cn2=5e-14):
    kw = {"cn2_m23": cn2} if profile == "constant" else {"zenith_deg": 70.0,
                                                          "sensor_height_m": 3.0}
    return T.TurbulencePath(exposure, profile=profile, field=field, **kw).mtf(lam, ap, r_km)


@pytest.mark.parametrize("case", CASES)
def test_mtf_against_reference(case):
    """The JAX MTF (rho^2 D^(-1/3) form of the bracket) against the reference's literal
    exp(-3.44 (lambda f/r0)^(5/3) [1 - alpha min(lambda f/D, 1)^(1/3)]), below and beyond
    the cutoff D/lambda = 25 cy/mrad; 1e-12 (rounding of the two forms)."""
    m = _mtf(*case)
    f = np.concatenate([[0.0], np.geomspace(1e-3, 60.0, 50), [25.0]])
    ref = R.mtf_factory()(m.spec())
    np.testing.assert_allclose(np.asarray(m(jnp.asarray(f))), ref(f), rtol=1e-12, atol=0)
    assert all(math.isclose(float(m(x)), ref(float(x)), rel_tol=1e-12) for x in f[::7])


def test_short_exposure_bracket_and_bounds():
    """1 >= MTF_SE >= MTF_LE; at and beyond rho = D the bracket is 1 - alpha (far field
    0.5: the exponent halves; near field: MTF 1 beyond the cutoff, where the optics is 0)."""
    f = jnp.asarray(np.geomspace(1e-3, 80.0, 200))
    long_, near, far = (np.asarray(_mtf(*c)(f)) for c in CASES[:3])
    assert np.all(near <= 1.0) and np.all(near >= long_) and np.all(far >= long_)
    beyond = np.asarray(f) >= 25.0
    np.testing.assert_allclose(np.log(far[beyond]), 0.5 * np.log(long_[beyond]), rtol=1e-13)
    np.testing.assert_array_equal(near[beyond], 1.0)


def _path(exposure, profile, field, v):
    kw = {"cn2_m23": v} if profile == "constant" else {"zenith_deg": v, "sensor_height_m": 3.0}
    return T.TurbulencePath(exposure, profile=profile, field=field, **kw)


@pytest.mark.parametrize("case", [CASES[2], CASES[3]])
def test_gradients_finite_and_exact(case):
    """d MTF / d(lambda, D, Cn^2 or zenith, R): finite at f = 0, at the cutoff and beyond
    (jax_debug_nans), and equal to central differences of the reference MTF away from the
    cutoff's kink (1e-6: truncation of a 1e-5 step ~1e-10, rounding ~1e-11 / 1e-5)."""
    exposure, profile, field = case
    freqs = jnp.asarray([0.0, 1e-6, 3.0, 24.999, 25.0, 25.001, 60.0])
    smooth = [0, 1, 2, 6]
    x0 = np.asarray([4.0, 100.0, 3.0, 5e-14 if profile == "constant" else 70.0])

    def total(x, idx):
        lam, ap, r_km, v = x
        return jnp.sum(_path(exposure, profile, field, v).mtf(lam, ap, r_km)(freqs[idx]))

    with jax.debug_nans(True):
        g = np.asarray(jax.grad(total)(jnp.asarray(x0), jnp.arange(7)))
        g4 = np.asarray(jax.grad(total)(jnp.asarray(x0), jnp.asarray(smooth)))
    assert np.all(np.isfinite(g))
    leaf = "cn2_m23" if profile == "constant" else "zenith_deg"

    def ref_total(x):
        spec = dict(_path(exposure, profile, field, x[3]).mtf(4.0, 100.0, 3.0).spec(),
                    wavelength_um=x[0], aperture_mm=x[1], range_km=x[2])
        spec[leaf] = x[3]
        return float(np.sum(R.mtf_factory()(spec)(np.asarray(freqs)[smooth])))

    for i in range(4):
        h = 1e-5 * x0[i]
        fd = (ref_total(x0 + h * np.eye(4)[i]) - ref_total(x0 - h * np.eye(4)[i])) / (2 * h)
        np.testing.assert_allclose(g4[i], fd, rtol=1e-6, atol=0, err_msg=str(i))


def test_path_validation_names_the_key():
    with pytest.raises(ParameterError, match=r"TurbulencePath.cn2_m23 = 1e-09"):
        T.TurbulencePath("short", 1e-9)
    with pytest.raises(ParameterError, match=r"zenith_deg"):
        T.TurbulencePath("short", profile="hv57", zenith_deg=95.0)
    with pytest.raises(ParameterError, match=r"exposure"):
        T.TurbulencePath("none")
    with pytest.raises(ParameterError, match=r"atmosphere.cn2_m23: read only with"):
        turbulence_from_config({"cn2_m23": 1e-14})
    with pytest.raises(ParameterError, match=r"atmosphere.cn2_m23: not read with"):
        turbulence_from_config({"turbulence": "long", "cn2_profile": "hv57", "cn2_m23": 1e-14})
    with pytest.raises(ParameterError, match=r"atmosphere.zenith_deg: not read with"):
        turbulence_from_config({"turbulence": "long", "zenith_deg": 10.0})
    assert turbulence_from_config({}) is None


def test_an_imager_without_optics_is_refused():
    """A bare System (and a generic imager without a diffraction MTF) has no pupil."""
    im = ttpjax.imagers.generic.report_4_5_imager()
    with pytest.raises(ParameterError, match=r"0 diffraction MTFs"):
        optics_pupil(im)
    with pytest.raises(ParameterError, match=r"no optics aperture and wavelength"):
        ttpjax.Atmosphere(0.0, 1.0, T.TurbulencePath("long", 1e-14)).turbulent(im.system())


def test_turbulent_system_appends_to_the_pre_noise_chains():
    """The MTF blurs the signal (h_pre, v_pre) and not the noise (filters unchanged)."""
    from ttpjax.mtf import Diffraction, Gaussian

    im = ttpjax.GenericImager(h_pre=(Diffraction(4.0, 100.0),), h_post=(Gaussian(0.02),),
                              v_pre=(Diffraction(4.0, 100.0),), v_post=(Gaussian(0.02),),
                              noise_psd=1e-5, luminance_fL=5.0, magnification=20.0)
    turb = ttpjax.Atmosphere(0.0, 1.0, T.TurbulencePath("long", 1e-14)).turbulent(im)
    assert isinstance(turb, TurbulentImager) and turb.range_dependent
    s0, s = im.system(), turb.system_at(2.0)
    assert len(s.h_pre) == len(s.v_pre) == 2 and isinstance(s.h_pre[1], T.TurbulenceMTF)
    assert s.h_post == s0.h_post and s.noise[0].h_filters == s0.noise[0].h_filters
    assert float(s.h_pre[1].range_km) == 2.0


@pytest.mark.slow
def test_no_turbulence_limit():
    """Cn^2 -> 0 gives the model without turbulence (the report's) to 1e-12 relative: P, TTP
    and SRR at two ranges and the range at P = 0.5 (the per-range chain, its Section 4.4 peak
    and SRR against the range-independent path); Cn^2 = 0 exactly, and 1e-30 m^(-2/3)
    (an exponent of ~1e-17)."""
    from ttpjax.mtf import Detector, Diffraction, Gaussian

    pre = (Diffraction(4.0, 100.0), Detector(0.04), Gaussian(0.01))
    im = ttpjax.GenericImager(h_pre=pre, h_post=(Gaussian(0.02),), v_pre=pre,
                              v_post=(Gaussian(0.02),), noise_psd=2e-5, luminance_fL=5.0,
                              magnification=20.0, sample_pitch_h_mrad=0.05,
                              sample_pitch_v_mrad=0.05)
    tgt, tsk = ttpjax.Target(2.3, 0.2), ttpjax.Task(20.0)
    r = jnp.asarray([1.0, 4.0])

    def run(path):
        atm = ttpjax.Atmosphere(0.1, 1.0, path)
        perf = ttpjax.evaluate(im, tgt, tsk, r, atmosphere=atm, probabilities=0.5)
        return np.asarray([*perf.probability, *perf.ttp, *perf.srr_h, *perf.srr_v,
                           perf.range_at_probability])

    want = run(None)
    for cn2 in (0.0, 1e-30):
        np.testing.assert_allclose(run(T.TurbulencePath("short", cn2)), want, rtol=1e-12)
    strong = run(T.TurbulencePath("short", 1e-13))
    assert strong[-1] < want[-1] and np.all(strong[:2] < want[:2])


def test_scenario_keys_are_validated():
    """The [atmosphere] keys go through the parameter table: out of range names the key."""
    from ttpjax import scenarios

    with pytest.raises(ParameterError, match=r"atmosphere.cn2_m23 = 1e-09 m\^\(-2/3\): out "
                                             r"of range; allowed: 0 <= value <= 1e-11"):
        scenarios.load_config("lwir-staring", ["atmosphere.turbulence=short",
                                               "atmosphere.cn2_m23=1e-9"])
    with pytest.raises(ParameterError, match=r"atmosphere.turbulence"):
        scenarios.load_config("lwir-staring", ["atmosphere.turbulence=medium"])
    sc = scenarios.load("lwir-staring", ["atmosphere.turbulence=short",
                                         "atmosphere.cn2_profile=hv57",
                                         "atmosphere.zenith_deg=80",
                                         "atmosphere.turbulence_field=far"])
    path = sc.atmosphere.turbulence
    assert (path.exposure, path.profile, path.field, float(path.zenith_deg)) == \
        ("short", "hv57", "far", 80.0)
    assert scenarios.load("lwir-staring").atmosphere.turbulence is None
