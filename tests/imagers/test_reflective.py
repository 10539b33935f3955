"""Reflected-light staring FPA front end (Section 8.1): units, limits, validation, gradients,
and JAX-vs-numpy-reference parity on randomised designs."""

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
from ttpjax.eye import eye_integration_time_s  # noqa: E402
from ttpjax.grids import default_grid  # noqa: E402
from ttpjax.imagers.reflective import E_CHARGE, ReflectiveCamera  # noqa: E402
from ttpjax.params import ParameterError  # noqa: E402
from ttpjax.performance import Target, Task, probability  # noqa: E402
from ttpjax.reference import imagers_reflective as R  # noqa: E402
from ttpjax.reference.model import ReferenceSystem  # noqa: E402
from ttpjax.system import active, chain_mtf, system_spec  # noqa: E402

BASE = {
    "focal_length_cm": 10.0,
    "f_number": 2.0,
    "pitch_h_um": 10.0,
    "illumination": "quarter-moon",  # low light: read noise matters
    "read_noise_electrons": 30.0,
    "display": {"luminance_fL": 10.0},
}


def camera(**over):
    cfg = dict(BASE)
    disp = dict(BASE["display"], **over.pop("display", {}))
    cfg.update(over)
    cfg["display"] = disp
    return ReflectiveCamera.from_config(ReflectiveCamera.validate_config(cfg))


def flat_camera(**kw):
    """Gray, flat spectra on a 3-point grid: Eq 8.1 by hand."""
    lam = [0.5, 0.6, 0.7]
    base = dict(BASE, illumination_W_cm2_um=[1e-3] * 3, response_A_W=[0.3] * 3,
                target_reflectance_values=[0.2] * 3, background_reflectance_values=[0.4] * 3,
                optics_transmission=1.0, wavelength_um=lam, read_noise_electrons=0.0)
    base.pop("illumination")
    base.update(kw)
    return ReflectiveCamera.from_config(ReflectiveCamera.validate_config(base))


# ------------------------------------------------------------------------- units
def test_eq_8_1_and_8_2_by_hand():
    cam = flat_camera(fill_factor_h=0.8, fill_factor_v=0.5)
    hdet, vdet = 0.8 * 10e-4, 0.5 * 10e-4
    i_t = hdet * vdet / (4 * 2.0**2) * 1e-3 * 0.2 * 0.3 * 0.2  # Delta lambda = 0.2 um
    i_b = i_t * 2.0
    rt, rb = cam.photocurrents_A()
    assert float(rt) == pytest.approx(i_t, rel=1e-12)
    assert float(rb) == pytest.approx(i_b, rel=1e-12)
    eav = 0.5e-6 * (i_t + i_b) * 10.0**2 / (10e-4 * 10e-4 * E_CHARGE)
    assert float(cam.electrons()["eav"]) == pytest.approx(eav, rel=1e-12)
    assert float(cam.target_contrast()) == pytest.approx(0.2 / 0.6, rel=1e-12)


def test_ideal_shot_noise_sensor_has_enoise_equal_eav():
    cam = flat_camera()
    e = cam.electrons()
    assert float(e["enoise"]) == pytest.approx(float(e["eav"]), rel=1e-14)
    assert float(e["density"]) == pytest.approx(1.0 / float(e["eav"]), rel=1e-14)
    ref = R.reflective_electrons(cam.spec())
    assert ref["enoise"] == pytest.approx(ref["eav"], rel=1e-14)


def test_noise_terms_squares_gain_and_interlace():
    cam = flat_camera(gain=100.0, noise_exponent=0.5)
    e = cam.electrons()  # shot noise x Nf^2 = gain
    assert float(e["enoise"]) == pytest.approx(100.0 * float(e["eav"]), rel=1e-12)
    # amplifier: variance = E_amp^2 per pixel per frame, divided by gain^2
    amp = flat_camera(read_noise_electrons=20.0, gain=4.0, noise_exponent=0.0).electrons()
    px = 1e-6 * 10.0**2 / (10e-4) ** 2
    extra = 60.0 * 20.0**2 * px / 16.0
    assert float(amp["enoise"] - amp["eav"]) == pytest.approx(extra, rel=1e-12)
    dark = flat_camera(dark_electrons=500.0).electrons()
    assert float(dark["enoise"] - dark["eav"]) == pytest.approx(60.0 * 500.0 * px, rel=1e-12)
    # electronic interlace: half the signal, density doubles; pseudo: unchanged (no amp noise)
    d0 = float(flat_camera().electrons()["density"])
    assert float(flat_camera(interlace="electronic").electrons()["density"]) == pytest.approx(
        2 * d0, rel=1e-12)
    assert float(flat_camera(interlace="pseudo").electrons()["density"]) == pytest.approx(
        d0, rel=1e-12)
    # pseudo interlace halves the amplifier variance (I_amp = 2)
    a1 = flat_camera(read_noise_electrons=20.0).electrons()
    a2 = flat_camera(read_noise_electrons=20.0, interlace="pseudo").electrons()
    assert float(a2["enoise"] - a2["eav"]) == pytest.approx(0.5 * float(a1["enoise"] - a1["eav"]),
                                                            rel=1e-12)


