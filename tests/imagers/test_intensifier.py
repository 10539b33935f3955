"""Image-intensifier front ends (Sections 8.2-8.4): Eqs 8.17-8.22 by hand, the derived
Eqs 8.20/8.27/8.40 and their limits, validation, gradients, and reference parity."""

import jax

jax.config.update("jax_enable_x64", True)

import dataclasses  # noqa: E402

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from tests.imagers import check_gradient_against_central_differences  # noqa: E402
from ttpjax import spectra as S  # noqa: E402
from ttpjax.ctf import ctf_sys, system_curves  # noqa: E402
from ttpjax.grids import default_grid  # noqa: E402
from ttpjax.imagers.intensifier import DirectViewI2, EBCCDCamera, I2CCDCamera  # noqa: E402
from ttpjax.imagers.reflective import E_CHARGE  # noqa: E402
from ttpjax.params import ParameterError  # noqa: E402
from ttpjax.performance import Target, Task, probability  # noqa: E402
from ttpjax.reference import imagers_reflective as R  # noqa: E402
from ttpjax.reference.model import ReferenceSystem  # noqa: E402
from ttpjax.system import chain_mtf, system_spec  # noqa: E402

GOGGLE = {"focal_length_cm": 2.5, "f_number": 1.2}
CAMERA = {"focal_length_cm": 5.0, "f_number": 1.4, "pitch_h_um": 10.0,
          "display": {"luminance_fL": 10.0}}
FLAT = {"wavelength_um": [0.6, 0.7, 0.8], "illumination_W_cm2_um": [1e-9] * 3,
        "cathode_response_A_W": [0.2] * 3, "target_reflectance_values": [0.2] * 3,
        "background_reflectance_values": [0.4] * 3, "optics_transmission": 1.0,
        "responsivity_uA_lm": 1500.0, "ebi_fc": 1e-7}


def build(cls, **cfg):
    return cls.from_config(cls.validate_config(cfg))


def _fields(m):
    return {f.name: getattr(m, f.name) for f in dataclasses.fields(m)}


# ---------------------------------------------------------------- Eqs 8.17-8.23
def test_eqs_8_17_to_8_22_by_hand():
    cam = build(DirectViewI2, **GOGGLE, **FLAT, tube_gain_fL_fc=4e4, brightness_limit_fL=0.0,
                eyepiece_transmission=0.8)
    rt_hand = 1e-9 * 0.2 * 0.2 * 0.2 / (4 * 1.2**2)  # Delta lambda = 0.2 um
    e = cam.cathode_electrons()
    assert float(e["rt"]) == pytest.approx(rt_hand, rel=1e-12)
    assert float(e["rb"]) == pytest.approx(2 * rt_hand, rel=1e-12)
    bio = 2.0  # binocular
    assert float(e["eav"]) == pytest.approx(0.5e-6 / E_CHARGE * 3 * rt_hand * 2.5**2 * bio,
                                            rel=1e-12)
    assert 0.5e-6 / 1.6e-19 == pytest.approx(3.125e12)  # the printed 3.13E12
    dc = 1e-7 * 1500.0 * 1e-6 / 929.0304  # Eq 8.19, A/cm^2
    assert float(e["dc"]) == pytest.approx(dc, rel=1e-12)
    # Eq 8.20 as derived: Enoise = Eav + 1e-6 DC Fo^2 Bio / e  (6.25e12 DC Fo^2 Bio)
    assert float(e["enoise"] - e["eav"]) == pytest.approx(1e-6 * dc * 2.5**2 * bio / E_CHARGE,
                                                          rel=1e-12)
    b = cam.brightness()
    gelec = 4e4 * 929.0304 / 1500.0  # Eq 8.21
    assert float(b["gelec"]) == pytest.approx(gelec, rel=1e-12)
    bout = (1.5 * rt_hand * 1e6 * gelec + 1e-7 * 4e4) * 0.8  # Eq 8.22
    assert float(b["bout_fL"]) == pytest.approx(bout, rel=1e-12)
    # the EBI term of Eq 8.22 is exactly the dark current through Gelec: EBI Gtube
    assert float(dc * 1e6 * gelec) == pytest.approx(1e-7 * 4e4, rel=1e-12)


