"""Thermal front end (TR-230 Part 9): delta, SN_det/NETD, limits, monotonicity, validation,
gradients and JAX-vs-reference parity (ttpjax/reference/imagers_thermal.py)."""

import dataclasses

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import ttpjax  # noqa: E402
from ttpjax.display import Display  # noqa: E402
from ttpjax.grids import default_grid  # noqa: E402
from ttpjax.imagers.thermal import (  # noqa: E402
    ThermalImager,
    delta_planck,
    planck_derivative,
    staring_imager,
)
from ttpjax.params import ParameterError  # noqa: E402
from ttpjax.reference import imagers_thermal as RT  # noqa: E402
from ttpjax.reference.model import ReferenceSystem  # noqa: E402
from ttpjax.system import system_spec  # noqa: E402

GRID = default_grid()
TASK = ttpjax.Task.preset("identify-12-target")
RANGES = jnp.array([0.5, 1.0, 2.0, 3.0, 5.0])


def _sanity(**kw):
    """docs/model.md section 7 sanity design: F/2, 22 cm, 30 um, 100 % fill, D* 1e11, 3-5 um."""
    args = dict(f_number=2.0, focal_length_cm=22.0, pitch_um=30.0,
                dstar_cm_sqrtHz_per_W=1e11, optics_transmission=0.8,
                display=Display(5.0, height_cm=15.0, viewing_distance_cm=38.1,
                                reconstruction="bilinear"))
    args.update(kw)
    return staring_imager(**args)


def _fields(module):
    return {f.name: getattr(module, f.name) for f in dataclasses.fields(module)}


@eqx.filter_jit
def _curves(system, xi):
    return ttpjax.system_curves(system, GRID, frequency=xi)


# ----------------------------------------------------------------------------- radiometry
def test_delta_flat_bands_match_model_md():
    assert float(delta_planck([3.0, 5.0], [1.0, 1.0])) == pytest.approx(6.8e-6, rel=0.01)
    assert float(delta_planck([8.0, 12.0], [1.0, 1.0])) == pytest.approx(6.3e-5, rel=0.01)


def test_planck_derivative_matches_finite_difference_of_planck():
    lam = np.array([3.0, 4.0, 10.0])

    def planck(t):
        x = RT.PLANCK_C2 / (lam * t)
        return RT.PLANCK_C1 / (lam**5 * np.expm1(x))

    fd = (planck(300.001) - planck(299.999)) / 0.002
    np.testing.assert_allclose(np.asarray(planck_derivative(lam, 300.0)), fd, rtol=1e-7)


def test_delta_tabulated_response_matches_reference_quad():
    rng = np.random.default_rng(3)
    for _ in range(4):
        lam = np.sort(rng.uniform(2.5, 13.0, 6))
        s = rng.uniform(0.0, 1.0, 6)
        assert float(delta_planck(lam, s)) == pytest.approx(RT.delta_planck(lam, s), rel=1e-10)


def test_sn_det_and_netd_sanity_check():
    im = _sanity()
    assert float(im.sn_det()) == pytest.approx(1.66e3, rel=0.05)
    assert float(im.netd_K()) == pytest.approx(0.017, rel=0.05)  # datasheet NETD at 60 Hz
    assert float(im.netd_K()) == pytest.approx(RT.thermal_netd_K(im.spec()), rel=1e-10)
    assert float(im.gamma_det()) == pytest.approx(1.0 / float(im.sn_det()) ** 2, rel=1e-12)


def test_netd_scales_as_fnumber_squared_over_dstar_fo_eta():
    base = _sanity()
    # Gamma_det^(1/2) (noise per sqrt(s mrad^2)) ~ F#^2 / (D* Fo eta)
    changed = _sanity(f_number=3.0, dstar_cm_sqrtHz_per_W=4e10, focal_length_cm=30.0,
                      fill_factor=0.5)
    expect = (3.0 / 2.0) ** 2 * (1e11 / 4e10) * (22.0 / 30.0) * (1.0 / 0.5)
    ratio = float(jnp.sqrt(changed.gamma_det() / base.gamma_det()))
    assert ratio == pytest.approx(expect, rel=1e-10)
    # per-pixel NETD at a fixed pitch: the 1/Fo cancels against the pixel solid angle
    pix = _sanity(f_number=3.0, dstar_cm_sqrtHz_per_W=5e10)
    assert float(pix.netd_K() / base.netd_K()) == pytest.approx(2.25 * 2.0, rel=1e-10)
    # integration time enters eta_stare as sqrt(t_int T_CCD)
    short = _sanity(integration_time_s=1.0 / 240.0)
    assert float(short.netd_K() / base.netd_K()) == pytest.approx(2.0, rel=1e-10)


