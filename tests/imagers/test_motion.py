"""Line-of-sight motion in every front end: jitter, smear, vibration (ttpjax.imagers._motion).

Checks: at 0 the motion keys leave a scenario's compiled model as it was (every motion
component is an identity, so the core's structure is the one without them); with motion
each front end's JAX chains equal the reference path's (its own spec builders, numpy
sinc and scipy's J0); the smear time is the front end's integration (or dwell) time; bad
values fail with the key and its range; and P at a fixed range falls as the smear grows
(a physical law: a longer smear blurs more), on the reference path by default and through
the compiled JAX model in the slow suite.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax  # noqa: F401  (x64)
from tests.imagers.test_gradients import ebccd_config, reference_performance
from ttpjax import scenarios
from ttpjax.config_paths import set_value
from ttpjax.grids import make_grid
from ttpjax.params import ParameterError
from ttpjax.reference import imagers_reflective as RR
from ttpjax.reference import imagers_thermal as RT
from ttpjax.reference.mtf import chain_from_specs
from ttpjax.system import chain_mtf, structure, system_spec

FINE = make_grid(2048)
MOTION = {"smear_rate_h_mrad_per_s": 30.0, "smear_rate_v_mrad_per_s": 12.0,
          "vibration_h_mrad": 0.02, "vibration_v_mrad": 0.05, "jitter_rms_mrad": 0.01}


def parallel_config():
    """lwir-staring as a parallel scan: 240 rows of 4 TDI detectors (N_det = 960) over a
    field of exactly 240 pitches (0.075 mrad each: 18 mrad), 640 pitches wide (48 mrad), so
    the dwell time is 4 single-detector dwells."""
    raw = scenarios.read("lwir-staring")
    im = {k: v for k, v in raw["imager"].items() if k != "integration_time_s"}
    mrad_in_deg = 180.0 / (1000.0 * np.pi)
    im.update(scan="parallel", n_detectors=960, scan_efficiency=0.6, pixels_v=240,
              fov_h_deg=48.0 * mrad_in_deg, fov_v_deg=18.0 * mrad_in_deg)
    return scenarios.validate_config(dict(raw, name="lwir-parallel", imager=im))


CONFIGS = {
    "reflective": lambda: scenarios.load_config("vis-ccd-day"),
    "i2-direct": lambda: scenarios.load_config("i2-goggle-starlight"),
    "i2-ccd": lambda: scenarios.load_config("i2-ccd"),
    "ebccd": ebccd_config,
    "thermal-staring": lambda: scenarios.load_config("lwir-staring"),
    "thermal-parallel": parallel_config,
    "laser-gated": lambda: scenarios.load_config("lrg-speckle"),
}
# a direct-view tube has no integration time (the eye integrates), the gated imager's pulse
# is nanoseconds: jitter only
NO_SMEAR = {"i2-direct", "laser-gated"}
RANGE_KM = 3.0  # the laser-gated imager's System depends on range
THERMAL = {"thermal-staring", "thermal-parallel"}  # they had jitter_rms_mrad already


def _with(cfg, values):
    for k, v in values.items():
        cfg = set_value(cfg, f"imager.{k}", v)
    return cfg


def _motion_for(name):
    return {"jitter_rms_mrad": MOTION["jitter_rms_mrad"]} if name in NO_SMEAR else MOTION


def _system(imager):
    return imager.system_at(RANGE_KM) if imager.range_dependent else imager.system()


def _reference_spec(imager):
    spec = imager.spec()
    if spec["type"] == "laser-gated":
        return RT.laser_gated_system_spec(spec, RANGE_KM)
    return RT.thermal_system_spec(spec) if spec["type"] == "thermal" else RR.system_spec(spec)


@pytest.mark.parametrize("name", CONFIGS)
def test_zero_motion_is_the_model_without_it(name):
    cfg = CONFIGS[name]()
    zeros = {k: 0.0 for k in _motion_for(name) if not (name in THERMAL and k.startswith("jit"))}
    base = _system(scenarios.build(cfg).imager)
    given = _system(scenarios.build(_with(cfg, zeros)).imager)
    # the same kept components and peak search, and the same numbers everywhere
    assert structure(given) == structure(base)
    assert system_spec(given) == system_spec(base)


@pytest.mark.parametrize("name", CONFIGS)
def test_motion_chains_match_the_reference_path(name):
    imager = scenarios.build(_with(CONFIGS[name](), _motion_for(name))).imager
    sys = _system(imager)
    ref = _reference_spec(imager)
    f = np.linspace(0.0, 3.0 / float(sys.sample_pitch_h_mrad or 0.1), 97)
    for chain in ("h_pre", "v_pre"):
        got = np.asarray(chain_mtf(getattr(sys, chain), jnp.asarray(f)))
        want = chain_from_specs(ref[chain])(f)
        # closed forms on both sides; J0: series/Hankel vs scipy, within 5e-11 absolute
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)
    kinds = {c.spec()["kind"] for c in sys.h_pre if not type(c).is_identity(c)}
    assert ("smear" in kinds and "vibration" in kinds) is (name not in NO_SMEAR)
    # the noise that enters after the pre-noise chain is not blurred by the motion
    for src in sys.noise:
        assert not {c.spec()["kind"] for c in src.h_filters} & {"smear", "vibration"}


def test_smear_time_is_the_integration_or_dwell_time():
    reflective = scenarios.build(CONFIGS["reflective"]()).imager
    assert float(reflective.smear_time_s()) == 1.0 / float(reflective.frame_rate_hz)
    i2ccd = scenarios.build(CONFIGS["i2-ccd"]()).imager
    assert float(i2ccd.smear_time_s()) == 1.0 / float(i2ccd.frame_rate_hz)
    staring = scenarios.build(CONFIGS["thermal-staring"]()).imager
    assert float(staring.smear_time_s()) == 0.002  # lwir-staring's integration_time_s
    # parallel scan: the image crosses one detector's width (Hdet/Fo) in
    # eta_scan (Hdet/Fo) / (FOV_H T_CCD), and 960 / 240 = 4 TDI detectors see it in turn
    scan = scenarios.build(CONFIGS["thermal-parallel"]()).imager
    det_h_mrad = 0.1 * float(scan.detector_h_um) / float(scan.focal_length_cm)
    one = 0.6 * det_h_mrad / (float(scan.fov_h_mrad) * float(scan.frame_rate_hz))
    assert float(scan.smear_time_s()) == pytest.approx(4.0 * one, rel=1e-12)
    assert RT.thermal_smear_time_s(scan.spec()) == pytest.approx(4.0 * one, rel=1e-12)


@pytest.mark.parametrize("key, value", [("smear_rate_h_mrad_per_s", -1.0),
                                        ("vibration_v_mrad", -0.1),
                                        ("smear_rate_v_mrad_per_s", 2e5)])
@pytest.mark.parametrize("scenario", ["vis-ccd-day", "lwir-staring"])
def test_bad_motion_values_name_the_key_and_range(scenario, key, value):
    raw = set_value(scenarios.read(scenario), f"imager.{key}", value, create=True)
    with pytest.raises(ParameterError, match=rf"imager\.{key}.*(0 <= value|<= 100000)"):
        scenarios.validate_config(raw)


def test_direct_view_takes_jitter_but_no_smear():
    raw = set_value(scenarios.read("i2-goggle-starlight"), "imager.smear_rate_h_mrad_per_s",
                    1.0, create=True)
    with pytest.raises(ParameterError, match="smear_rate_h_mrad_per_s"):
        scenarios.validate_config(raw)


SMEAR_RATES = (0.0, 80.0, 160.0)  # mrad/s over lwir-staring's 2 ms: 0 to 0.32 mrad


def test_probability_falls_as_smear_grows_reference_path():
    cfg = CONFIGS["thermal-staring"]()
    p = [float(reference_performance(_with(cfg, {"smear_rate_h_mrad_per_s": r}), [4.0])
               ["probability"][0]) for r in SMEAR_RATES]
    assert np.all(np.diff(p) < 0.0), p
    assert p[0] == float(reference_performance(cfg, [4.0])["probability"][0])


@pytest.mark.slow
def test_probability_falls_as_smear_grows_jax_path():
    cfg = CONFIGS["thermal-staring"]()

    def prob(rate):
        sc = scenarios.build(_with(cfg, {"smear_rate_h_mrad_per_s": rate}))
        return ttpjax.evaluate(sc.imager, sc.target, sc.task, jnp.asarray([4.0]),
                               atmosphere=sc.atmosphere).probability[0]

    def prob_fine(rate):
        sc = scenarios.build(_with(cfg, {"smear_rate_h_mrad_per_s": rate}))
        return ttpjax.evaluate(sc.imager, sc.target, sc.task, jnp.asarray([4.0]),
                               atmosphere=sc.atmosphere, grid=FINE).probability[0]

    rates = jnp.asarray(SMEAR_RATES)
    p = np.asarray(jax.jit(jax.vmap(prob))(rates))
    assert np.all(np.diff(p) < 0.0), p
    want = [float(reference_performance(_with(cfg, {"smear_rate_h_mrad_per_s": r}), [4.0])
                  ["probability"][0]) for r in SMEAR_RATES]
    # Default grid: a smear of up to 0.32 mrad (4 pixels) puts sinc zeros inside the band,
    # where sqrt(C/CTF_sys) has a cusp; measured TTP_H error 7e-4, P 1.0e-4 at 160 mrad/s.
    np.testing.assert_allclose(p, want, rtol=0, atol=3e-4)
    # On 2048 nodes the cusps are resolved: the parity registry's probability tolerance
    # (tests/reference/test_parity.py)
    fine = np.asarray(jax.jit(jax.vmap(prob_fine))(rates))
    np.testing.assert_allclose(fine, want, rtol=0, atol=2e-5)