def test_eq_8_23_density_modulation_and_binocular_factor():
    bino = build(DirectViewI2, **GOGGLE, noise_factor=1.7)
    bioc = build(DirectViewI2, **GOGGLE, noise_factor=1.7, viewing="biocular")
    e = bino.cathode_electrons()
    sys = bino.system()
    assert float(sys.noise[0].density) == pytest.approx(
        1.7**2 * float(e["enoise"]) / float(e["eav"]) ** 2, rel=1e-12)
    m_dsp = (sys.luminance_fL - sys.glare_fL) / (sys.luminance_fL + sys.glare_fL)
    assert float(m_dsp) == pytest.approx(float(e["eav"] / e["enoise"]), rel=1e-12)
    # two tubes: twice the electrons, half the density; one eye fewer does not matter here
    assert float(bioc.system().noise[0].density) == pytest.approx(
        2 * float(sys.noise[0].density), rel=1e-12)
    assert bino.observer.eyes == 2 and build(DirectViewI2, **GOGGLE,
                                             viewing="monocular").observer.eyes == 1
    # the noise passes tube and eyepiece only (Eqs 8.25-8.26), not the objective
    assert sys.noise[0].h_filters == sys.h_post
    # objective: diffraction and its Gaussian blur; then the line-of-sight jitter
    assert [c.spec()["kind"] for c in sys.h_pre] == ["diffraction", "gaussian", "gaussian"]


def test_brightness_limit_caps_luminance_not_noise():
    lit = dict(GOGGLE, illumination="full-moon")
    free = build(DirectViewI2, **lit, brightness_limit_fL=0.0)
    capped = build(DirectViewI2, **lit, brightness_limit_fL=3.0)
    assert float(free.brightness()["bout_fL"]) > 3.0
    assert float(capped.system().luminance_fL) == pytest.approx(3.0)
    assert float(capped.system().noise[0].density) == float(free.system().noise[0].density)


def test_responsivity_from_curve_matches_spectra_module():
    cam = build(DirectViewI2, **GOGGLE)
    lam = np.asarray(cam.wavelength_um)
    expect = S.luminous_responsivity_uA_lm(lam, S.gaas_gen3(lam))
    assert float(cam.responsivity()) == pytest.approx(expect, rel=1e-12)
    assert 1200 < expect < 2500  # Gen III data-sheet range (uA/lm, 2856 K)
    # reference: exact polynomial product integral and quad lumens (measured 3e-16)
    ref = R.cathode_electrons(cam.spec())["resp"]
    assert ref == pytest.approx(expect, rel=1e-12)
    assert R.lumens_2856() == pytest.approx(S.lumens_2856_per_W_cm2(), rel=1e-12)


# ----------------------------------------------------- derived CCD noise (8.27, 8.40)
def test_eq_8_27_printed_constant_and_structure():
    # with the report's e = 1.6e-19 C (the code uses the exact 1.602176634e-19)
    assert 1e-18 / (929.0304 * 1.6e-19) ** 2 == pytest.approx(4.53e13, rel=1e-3)
    cam = build(I2CCDCamera, **CAMERA, read_noise_electrons=40.0, dark_electrons=30.0)
    n = cam.ccd_noise()
    ref = R.i2_ccd_eccd(cam.spec(), R.cathode_electrons(cam.spec()))
    # kappa_cst form = derivation, algebraically; the same exact spectral integrals on both
    # sides (measured 2e-16)
    assert float(n["eccd"]) == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("cls", [I2CCDCamera, EBCCDCamera])
def test_ccd_shot_noise_is_cathode_shot_noise_over_gain(cls):
    """No read noise, no dark, no EBI: E_CCD = Eav / g (CCD Poisson noise of g Eav electrons,
    referred back through g^2)."""
    cam = build(cls, **CAMERA, read_noise_electrons=0.0, ebi_fc=0.0)
    n = cam.ccd_noise()
    eav = float(cam.cathode_electrons()["eav"])
    assert float(n["eccd"]) == pytest.approx(eav / float(n["ccd_gain"]), rel=1e-12)


def test_read_noise_scales_as_printed():
    """E_amp enters squared, per field, per CCD pixel per mrad^2, over g^2."""
    for cls in (I2CCDCamera, EBCCDCamera):
        a = build(cls, **CAMERA, read_noise_electrons=0.0).ccd_noise()
        b = build(cls, **CAMERA, read_noise_electrons=25.0).ccd_noise()
        cam = build(cls, **CAMERA)
        px = float(cam.pixels_per_mrad2())
        extra = 25.0**2 * 60.0 * px / float(a["ccd_gain"]) ** 2
        assert float(b["eccd"] - a["eccd"]) == pytest.approx(extra, rel=1e-9)