def test_parallel_scan_efficiency_matches_equivalent_staring():
    # Eq 9.18 with N_det = all pixels, FOV = pixels x pitch / Fo and eta_scan = t_int T_CCD
    # is Eq 9.17.
    stare = _sanity(integration_time_s=0.5 / 60.0)
    fields = _fields(stare)
    fields.update(scan="parallel", scan_efficiency=0.5, n_detectors=256.0 * 256.0)
    scan = ThermalImager(**fields)
    assert float(scan.efficiency()) == pytest.approx(float(stare.efficiency()), rel=1e-12)
    assert RT.thermal_efficiency(scan.spec()) == pytest.approx(float(stare.efficiency()),
                                                               rel=1e-12)


# ----------------------------------------------------------------------------- limits
def test_zero_noise_recovers_eye_and_blur_only_ctf():
    # D* = 1e40 is far outside the physical table (<= 1e16): the limit is set with tree_at,
    # which does not run the construction checks
    quiet = eqx.tree_at(lambda m: m.dstar_cm_sqrtHz_per_W, _sanity(), jnp.asarray(1e40))
    xi = jnp.array([0.3, 1.0, 2.0, 3.0])
    c = _curves(quiet.system(), xi)
    ctf_h, ctf_v = ttpjax.ctf_sys(c)
    np.testing.assert_allclose(np.asarray(ctf_h), np.asarray(c.ctf_eye / jnp.abs(c.mtf_h)),
                               rtol=1e-12)
    np.testing.assert_allclose(np.asarray(ctf_v), np.asarray(c.ctf_eye / jnp.abs(c.mtf_v)),
                               rtol=1e-12)
    noisy = _curves(_sanity().system(), xi)
    assert np.all(np.asarray(ttpjax.ctf_sys(noisy)[0]) > np.asarray(ctf_h))


# ----------------------------------------------------------------------------- monotonicity
ATM = ttpjax.Atmosphere.from_transmission(0.85)
BASE = _sanity()
TARGET = BASE.target(3.11, 2.0)


def _p_of(x):
    """P at RANGES for the sanity design with (F#, pitch, D*, Fo, tau) = x; P(2 km) first."""
    f_number, pitch, dstar, fo, tau = x
    im = eqx.tree_at(
        lambda m: (m.f_number, m.pitch_h_um, m.pitch_v_um, m.detector_h_um, m.detector_v_um,
                   m.dstar_cm_sqrtHz_per_W, m.focal_length_cm, m.optics_transmission,
                   m.fov_h_mrad, m.fov_v_mrad),
        BASE, (f_number, pitch, pitch, pitch, pitch, dstar, fo, tau,
               256 * 0.1 * pitch / fo, 256 * 0.1 * pitch / fo))
    p = ttpjax.probability(im, TARGET, TASK, RANGES, atmosphere=ATM)
    return p[2], p


# one compiled function serves the gradient test and every monotonicity check
_P_AND_GRAD = eqx.filter_jit(jax.value_and_grad(_p_of, has_aux=True))
X0 = jnp.array([2.0, 30.0, 1e11, 22.0, 0.8])


def _p(x):
    return np.asarray(_P_AND_GRAD(jnp.asarray(x, float))[0][1])