def test_temporal_factors_eqs_8_14_to_8_16():
    lum = 10.0
    t_eye = float(eye_integration_time_s(lum))
    d0 = float(flat_camera().electrons()["density"])
    snap = flat_camera(temporal="snapshot", frames_integrated=3.0).electrons()
    assert float(snap["density"]) == pytest.approx(d0 * t_eye / (3.0 / 60.0), rel=1e-12)
    snap_e = flat_camera(temporal="snapshot", interlace="electronic").electrons()
    # electronic interlace: 2 fields per frame, t_act = half the frame = 1/60 s
    assert float(snap_e["temporal"]) == pytest.approx(t_eye * 60.0, rel=1e-12)
    integ = flat_camera(temporal="framing-integrate", frames_integrated=8.0).electrons()
    assert float(integ["temporal"]) == pytest.approx(60 * t_eye / (8 + t_eye * 60), rel=1e-12)


def test_system_structure_and_sampling():
    cam = camera(interlace="pseudo")
    sys = cam.system()
    kinds = [c.spec()["kind"] for c in sys.v_post]
    assert "pseudo_interlace" in kinds and kinds[0] == "charge_transfer"
    # the motion MTFs (jitter, smear, vibration) are identities at 0: the core leaves them out
    assert [c.spec()["kind"] for c in active(sys.h_pre)] == ["diffraction", "detector"]
    assert float(sys.sample_pitch_h_mrad) == pytest.approx(0.1 * 10.0 / 10.0)
    assert sys.noise[0].h_filters == sys.h_post  # noise filtered after detection only


# ---------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "key, value, words",
    [
        ("f_number", 0.0, "imager.f_number"),
        ("fill_factor_h", 1.5, "imager.fill_factor_h"),
        ("fill_factor_v", 0.0, "imager.fill_factor_v"),
        ("pitch_h_um", -3.0, "imager.pitch_h_um"),
        ("gain", 0.5, "imager.gain"),
        ("cte", 1.2, "imager.cte"),
        ("interlace", "progressive", "imager.interlace"),
        ("wavelength_um", [0.5, 0.5, 0.6], "imager.wavelength_um"),
        ("target_reflectance_values", [0.1, 0.2], "imager.target_reflectance_values"),
        ("display", {"luminance_fL": 0.0}, "imager.display.luminance_fL"),
        ("display", {"luminance_fL": 5.0, "glare_fL": 6.0}, "imager.display.glare_fL"),
    ],
)
def test_invalid_config_raises_naming_parameter(key, value, words):
    cfg = dict(BASE, **{key: value})
    with pytest.raises(ParameterError) as err:
        ReflectiveCamera.validate_config(cfg)
    assert words in str(err.value)
    assert "allowed" in str(err.value) or "must" in str(err.value)


def test_invalid_constructor_values_raise_naming_field():
    cam = camera()
    with pytest.raises(ValueError, match="f_number"):
        eqx.tree_at(lambda c: c.f_number, cam, jnp.asarray(-1.0)).__check_init__()
    with pytest.raises(ValueError, match="fill_h"):
        ReflectiveCamera(**{**_fields(cam), "fill_h": 1.5})
    with pytest.raises(ValueError, match="wavelength_um"):
        ReflectiveCamera(**{**_fields(cam), "wavelength_um": tuple(reversed(cam.wavelength_um))})


def _fields(m):
    return {f.name: getattr(m, f.name) for f in dataclasses.fields(m)}


# --------------------------------------------------------------- performance checks
TASK = Task.preset("recognize-tank-truck-apc")
RANGES = jnp.array([0.5, 1.0, 2.0, 4.0])
THETA0 = {"f_number": 2.0, "focal_length_cm": 10.0, "pitch_h_um": 10.0, "gain": 1.0,
          "luminance_fL": 10.0, "illuminance_fc": 1e-3}


def _cam_from_theta(theta):
    cfg = ReflectiveCamera.validate_config(dict(BASE))
    cfg["display"] = dict(cfg["display"], luminance_fL=theta["luminance_fL"])
    for k in ("f_number", "focal_length_cm", "pitch_h_um", "gain", "illuminance_fc"):
        cfg[k] = theta[k]
    cfg["pitch_v_um"] = theta["pitch_h_um"]
    return ReflectiveCamera.from_config(cfg)