_curves = eqx.filter_jit(lambda sys, freq: system_curves(sys, default_grid(), frequency=freq))


def test_ccd_noise_to_zero_recovers_direct_view_eq_8_23():
    """I2-CCD with a noiseless, infinitely fine CCD and no display blur, coupled by a relay
    lens whose blur equals the goggle eyepiece's, gives the direct-view CTF (Eq 8.23)."""
    sigma_ep = 0.08  # mrad at the eye, SMAG 1
    goggle = build(DirectViewI2, **GOGGLE, viewing="biocular", eyepiece_sigma_mrad=sigma_ep,
                   brightness_limit_fL=0.0, observer={"field_deg": 30.0})
    lum = float(goggle.brightness()["bout_fL"])
    ccd = build(I2CCDCamera, **GOGGLE, pitch_h_um=1e-4, coupling="relay-lens",
                relay_sigma_um=sigma_ep * 2.5 / 0.1, reduction_h=1.0,
                read_noise_electrons=0.0, rccd_fc_s=1e-12, filter_cutoff=100.0, cte=1.0,
                display={"luminance_fL": lum, "magnification": 1.0, "reconstruction": "none"},
                observer={"field_deg": 30.0})
    # the goggle's eyepiece transmission dims its own display; match it
    ccd = eqx.tree_at(lambda c: c.display.luminance_fL, ccd, jnp.asarray(lum))
    sys_c, sys_g = ccd.system(), goggle.system()
    assert float(sys_c.noise[1].density) < 1e-8 * float(sys_c.noise[0].density)
    assert float(sys_c.noise[0].density) == pytest.approx(float(sys_g.noise[0].density),
                                                          rel=1e-12)
    xi = jnp.array([0.05, 0.2, 0.5, 1.0, 2.0, 4.0])
    c_c, c_g = _curves(sys_c, xi), _curves(sys_g, xi)
    np.testing.assert_allclose(np.asarray(ctf_sys(c_c)[0]), np.asarray(ctf_sys(c_g)[0]),
                               rtol=1e-6)
    np.testing.assert_allclose(np.asarray(ctf_sys(c_c)[1]), np.asarray(ctf_sys(c_g)[1]),
                               rtol=1e-6)
    # EBCCD: infinite electron gain, no read noise -> CCD noise vanishes the same way
    eb = build(EBCCDCamera, **CAMERA, read_noise_electrons=0.0, electron_gain=1e7)
    s = eb.system()
    assert float(s.noise[1].density) < 1e-6 * float(s.noise[0].density)


def test_two_noise_sources_have_their_own_filters():
    sys = build(I2CCDCamera, **CAMERA).system()
    tube, ccd = sys.noise
    kinds_t = [c.spec()["kind"] for c in tube.h_filters]
    kinds_c = [c.spec()["kind"] for c in ccd.h_filters]
    assert kinds_t[:3] == ["proximity_focus", "fiber_taper", "detector"]
    assert "detector" not in kinds_c and "proximity_focus" not in kinds_c
    assert ccd.h_filters == sys.h_post


# ---------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "cls, base, key, value, words",
    [
        (DirectViewI2, GOGGLE, "f_number", 0.0, "imager.f_number"),
        (DirectViewI2, GOGGLE, "noise_factor", 0.5, "imager.noise_factor"),
        (DirectViewI2, GOGGLE, "viewing", "stereo", "imager.viewing"),
        (DirectViewI2, GOGGLE, "tube_gain_fL_fc", 0.0, "imager.tube_gain_fL_fc"),
        (DirectViewI2, GOGGLE, "ebi_fc", -1e-9, "imager.ebi_fc"),
        (DirectViewI2, GOGGLE, "cathode_response_A_W", [0.1, 0.2], "imager.cathode_response_A_W"),
        (DirectViewI2, GOGGLE, "wavelength_um", [0.9, 0.8], "imager.wavelength_um"),
        (I2CCDCamera, CAMERA, "coupling_transmission", 1.5, "imager.coupling_transmission"),
        (I2CCDCamera, CAMERA, "fill_factor_h", 1.2, "imager.fill_factor_h"),
        (I2CCDCamera, CAMERA, "coupling", "glue", "imager.coupling"),
        (I2CCDCamera, CAMERA, "display", {"luminance_fL": -1.0}, "imager.display.luminance_fL"),
        (EBCCDCamera, CAMERA, "electron_gain", 0.5, "imager.electron_gain"),
        (EBCCDCamera, CAMERA, "pitch_h_um", 0.0, "imager.pitch_h_um"),
    ],
)
def test_invalid_config_raises_naming_parameter(cls, base, key, value, words):
    with pytest.raises(ParameterError) as err:
        cls.validate_config(dict(base, **{key: value}))
    assert words in str(err.value)