@pytest.mark.slow
def test_physical_monotonicity_of_probability():
    p0 = _p(X0)
    assert np.all((p0 > 0.0) & (p0 < 1.0))
    # doubling the aperture at fixed F# (focal length doubles; same FPA and display)
    assert np.all(_p(X0.at[3].set(44.0)) >= p0 - 1e-12)
    # halving D* cannot raise P
    assert np.all(_p(X0.at[2].set(5e10)) <= p0 + 1e-12)
    # lower optics transmission cannot raise P
    assert np.all(_p(X0.at[4].set(0.4)) <= p0 + 1e-12)


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "changes, name",
    [
        ({"f_number": -1.0}, "f_number"),
        ({"focal_length_cm": 0.0}, "focal_length_cm"),
        ({"dstar_cm_sqrtHz_per_W": -1e11}, "dstar_cm_sqrtHz_per_W"),
        ({"optics_transmission": 1.5}, "optics_transmission"),
        ({"detector_h_um": 31.0}, "detector_h_um"),
        ({"wavelength_um": (5.0, 3.0)}, "wavelength_um"),
        ({"integration_time_s": 0.1}, "integration_time_s"),
        ({"scn_tmp_K": 0.0}, "scn_tmp_K"),
        ({"boost_gain": 0.5}, "boost_gain"),
    ],
)
def test_invalid_physical_inputs_raise_naming_the_parameter(changes, name):
    im = _sanity()
    fields = _fields(im)
    fields.update(changes)
    with pytest.raises(ValueError, match=name):
        ThermalImager(**fields)


def _cfg(**kw):
    cfg = {"f_number": 2.0, "focal_length_cm": 22.0, "pitch_um": 30.0,
           "dstar_cm_sqrtHz_per_W": 1e11, "display": {"luminance_fL": 5.0}}
    cfg.update(kw)
    return cfg


@pytest.mark.parametrize(
    "changes, name",
    [
        ({"fill_factor": 1.5}, "fill_factor"),
        ({"fill_factor": 0.0}, "fill_factor"),
        ({"detector_um": 40.0}, "detector"),
        ({"f_number": 0.0}, "f_number"),
        ({"band_um": [5.0, 3.0]}, "band_um"),
        ({"wavelength_um": [3.0, 4.0, 3.5], "spectral_response": [1, 1, 1]}, "wavelength_um"),
        ({"aperture_mm": 110.0}, "aperture_mm"),
        ({"fnumber": 2.0}, "f_number"),
        ({"integration_time_s": 0.05}, "integration_time_s"),
        ({"scan": "parallel"}, "n_detectors"),
    ],
)
def test_invalid_config_raises_parameter_error(changes, name):
    with pytest.raises(ParameterError, match=name):
        ThermalImager.validate_config(_cfg(**changes))


def test_config_round_trip_and_aperture_form():
    cfg = ThermalImager.validate_config(_cfg(fill_factor=0.5))
    im = ThermalImager.from_config(cfg)
    assert float(im.detector_h_um) == pytest.approx(15.0)
    assert float(im.fov_v_mrad) == pytest.approx(256 * 0.1 * 30.0 / 22.0)
    alt = ThermalImager.from_config(ThermalImager.validate_config(
        {k: v for k, v in _cfg(aperture_mm=110.0).items() if k != "f_number"}))
    assert float(alt.f_number) == pytest.approx(2.0)


# ----------------------------------------------------------------------------- gradients
@pytest.mark.slow
def test_gradient_of_probability_is_finite(debug_nans):
    (val, _), g = _P_AND_GRAD(X0)
    assert 0.0 < float(val) < 1.0
    g = np.asarray(g)
    assert np.all(np.isfinite(g))
    # slower optics and coarser pitch hurt; better detectors, longer focal length help
    assert g[0] < 0.0 and g[1] < 0.0 and g[2] > 0.0 and g[3] > 0.0 and g[4] > 0.0
    h = 1e-4
    fd = (_P_AND_GRAD(X0.at[0].add(h))[0][0] - _P_AND_GRAD(X0.at[0].add(-h))[0][0]) / (2 * h)
    assert g[0] == pytest.approx(float(fd), rel=1e-3)