@jax.jit
def _p(theta):
    return probability(_cam_from_theta(theta), Target(3.0, 0.3), TASK, RANGES)


@pytest.mark.slow
def test_more_aperture_and_more_light_cannot_lower_p():
    p0 = np.asarray(_p(THETA0))
    assert np.all((p0 > 0) & (p0 < 1)) and np.all(np.diff(p0) < 0)
    # doubling the aperture at fixed F# (focal length x2, same pitch in um)
    p_ap = np.asarray(_p(dict(THETA0, focal_length_cm=20.0)))
    assert np.all(p_ap >= p0 - 1e-12), (p0, p_ap)
    for scale in (2.0, 10.0, 100.0):
        p_l = np.asarray(_p(dict(THETA0, illuminance_fc=1e-3 * scale)))
        assert np.all(p_l >= p0 - 1e-12), (scale, p0, p_l)
        p0 = p_l


def test_front_end_gradients_finite_and_match_finite_differences():
    """d/d(f_number, pitch, gain, luminance) of ln(noise density) + ln Hsys at a few
    frequencies: the front end's contribution to dP (the core's is tested in test_core)."""
    freq = jnp.array([0.5, 1.5, 3.0])

    def f(x):
        theta = dict(THETA0, f_number=x[0], pitch_h_um=x[1], gain=x[2], luminance_fL=x[3])
        cfg_cam = _cam_from_theta(theta)
        cam = eqx.tree_at(lambda c: (c.read_noise_electrons, c.noise_exponent), cfg_cam,
                          (jnp.asarray(30.0), jnp.asarray(0.5)))
        cam = dataclasses.replace(cam, temporal="snapshot")  # luminance enters via t_eye
        sys = cam.system()
        h = chain_mtf(sys.h_pre, freq) * chain_mtf(sys.h_post, freq)
        return jnp.log(sys.noise[0].density) + jnp.sum(jnp.log(h))

    x0 = jnp.array([2.0, 10.0, 3.0, 10.0])
    g = check_gradient_against_central_differences(f, x0, rel=1e-5, abs=1e-10)
    assert np.all(g != 0.0)


@pytest.mark.slow
def test_probability_gradient_finite():
    """Finite jax.grad of P at one range w.r.t. f_number, pitch, gain, display luminance
    (slow: differentiating the full TTP pipeline compiles for about a minute)."""

    def p(x):
        theta = dict(THETA0, f_number=x[0], pitch_h_um=x[1], gain=x[2], luminance_fL=x[3])
        return probability(_cam_from_theta(theta), Target(3.0, 0.3), TASK, jnp.array([2.0]))[0]

    x0 = jnp.array([2.0, 10.0, 3.0, 10.0])
    val, g = jax.jit(jax.value_and_grad(p))(x0)
    assert 0.0 < float(val) < 1.0
    assert np.all(np.isfinite(np.asarray(g)))
    assert float(g[0]) < 0.0 and float(g[2]) > 0.0  # slower optics hurt, gain helps