def test_invalid_constructor_values_raise_naming_field():
    g = build(DirectViewI2, **GOGGLE)
    with pytest.raises(ValueError, match="noise_factor"):
        DirectViewI2(**{**_fields(g), "noise_factor": 0.3})
    c = build(I2CCDCamera, **CAMERA)
    with pytest.raises(ValueError, match="reduction_h"):
        I2CCDCamera(**{**_fields(c), "reduction_h": -2.0})
    e = build(EBCCDCamera, **CAMERA)
    with pytest.raises(ValueError, match="electron_gain"):
        EBCCDCamera(**{**_fields(e), "electron_gain": 0.0})


# ------------------------------------------------------------ light and aperture
@pytest.mark.parametrize("cls, base", [(DirectViewI2, GOGGLE), (I2CCDCamera, CAMERA),
                                       (EBCCDCamera, CAMERA)])
def test_more_light_never_raises_ctf_sys(cls, base):
    """CTF_sys (H and V) non-increasing in the illuminance at every frequency implies TTP, N
    and hence P cannot drop (the TTP integrand and band only grow; the TTPF is monotone).
    Three frequencies across the band (shares the compiled curves with the parity test)."""
    xi = jnp.array([0.2, 0.6, 1.1])
    prev = None
    for fc in (1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0):
        h, v = ctf_sys(_curves(build(cls, **base, illuminance_fc=fc).system(), xi))
        cur = np.asarray(h), np.asarray(v)
        assert np.all(np.isfinite(cur[0])) and np.all(np.isfinite(cur[1]))
        if prev is not None:
            assert np.all(cur[0] <= prev[0] * (1 + 1e-12)), fc
            assert np.all(cur[1] <= prev[1] * (1 + 1e-12)), fc
        prev = cur


TASK = Task.preset("recognize-tank-truck-apc")
RANGES = jnp.array([0.1, 0.2, 0.4, 0.8])


def _i2ccd_from_theta(theta):
    cfg = I2CCDCamera.validate_config(dict(CAMERA))
    cfg["display"] = dict(cfg["display"], luminance_fL=theta["luminance_fL"])
    for k in ("f_number", "focal_length_cm", "pitch_h_um", "tube_gain_fL_fc", "illuminance_fc"):
        cfg[k] = theta[k]
    cfg["pitch_v_um"] = theta["pitch_h_um"]
    return I2CCDCamera.from_config(cfg)


THETA0 = {"f_number": 1.4, "focal_length_cm": 2.5, "pitch_h_um": 10.0,
          "tube_gain_fL_fc": 3e4, "luminance_fL": 10.0, "illuminance_fc": 1e-4}


@jax.jit
def _p(theta):
    return probability(_i2ccd_from_theta(theta), Target(3.0, 0.3), TASK, RANGES)


@pytest.mark.slow
def test_i2ccd_more_aperture_and_more_light_cannot_lower_p():
    p0 = np.asarray(_p(THETA0))
    assert np.all((p0 > 0) & (p0 < 1))
    p_ap = np.asarray(_p(dict(THETA0, focal_length_cm=5.0)))  # aperture x2 at fixed F#
    assert np.all(p_ap >= p0 - 1e-12), (p0, p_ap)
    p_l = np.asarray(_p(dict(THETA0, illuminance_fc=1e-3)))
    assert np.all(p_l >= p0 - 1e-12), (p0, p_l)