# ----------------------------------------------------------------------------- parity
def _random_design(rng):
    band = [(3.0, 5.0), (8.0, 12.0), (3.4, 4.8)][rng.integers(3)]
    pitch = rng.uniform(12.0, 40.0)
    ppix = int(rng.integers(128, 1024))
    return staring_imager(
        f_number=rng.uniform(1.0, 6.0),
        focal_length_cm=rng.uniform(5.0, 60.0),
        pitch_um=pitch,
        fill_factor=rng.uniform(0.2, 1.0),
        dstar_cm_sqrtHz_per_W=10 ** rng.uniform(9.5, 11.5),
        optics_transmission=rng.uniform(0.4, 1.0),
        band_um=band,
        pixels=(ppix, ppix),
        scn_tmp_K=rng.uniform(1.0, 20.0),
        frame_rate_hz=rng.uniform(30.0, 120.0),
        display=Display(rng.uniform(1.0, 20.0), height_cm=rng.uniform(8.0, 30.0),
                        viewing_distance_cm=rng.uniform(30.0, 80.0),
                        spot_sigma_cm=rng.uniform(0.0, 0.03), reconstruction="bilinear"),
        boost_gain=rng.uniform(1.0, 3.0),
        jitter_rms_mrad=rng.uniform(0.0, 0.05),
    )


def test_system_matches_reference_on_random_designs():
    # Same System from both paths: noise density and component specs agree to rounding;
    # CTF_sys agrees to the JAX grid's quadrature error (384-node log grid against adaptive
    # quad: < 1e-5 here, where every integrand is smooth; 2e-4 leaves a margin for the
    # boosted chains whose peak the grid resolves to ~1e-5).
    rng = np.random.default_rng(20240603)
    worst = 0.0
    for _ in range(20):
        im = _random_design(rng)
        sys = im.system()
        js, rs = system_spec(sys), RT.thermal_system_spec(im.spec())
        assert js["noise"][0]["density"] == pytest.approx(rs["noise"][0]["density"], rel=1e-9)
        assert js["magnification"] == pytest.approx(rs["magnification"], rel=1e-12)
        for chain in ("h_pre", "h_post", "v_pre", "v_post"):
            assert [c["kind"] for c in js[chain]] == [c["kind"] for c in rs[chain]]
        nyq = 0.5 / js["sample_pitch_h_mrad"]
        xi = np.array([0.1, 0.4, 0.8, 1.2]) * nyq
        ref = ReferenceSystem(rs)
        r_h, r_v = ref.ctf_sys_h(xi), ref.ctf_sys_v(xi)
        c = _curves(sys, jnp.asarray(xi))
        j_h, j_v = (np.asarray(a) for a in ttpjax.ctf_sys(c))
        ok = r_h < 1e3
        err = max(np.max(np.abs(j_h[ok] / r_h[ok] - 1.0), initial=0.0),
                  np.max(np.abs(j_v[ok] / r_v[ok] - 1.0), initial=0.0))
        worst = max(worst, err)
        assert err < 2e-4, (im.spec(), j_h, r_h)
    assert worst < 2e-4


def test_scenarios_load_and_match_reference():
    from ttpjax import scenarios
    from ttpjax.imagers import REGISTRY

    REGISTRY.setdefault("thermal", ThermalImager)  # until the lead registers the front end
    for name in ("exp25-mwir", "exp36-mwir", "lwir-staring"):
        sc = scenarios.load(name)
        assert isinstance(sc.imager, ThermalImager)
        rs = RT.thermal_system_spec(sc.imager.spec())
        js = system_spec(sc.imager.system())
        assert js["noise"][0]["density"] == pytest.approx(rs["noise"][0]["density"], rel=1e-9)
        assert float(sc.target.contrast) == pytest.approx(
            float(sc.imager.target(1.0, 4.0 if name == "lwir-staring" else 4.1).contrast))
    sc = scenarios.load("exp36-mwir", ["imager.fill_factor=0.04"])
    assert float(sc.imager.detector_h_um) == pytest.approx(1.0)


def test_thermal_eye_field_does_not_depend_on_focal_length():
    from ttpjax.config_paths import set_value
    from ttpjax.scenarios import build, load_config

    cfg = load_config("exp25-mwir")
    obs = {fo: build(set_value(cfg, "imager.focal_length_cm", fo)).imager.observer.field_deg
           for fo in (11.0, 22.0, 44.0)}
    assert len({float(v) for v in obs.values()}) == 1
    im = build(cfg).imager
    want = im.display.field_deg(float(im.fov_h_mrad / im.fov_v_mrad))
    assert float(obs[22.0]) == pytest.approx(float(want), rel=1e-15)