# --------------------------------------------------------------------------- parity
def _random_design(rng, k):
    illum = ["sunlight", "overcast-day", "full-moon", "quarter-moon", "starlight"][k % 5]
    refl = list(S.REFLECTANCE_PRESETS)
    pitch = float(rng.uniform(4, 30))
    height = float(rng.uniform(8, 30))
    lum = float(rng.uniform(2, 80))
    cfg = {
        "illumination": illum,
        "illuminance_fc": float(S.TYPICAL_ILLUMINANCE_FC[illum] * rng.uniform(0.3, 3)),
        "target_reflectance": refl[k % len(refl)],
        "background_reflectance": refl[(k + 2) % len(refl)],
        "optics_transmission": float(rng.uniform(0.5, 0.95)),
        "focal_length_cm": float(rng.uniform(2.0, 40.0)),
        "f_number": float(rng.uniform(1.2, 8.0)),
        "optics_blur_mrad": float(rng.uniform(0.0, 0.02)),
        "pitch_h_um": pitch,
        "pitch_v_um": pitch * float(rng.uniform(0.8, 1.25)),
        "fill_factor_h": float(rng.uniform(0.3, 1.0)),
        "fill_factor_v": float(rng.uniform(0.3, 1.0)),
        "frame_rate_hz": float(rng.uniform(15, 120)),
        "dark_electrons": float(rng.uniform(0, 2000)),
        "read_noise_electrons": float(rng.uniform(0, 100)),
        "gain": float(rng.choice([1.0, rng.uniform(1, 300)])),
        "noise_exponent": float(rng.uniform(0, 0.5)),
        "interlace": ["none", "electronic", "pseudo"][k % 3],
        "temporal": ["framing", "snapshot", "framing-integrate"][(k // 3) % 3],
        "frames_integrated": float(rng.uniform(1, 8)),
        "cte": float(rng.uniform(0.9999, 1.0)),
        "filter_cutoff": float(rng.uniform(0.7, 3.0)),
        "filter_poles": float(rng.integers(1, 5)),
        "display": {"luminance_fL": lum, "glare_fL": float(rng.uniform(0, 0.05) * lum),
                    "height_cm": height, "viewing_distance_cm": float(rng.uniform(25, 80)),
                    "spot_sigma_cm": float(rng.uniform(0, 0.02))},
    }
    return ReflectiveCamera.from_config(ReflectiveCamera.validate_config(cfg))


_curves = eqx.filter_jit(lambda sys, freq: system_curves(sys, default_grid(), frequency=freq))


def _compare_components(a, b, rel):
    assert [c["kind"] for c in a] == [c["kind"] for c in b]
    for x, y in zip(a, b):
        for key, v in x.items():
            if isinstance(v, float):
                assert v == pytest.approx(y[key], rel=rel, abs=1e-300), (x, y)
            else:
                assert v == y[key]


def test_parity_with_reference_on_random_designs():
    """20 random designs: densities, MTF specs and CTF_sys vs the numpy reference.

    Tolerances: both paths integrate the product of the piecewise-linear spectra exactly
    (JAX: Gauss-Legendre points per interval; reference: polynomial coefficients), so the
    spectral numbers agree to rounding: measured <= 1.0e-15 on densities, 5.6e-16 on the
    mean wavelength (diffraction in h_pre), 2.9e-15 on the contrast; asserted 1e-12, like
    the non-spectral MTF parameters (the same formulas). CTF_sys: the core's grid-vs-quad
    agreement (tests/reference/test_parity.py ctf_sys_h: 1e-6), measured 2.5e-8.
    """
    rng = np.random.default_rng(20260213)
    for k in range(20):
        cam = _random_design(rng, k)
        sys = cam.system()
        a = system_spec(sys)
        b = R.system_spec(cam.spec())
        for key in ("luminance_fL", "glare_fL", "magnification", "sample_pitch_h_mrad",
                    "sample_pitch_v_mrad"):
            assert a[key] == pytest.approx(b[key], rel=1e-12), key
        assert a["observer"] == pytest.approx(b["observer"])
        assert a["noise"][0]["density"] == pytest.approx(b["noise"][0]["density"], rel=1e-12)
        for chain in ("h_pre", "v_pre"):
            _compare_components(a[chain], b[chain], 1e-12)
        for chain in ("h_post", "v_post"):
            _compare_components(a[chain], b[chain], 1e-12)
        _compare_components(a["noise"][0]["h_filters"], b["noise"][0]["h_filters"], 1e-12)
        ref_e = R.reflective_electrons(cam.spec())
        assert float(cam.target_contrast()) == pytest.approx(ref_e["contrast"], rel=1e-12)
        nu = 1.0 / float(sys.sample_pitch_h_mrad)
        xi = np.array([0.05, 0.15, 0.3]) * nu
        c = _curves(sys, jnp.asarray(xi))
        ctf_j = np.asarray(ctf_sys(c)[0])
        ctf_r = ReferenceSystem(b).ctf_sys_h(xi)
        np.testing.assert_allclose(ctf_j, ctf_r, rtol=1e-6, err_msg=f"design {k}")


def test_scenario_files_load_and_contrast_matches_reflectances():
    """The three scenario TOMLs validate and build; their [target] contrast is the imager's
    Eq 6.3 reflectance contrast (to the 3 digits written in the file)."""
    from ttpjax import scenarios as SC
    from ttpjax.imagers import REGISTRY
    from ttpjax.imagers.intensifier import DirectViewI2, EBCCDCamera, I2CCDCamera

    for cls in (ReflectiveCamera, DirectViewI2, I2CCDCamera, EBCCDCamera):
        REGISTRY.setdefault(cls.TYPE, cls)  # until ttpjax.imagers registers them
    for name in ("vis-ccd-day", "i2-goggle-starlight", "i2-ccd"):
        sc = SC.load(name)
        assert float(sc.imager.target_contrast()) == pytest.approx(float(sc.target.contrast),
                                                                   abs=6e-4)
    moon = SC.load("i2-goggle-starlight", ['imager.illumination="quarter-moon"'])
    assert float(moon.imager.illumination_scale) == pytest.approx(1e-3)