def test_front_end_gradients_finite_and_match_finite_differences():
    """d/d(f_number, pitch, tube gain, display luminance) of the I2-CCD noise densities, EBI
    modulation and Hsys: the front end's part of dP (finite, equal to central differences)."""
    freq = jnp.array([0.1, 0.3, 0.6])  # below the 1.25 cy/mrad sample frequency

    def f(x):
        theta = dict(THETA0, f_number=x[0], pitch_h_um=x[1], tube_gain_fL_fc=x[2],
                     luminance_fL=x[3])
        sys = _i2ccd_from_theta(theta).system()
        h = chain_mtf(sys.h_pre, freq) * chain_mtf(sys.h_post, freq)
        m = (sys.luminance_fL - sys.glare_fL) / (sys.luminance_fL + sys.glare_fL)
        return (jnp.log(sys.noise[0].density) + 3.0 * jnp.log(sys.noise[1].density)
                + jnp.sum(jnp.log(h)) + jnp.log(sys.luminance_fL * m))

    x0 = jnp.array([1.4, 10.0, 3e4, 10.0])
    check_gradient_against_central_differences(f, x0, rel=1e-5, abs=1e-12)


@pytest.mark.slow
def test_probability_gradient_finite():
    """Finite jax.grad of P at one range w.r.t. f_number, pitch, tube gain, display luminance
    (slow: differentiating the whole TTP pipeline compiles for about a minute)."""

    def p(x):
        theta = dict(THETA0, f_number=x[0], pitch_h_um=x[1], tube_gain_fL_fc=x[2],
                     luminance_fL=x[3])
        return probability(_i2ccd_from_theta(theta), Target(3.0, 0.3), TASK,
                           jnp.array([0.3]))[0]

    val, g = jax.jit(jax.value_and_grad(p))(jnp.array([1.4, 10.0, 3e4, 10.0]))
    assert 0.0 < float(val) < 1.0
    assert np.all(np.isfinite(np.asarray(g)))


# ------------------------------------------------------------------------ parity
def _cathode_random(rng, k):
    illum = ["starlight", "quarter-moon", "full-moon", "overcast-starlight"][k % 4]
    refl = list(S.REFLECTANCE_PRESETS)
    return {
        "illumination": illum,
        "illuminance_fc": float(S.TYPICAL_ILLUMINANCE_FC[illum] * rng.uniform(0.3, 3)),
        "cathode_response": ["gaas-gen3", "s25-gen2"][k % 2],
        "target_reflectance": refl[k % len(refl)],
        "background_reflectance": refl[(k + 1) % len(refl)],
        "optics_transmission": float(rng.uniform(0.6, 0.95)),
        "focal_length_cm": float(rng.uniform(1.8, 20.0)),
        "f_number": float(rng.uniform(1.0, 4.0)),
        "ebi_fc": float(10 ** rng.uniform(-9, -6)),
        "noise_factor": float(rng.uniform(1.2, 2.5)),
        "tube_mtf_beta_cy_mm": float(rng.uniform(15, 40)),
        "tube_mtf_gamma": float(rng.uniform(1.0, 1.8)),
        "optics_blur_mrad": float(rng.uniform(0, 0.05)),
    }


def _ccd_random(rng):
    lum = float(rng.uniform(2, 50))
    return {
        "pitch_h_um": float(rng.uniform(6, 25)),
        "fill_factor_h": float(rng.uniform(0.5, 1.0)),
        "fill_factor_v": float(rng.uniform(0.5, 1.0)),
        "frame_rate_hz": float(rng.uniform(25, 120)),
        "read_noise_electrons": float(rng.uniform(5, 150)),
        "dark_electrons": float(rng.uniform(0, 500)),
        "cte": float(rng.uniform(0.9999, 1.0)),
        "filter_cutoff": float(rng.uniform(0.7, 3)),
        "display": {"luminance_fL": lum, "glare_fL": float(rng.uniform(0, 0.05) * lum),
                    "height_cm": float(rng.uniform(8, 30)),
                    "viewing_distance_cm": float(rng.uniform(25, 80)),
                    "spot_sigma_cm": float(rng.uniform(0, 0.02))},
    }


def _random_design(rng, k):
    kind = k % 3
    c = _cathode_random(rng, k)
    if kind == 0:
        return build(DirectViewI2, **c, tube_gain_fL_fc=float(rng.uniform(1e4, 8e4)),
                     eyepiece_transmission=float(rng.uniform(0.7, 0.95)),
                     eyepiece_sigma_mrad=float(rng.uniform(0.0, 0.3)),
                     magnification=float(rng.uniform(1.0, 6.0)),
                     brightness_limit_fL=float(rng.choice([0.0, 3.0])),
                     viewing=["binocular", "biocular"][(k // 3) % 2])
    if kind == 1:
        return build(I2CCDCamera, **c, **_ccd_random(rng),
                     tube_gain_fL_fc=float(rng.uniform(1e4, 8e4)),
                     reduction_h=float(rng.uniform(1.0, 3.0)),
                     coupling_transmission=float(rng.uniform(0.05, 0.6)),
                     taper_fiber_pitch_um=float(rng.uniform(3, 10)),
                     ccd_quantum_efficiency=float(rng.uniform(0.2, 0.7)),
                     brightness_limit_fL=float(rng.choice([0.0, 5.0])))
    return build(EBCCDCamera, **c, **_ccd_random(rng),
                 electron_gain=float(10 ** rng.uniform(1.5, 3.5)))


def _compare_components(a, b, rel):
    assert [c["kind"] for c in a] == [c["kind"] for c in b]
    for x, y in zip(a, b):
        for key, v in x.items():
            if isinstance(v, float):
                assert v == pytest.approx(y[key], rel=rel, abs=1e-300), (x, y)
            else:
                assert v == y[key]


def test_parity_with_reference_on_random_designs():
    """21 random designs (7 of each type): densities, EBI glare, MTF specs, CTF_sys.

    Both paths integrate the product of the piecewise-linear spectra exactly (JAX:
    Gauss-Legendre points per interval; reference: polynomial coefficients) and the lumens
    of 2856 K light to ~1e-15 (JAX: composite Gauss-Legendre; reference: quad), so every
    front-end number is the same formula to rounding: measured <= 1.9e-15 on densities,
    luminance, glare, the mean wavelength (in h_pre) and the responsivity, 1.2e-14 on the
    contrast |RT - RB|/(RT + RB) (a difference); asserted 1e-12. CTF_sys: the core's
    grid-vs-quad agreement (tests/reference/test_parity.py ctf_sys_h: 1e-6), measured 3.9e-8.
    """
    rng = np.random.default_rng(8317)
    for k in range(21):
        cam = _random_design(rng, k)
        sys = cam.system()
        a = system_spec(sys)
        b = R.system_spec(cam.spec())
        assert a["luminance_fL"] == pytest.approx(b["luminance_fL"], rel=1e-12)
        assert a["glare_fL"] == pytest.approx(b["glare_fL"], rel=1e-12, abs=1e-300)
        assert a["magnification"] == pytest.approx(b["magnification"], rel=1e-12)
        for key in ("sample_pitch_h_mrad", "sample_pitch_v_mrad"):
            assert (a[key] is None) == (b[key] is None)
            if a[key] is not None:
                assert a[key] == pytest.approx(b[key], rel=1e-12)
        assert a["observer"] == pytest.approx(b["observer"])
        assert len(a["noise"]) == len(b["noise"])
        for na, nb in zip(a["noise"], b["noise"]):
            assert na["density"] == pytest.approx(nb["density"], rel=1e-12), k
            _compare_components(na["h_filters"], nb["h_filters"], 1e-12)
            _compare_components(na["v_filters"], nb["v_filters"], 1e-12)
        for chain in ("h_pre", "v_pre"):
            _compare_components(a[chain], b[chain], 1e-12)
        for chain in ("h_post", "v_post"):
            _compare_components(a[chain], b[chain], 1e-12)
        ref_e = R.cathode_electrons(cam.spec())
        assert float(cam.target_contrast()) == pytest.approx(ref_e["contrast"], rel=1e-12)
        # sampled: fractions of the sample frequency; goggle: of twice the tube's beta
        top = (1.0 / a["sample_pitch_h_mrad"] if a["sample_pitch_h_mrad"] else
               2.0 * b["h_post"][0]["beta_cy_mrad"])
        xi = np.array([0.05, 0.15, 0.3]) * float(top)
        ctf_j = np.asarray(ctf_sys(_curves(sys, jnp.asarray(xi)))[0])
        ctf_r = ReferenceSystem(b).ctf_sys_h(xi)
        np.testing.assert_allclose(ctf_j, ctf_r, rtol=1e-6, err_msg=f"design {k}")
