"""Gradient registry: every freeable parameter of every front end against the reference path.

For each front end (one scenario each: generic, reflective, image intensifier direct view,
I2-CCD, EBCCD, thermal staring, parallel scan and staring given by its NETD, laser
range-gated) the registry
:data:`FRONT_ENDS` lists every parameter that the design layer lets a user free
(:func:`freeable`, derived from ``ttpjax.design.check_params`` over every numeric key of
the validated scenario) either as a check, with its finite-difference step, tolerance and
reason, or as an exclusion with its reason; :func:`test_registry_covers_every_freeable_key`
fails when a key has neither, so a new parameter cannot be skipped silently.

A check compares the exact gradient of the design layer (``ttpjax.design.gradient``:
reverse mode through ``Problem``, on a 2048-node grid) with second-order central
differences of ``ttpjax.design.reference_objective`` (the numpy reference path: numpy front
ends, adaptive quadrature, brentq band edges and range solves) at the tight reference
tolerances of the ``tight_reference`` fixture (epsrel 1e-13). Objective: P at a fixed range
where P is mid-range for every parameter, and range@0.5 (R50, the implicit derivative of
the range solve) for the parameters in ``r50``. The point is the scenario's design, moved
(``moved``) where a value sits on a domain limit or a switch, with the reason.

Error budget of the default check (``STEP`` 1e-4 relative, ``RTOL`` 1e-5): truncation
~STEP^2 = 1e-8, reference quadrature noise ~1e-13 / 1e-4 = 1e-9, the JAX grid ~1e-7..1e-6
in derivatives (tests/imagers/test_gradients.py).

Two rows see a scenario through atmospheric turbulence (``thermal-turbulent``,
``laser-gated-turbulent``): Cn^2 and the optics' aperture and wavelength, on P and R50.

The default run checks two of the generic front end's parameters (the cheapest reference
path, with a compiled model that another default test shares); the whole registry is
``slow``.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

import ttpjax  # noqa: F401  (x64)
from tests.imagers.test_gradients import ebccd_config
from ttpjax import design, scenarios
from ttpjax.config_paths import numeric_paths
from ttpjax.grids import make_grid
from ttpjax.params import ParameterError

FINE = make_grid(2048)
STEP = 1e-4  # relative central-difference step
RTOL = 1e-5
DEFAULT_REASON = ("truncation ~STEP^2 = 1e-8, reference noise ~1e-9, the JAX grid "
                  "~1e-7..1e-6 in derivatives; worst measured 1.4e-6 (i2-ccd phosphor "
                  "wavelength), 1.3e-6 (laser-gated magnification_per_m)")


@dataclasses.dataclass(frozen=True)
class Check:
    """One gradient check: relative FD step, relative tolerance and its reason."""

    step: float = STEP
    rtol: float = RTOL
    reason: str = DEFAULT_REASON
    zero: bool = False  # the objective does not depend on it at this point: both exactly 0


CHECK = Check()


@dataclasses.dataclass(frozen=True)
class FrontEnd:
    """A front end's registry row: its scenario config, the point (moves off limits and
    switches, with reasons), the range of the P objective, the checks, the exclusions and
    the parameters also checked on range@0.5."""

    config: object  # () -> validated config
    range_km: float
    checks: dict
    excluded: dict
    moved: dict = dataclasses.field(default_factory=dict)  # path -> (value, reason)
    r50: tuple = ()


# --------------------------------------------------------------------------- configs


def parallel_scan_config():
    """lwir-staring as a parallel-scan imager (Eq 9.18): 480 detectors, a 5 um
    scan-direction blur, its 2.75 x 2.2 deg field (no scenario file ships a scanning
    imager)."""
    raw = scenarios.read("lwir-staring")
    im = {k: v for k, v in raw["imager"].items() if k != "integration_time_s"}
    im.update(scan="parallel", n_detectors=480, scan_efficiency=0.75, scan_blur_um=5.0,
              fov_h_deg=2.75, fov_v_deg=2.2)
    return scenarios.validate_config(dict(raw, name="lwir-parallel", imager=im))


def scenario(name):
    return lambda: scenarios.load_config(name)


def netd_config():
    """lwir-staring given by its datasheet NETD (imager.netd_mK, 17.75 mK: about the NETD of
    its D*, 17.76 mK) instead of D*."""
    raw = scenarios.read("lwir-staring")
    im = {k: v for k, v in raw["imager"].items() if k != "dstar_cm_sqrtHz_per_W"}
    return scenarios.validate_config(dict(raw, name="lwir-netd", imager=dict(im, netd_mK=17.75)))


def freeable(config):
    """Every key the design layer lets a user free in ``config``: the numeric keys of the
    whole scenario (``config_paths.numeric_paths``) that ``design.check_params`` accepts."""
    out = []
    for p in numeric_paths(config, None):
        try:
            design.check_params(config, [p])
        except ParameterError:
            continue
        out.append(p)
    return out


# --------------------------------------------------------------------------- reasons

RANGES = "the scenario's table of ranges: an objective at a fixed range does not read it"
CORE = ("a core input (display, observer, target, atmosphere, task, enhancement): the same "
        "ttpjax.display / system / performance code for every front end, checked on the "
        "generic front end, whose reference evaluation is the cheapest")
AUTO_MAGNIFICATION = ("0 selects the magnification from the display geometry "
                      "(ttpjax.display): a switch, not a continuous value")
CHANCE = "the objectives use the model probability with chance removed: P does not read it"
SCN_TIED = ("the same quantity as imager.scn_tmp_K (design.parameters.TIED_KEYS): freeing "
            "it sets both, checked as imager.scn_tmp_K")


def core_exclusions(config, keep=()):
    """Every freeable non-imager key and every display/observer key, as CORE (RANGES for
    the ranges table), except ``keep``."""
    out = {}
    for p in freeable(config):
        if p in keep:
            continue
        if p.startswith("ranges."):
            out[p] = RANGES
        elif not p.startswith("imager.") or p.startswith(("imager.display.",
                                                           "imager.observer.")):
            out[p] = CORE
    return out


def _checks(paths, **special):
    """{path: CHECK} for ``paths``, with ``special`` {name: Check} overrides keyed by the
    leaf name."""
    return {p: special.get(p.split(".")[-1], CHECK) for p in paths}


# --------------------------------------------------------------------------- registry

_GENERIC = scenario("report-4.5")
_REFLECTIVE = scenario("vis-ccd-day")
_I2 = scenario("i2-goggle-starlight")
_I2CCD = scenario("i2-ccd")
_THERMAL = scenario("lwir-staring")
_LRG = scenario("lrg-speckle")


def turbulent(name, **atmosphere):
    """A scenario seen through turbulence: its ``[atmosphere]`` with ``atmosphere`` added."""
    def config():
        raw = scenarios.read(name)
        raw["atmosphere"] = dict(raw.get("atmosphere", {}), **atmosphere)
        return scenarios.validate_config(raw)
    return config


# lwir-staring under strong short-exposure turbulence (r0 = 17 cm at 3 km and its 10 um
# centroid, D = 10 cm); lrg-speckle (range dependent already) under a long exposure (r0 =
# 15 cm at 3 km and 1.57 um, D = 12.5 cm)
_THERMAL_TURBULENT = turbulent("lwir-staring", turbulence="short", cn2_m23=1e-13)
_LRG_TURBULENT = turbulent("lrg-speckle", turbulence="long", cn2_m23=3e-15)
TURBULENCE_READS = ("turbulence reads the optics' wavelength and aperture only (f_number, "
                    "focal_length_cm; aperture_mm); the key's other paths are checked on the "
                    "front end without turbulence")

I2_SHARED = ("the photocathode, objective and tube code of the intensifiers "
             "(ttpjax.imagers.intensifier), checked on i2-direct")
CCD_SHARED = ("the CCD stage shared with the reflective camera (ttpjax.imagers.reflective), "
              "checked on reflective")
THERMAL_SHARED = ("the thermal code that staring and parallel scan share "
                  "(ttpjax.imagers.thermal), checked on thermal-staring")
WEAK_NOISE = Check(step=1e-2, rtol=1e-5, reason=(
    "P's elasticities to a daytime CCD's dark current, read noise and the frame rate that "
    "weights them are ~1e-8..1e-7: a 1e-4 step moves P by ~1e-13..1e-12, where the "
    "reference's rounding is 1e-4..1e-6 of the difference (measured 5.2e-5, 7.0e-6 and "
    "8.2e-6 at that step); they enter through a tiny share of the noise, so a 1e-2 step "
    "keeps the truncation small (measured 9.4e-7, 1.4e-7 and 1.3e-7)"))
ZERO_LIMIT = "0 is the lower limit of its domain: a relative step there is empty"
MOTION_SHARED = ("the line-of-sight motion of the CCD read-out that I2-CCD and EBCCD share "
                 "(ttpjax.imagers.intensifier, reference _ccd_system), checked on i2-ccd")
MOTION_KEYS = ("jitter_rms_mrad", "smear_rate_h_mrad_per_s", "smear_rate_v_mrad_per_s",
               "vibration_h_mrad", "vibration_v_mrad")


def motion_moved(jitter, smear_h, smear_v, vibration_h, vibration_v):
    """``moved`` entries for the motion keys (0, their default, is their domain limit),
    each about a fifth to a half of a pixel of blur."""
    return {f"imager.{k}": (v, ZERO_LIMIT) for k, v in zip(
        MOTION_KEYS, (jitter, smear_h, smear_v, vibration_h, vibration_v)) if v is not None}


def zero(reason):
    """A check that both derivatives are exactly 0 (the key does not enter at the point)."""
    return Check(zero=True, reason=reason)


CTE = Check(step=2e-6, rtol=1e-5, reason="cte 0.99999 lies 1e-5 below its limit 1: a "
            "relative step of 2e-6 stays inside; " + DEFAULT_REASON)

FRONT_ENDS = {
    "generic": FrontEnd(
        config=_GENERIC, range_km=2.75,
        moved={"imager.display.glare_fL": (0.5, ZERO_LIMIT),
               "imager.display.spot_sigma_cm": (0.01, ZERO_LIMIT)},
        checks=_checks([
            "imager.h_pre[0].coef_mrad2", "imager.h_post[0].coef_mrad2",
            "imager.v_pre[0].coef_mrad2", "imager.v_post[0].coef_mrad2",
            "imager.noise_psd_fL2_s_mrad2", "imager.contrast_gain",
            "imager.sample_pitch_h_mrad", "imager.sample_pitch_v_mrad",
            "imager.display.luminance_fL", "imager.display.height_cm",
            "imager.display.viewing_distance_cm", "imager.display.magnification",
            "imager.display.glare_fL", "imager.display.spot_sigma_cm",
            "imager.observer.field_deg", "target.size_m", "target.contrast", "task.v50",
            "atmosphere.transmission_per_km", "atmosphere.sky_to_ground"],
            spot_sigma_cm=zero("the generic imager's post-noise MTFs are its h_post/v_post "
                               "tables: the display spot is not added to them"),
            field_deg=zero("report-4.5's eye is the 5 fL fit (Eqs 4.18-4.20), which has no "
                           "field of view"),
            viewing_distance_cm=zero("the display geometry sets the magnification only when "
                                     "display.magnification is not given; report-4.5 "
                                     "gives it"),
            height_cm=zero("the display height sets the observer's field of view only when "
                           "observer.field_deg is not given; report-4.5 gives it")),
        excluded={"enhancement.display_contrast": "enhancement mode 'none': not read",
                  "ranges.start_km": RANGES, "ranges.stop_km": RANGES},
        # R50 of this front end: tests/design/test_sensitivity.py (range@0.5, slow)
    ),
    "reflective": FrontEnd(
        config=_REFLECTIVE, range_km=4.5,
        moved={"imager.optics_blur_mrad": (0.02, ZERO_LIMIT),
               "imager.frames_integrated": (2.0, "1 is the lower limit of its domain"),
               "imager.gain": (2.0, "1 is the lower limit of its domain"),
               # 0.099 mrad pixels, 1/60 s: smear 0.05 and 0.033 mrad
               **motion_moved(0.02, 3.0, 2.0, 0.02, 0.015)},
        checks=_checks([
            "imager.illuminance_fc", "imager.optics_transmission", "imager.focal_length_cm",
            "imager.f_number", "imager.optics_blur_mrad", "imager.pitch_h_um",
            "imager.pitch_v_um", "imager.fill_factor_h", "imager.fill_factor_v",
            "imager.frame_rate_hz", "imager.dark_electrons", "imager.read_noise_electrons",
            "imager.gain", "imager.noise_exponent", "imager.frames_integrated", "imager.cte",
            "imager.filter_cutoff", "imager.filter_poles", "imager.display.luminance_fL",
            *(f"imager.{k}" for k in MOTION_KEYS)],
            cte=CTE, dark_electrons=WEAK_NOISE, frame_rate_hz=Check(reason=(
                "the field time 1/T_CCD sets the smear at this point, so the frame rate "
                "is no longer a weak noise term (a 1e-2 step's truncation: 2.0e-4; measured 6.5e-8 "
                "at 1e-4); "
                + DEFAULT_REASON)),
            read_noise_electrons=WEAK_NOISE,
            frames_integrated=zero("F_INT enters the snapshot and integrating temporal "
                                   "modes (Eqs 8.14-8.16); this camera is framing")),
        excluded={**core_exclusions(_REFLECTIVE(), keep=("imager.display.luminance_fL",)),
                  "imager.display.magnification": AUTO_MAGNIFICATION}),
    "i2-direct": FrontEnd(
        config=_I2, range_km=0.45,
        moved={"imager.optics_blur_mrad": (0.02, ZERO_LIMIT),
               "imager.jitter_rms_mrad": (0.05, ZERO_LIMIT)},
        checks=_checks([
            "imager.jitter_rms_mrad",
            "imager.optics_transmission", "imager.ebi_fc", "imager.noise_factor",
            "imager.focal_length_cm", "imager.f_number", "imager.optics_blur_mrad",
            "imager.tube_mtf_beta_cy_mm", "imager.tube_mtf_gamma", "imager.tube_gain_fL_fc",
            "imager.eyepiece_transmission", "imager.eyepiece_sigma_mrad",
            "imager.magnification", "imager.fov_deg", "imager.brightness_limit_fL"],
            brightness_limit_fL=zero("under starlight the tube's output stays below the 3 fL "
                                     "limit: the limit does not act at this point")),
        excluded=core_exclusions(_I2())),
    "i2-ccd": FrontEnd(
        config=_I2CCD, range_km=2.0,
        # 0.2 mrad pixels, 1/60 s: smear 0.1 and 0.067 mrad
        moved=motion_moved(0.04, 6.0, 4.0, 0.04, 0.03),
        checks=_checks([
            *(f"imager.{k}" for k in MOTION_KEYS),
            "imager.f_number", "imager.ebi_fc", "imager.tube_gain_fL_fc",
            "imager.reduction_h", "imager.coupling_transmission",
            "imager.taper_fiber_pitch_um", "imager.relay_sigma_um",
            "imager.ccd_quantum_efficiency", "imager.phosphor_wavelength_um",
            "imager.pitch_h_um", "imager.read_noise_electrons",
            "imager.display.luminance_fL"],
            relay_sigma_um=zero("the blur of a lens relay: this scenario couples by a fiber "
                                "taper")),
        excluded={**core_exclusions(_I2CCD(), keep=("imager.display.luminance_fL",)),
                  "imager.display.magnification": AUTO_MAGNIFICATION,
                  "imager.brightness_limit_fL": "0 switches the brightness limit off",
                  **{f"imager.{k}": I2_SHARED for k in (
                      "optics_transmission", "noise_factor", "focal_length_cm",
                      "optics_blur_mrad", "tube_mtf_beta_cy_mm", "tube_mtf_gamma")},
                  **{f"imager.{k}": CCD_SHARED for k in (
                      "fill_factor_h", "fill_factor_v", "frame_rate_hz", "dark_electrons",
                      "cte", "filter_cutoff", "filter_poles")}}),
    "ebccd": FrontEnd(
        config=ebccd_config, range_km=2.0,
        checks=_checks([
            "imager.electron_gain", "imager.noise_factor", "imager.f_number",
            "imager.ebi_fc", "imager.pitch_h_um", "imager.read_noise_electrons",
            "imager.dark_electrons", "imager.tube_mtf_beta_cy_mm",
            "imager.display.luminance_fL"]),
        excluded={**core_exclusions(ebccd_config(), keep=("imager.display.luminance_fL",)),
                  "imager.display.magnification": AUTO_MAGNIFICATION,
                  **{f"imager.{k}": I2_SHARED for k in (
                      "optics_transmission", "focal_length_cm", "optics_blur_mrad",
                      "tube_mtf_gamma")},
                  **{f"imager.{k}": CCD_SHARED for k in (
                      "fill_factor_h", "fill_factor_v", "frame_rate_hz", "cte",
                      "filter_cutoff", "filter_poles")},
                  **{f"imager.{k}": MOTION_SHARED for k in MOTION_KEYS}}),
    "thermal-staring": FrontEnd(
        config=_THERMAL, range_km=3.0,
        moved={"imager.fill_factor": (0.9, "1 is the upper limit of its domain"),
               "imager.boost_gain": (1.5, "1 is the lower limit of its domain"),
               # 0.075 mrad pixels, t_int 2 ms: smear 0.04 and 0.03 mrad
               **motion_moved(None, 20.0, 15.0, 0.015, 0.01)},
        checks=_checks([
            *(f"imager.{k}" for k in MOTION_KEYS[1:]),
            "imager.f_number", "imager.focal_length_cm", "imager.optics_transmission",
            "imager.pitch_um", "imager.fill_factor", "imager.dstar_cm_sqrtHz_per_W",
            "imager.frame_rate_hz", "imager.integration_time_s", "imager.scn_tmp_K",
            "imager.boost_gain", "imager.jitter_rms_mrad", "imager.display.luminance_fL",
            "target.delta_t_K"]),
        excluded={**core_exclusions(_THERMAL(), keep=("imager.display.luminance_fL",
                                                      "target.delta_t_K")),
                  "imager.display.magnification": AUTO_MAGNIFICATION,
                  "target.scene_contrast_temperature_K": SCN_TIED,
                  "imager.scan_efficiency": "parallel scan only (Eq 9.18): checked on "
                                            "thermal-parallel",
                  "imager.scan_blur_um": "parallel scan only: checked on thermal-parallel",
                  "imager.electronics_poles": "read only with electronics_cutoff_fraction, "
                                              "which this scenario does not set",
                  "imager.sensor_mtf_exponent": "read only with sensor_mtf_coef, which this "
                                                "scenario does not set"},
        r50=("imager.scn_tmp_K",)),
    "thermal-parallel": FrontEnd(
        config=parallel_scan_config, range_km=3.0,
        # the dwell time (1.8e-5 s) sets the smear: 0.037 mrad at 2000 mrad/s
        moved=motion_moved(None, 2000.0, None, None, None),
        checks=_checks([
            "imager.smear_rate_h_mrad_per_s",
            "imager.f_number", "imager.pitch_um", "imager.dstar_cm_sqrtHz_per_W",
            "imager.frame_rate_hz", "imager.scan_efficiency", "imager.scan_blur_um",
            "imager.scn_tmp_K", "imager.fov_h_deg", "imager.fov_v_deg",
            "imager.display.luminance_fL"],
            frame_rate_hz=Check(reason=(
                "a parallel scan's eta_eff (Eq 9.18) has no frame rate; here it enters "
                "through the dwell time, eta_scan N_det Hdet Vpit / (FOV_H FOV_V Fo^2 "
                "T_CCD), which sets the smear at this point (measured 2.8e-7)"))),
        excluded={**core_exclusions(parallel_scan_config(),
                                    keep=("imager.display.luminance_fL",)),
                  "imager.display.magnification": AUTO_MAGNIFICATION,
                  "target.scene_contrast_temperature_K": SCN_TIED,
                  **{f"imager.{k}": THERMAL_SHARED for k in (
                      "focal_length_cm", "optics_transmission", "fill_factor",
                      "boost_gain", "jitter_rms_mrad", "electronics_poles",
                      "sensor_mtf_exponent", "smear_rate_v_mrad_per_s", "vibration_h_mrad",
                      "vibration_v_mrad")},
                  "target.delta_t_K": THERMAL_SHARED}),
    "thermal-netd": FrontEnd(
        config=netd_config, range_km=3.0,
        checks=_checks(["imager.netd_mK"]),
        excluded={**core_exclusions(netd_config()),
                  "target.scene_contrast_temperature_K": SCN_TIED,
                  **{p: THERMAL_SHARED for p in freeable(netd_config())
                     if p.startswith("imager.") and p != "imager.netd_mK"
                     and not p.startswith(("imager.display.", "imager.observer."))}},
        r50=("imager.netd_mK",)),
    "laser-gated": FrontEnd(
        config=_LRG, range_km=3.0,
        moved={"imager.glare_fL": (0.5, ZERO_LIMIT),
               "imager.speckle_contrast": (0.9, "1 is the upper limit of its domain"),
               "imager.jitter_rms_mrad": (0.005, ZERO_LIMIT)},  # half a 0.0104 mrad pixel
        checks=_checks([
            "imager.jitter_rms_mrad",
            "imager.wavelength_um", "imager.aperture_mm", "imager.obscuration",
            "imager.focal_length_mm", "imager.detector_um", "imager.proximity_beta_cy_mrad",
            "imager.proximity_gamma", "imager.display_spot_h_mm", "imager.display_spot_v_mm",
            "imager.viewing_distance_cm", "imager.luminance_fL", "imager.glare_fL",
            "imager.magnification_per_m", "imager.speckle_contrast",
            "imager.target_eye_mrad", "imager.display_pixels_per_cm"],
            magnification_per_m=Check(rtol=5e-5, reason=(
                "the JAX grid: with lrg-speckle's horizontal metric (Eq D.23) the exact "
                "gradient is 1.5e-5 from the reference at 2048 nodes and 3.6e-6 at 4096 "
                "(second order in the grid step), while the reference's central "
                "differences are converged (steps 1e-4 and 1e-5 agree to 4e-7); with the "
                "geometric metric 1.3e-6")),
            target_eye_mrad=zero("it gives the target size of Eq D.23 "
                                 "(LaserGatedImager.target_size_m) that a scenario may "
                                 "use; lrg-speckle gives target.size_m")),
        excluded={**core_exclusions(_LRG()), "task.p_chance": CHANCE}),
    "thermal-turbulent": FrontEnd(
        config=_THERMAL_TURBULENT, range_km=3.0,
        checks=_checks(["atmosphere.cn2_m23", "imager.f_number", "imager.focal_length_cm"]),
        excluded={**core_exclusions(_THERMAL_TURBULENT(), keep=("atmosphere.cn2_m23",)),
                  **{p: TURBULENCE_READS for p in freeable(_THERMAL_TURBULENT())
                     if p.startswith("imager.") and not p.startswith("imager.display.")
                     and p not in ("imager.f_number", "imager.focal_length_cm")}},
        r50=("atmosphere.cn2_m23", "imager.f_number")),
    "laser-gated-turbulent": FrontEnd(
        config=_LRG_TURBULENT, range_km=3.0,
        checks=_checks(["atmosphere.cn2_m23", "imager.aperture_mm", "imager.wavelength_um"]),
        excluded={**core_exclusions(_LRG_TURBULENT(), keep=("atmosphere.cn2_m23",)),
                  **{p: TURBULENCE_READS for p in freeable(_LRG_TURBULENT())
                     if p.startswith("imager.")
                     and p not in ("imager.aperture_mm", "imager.wavelength_um")}},
        r50=("atmosphere.cn2_m23", "imager.aperture_mm")),
}


def point(fe: FrontEnd):
    """The registry point of a front end: its scenario with the ``moved`` values."""
    cfg = fe.config()
    for p, (v, _) in fe.moved.items():
        cfg = design.set_value(cfg, p, float(v))
    return scenarios.validate_config(design.plain_config(cfg))


def reference_fd(cfg, path, objective, rel):
    """Central difference of the reference objective along ``path`` (and its mean value),
    with the key tied to ``path`` (SCN_TMP) following through the scenario validation."""
    x = float(design.get_value(cfg, path))
    h = rel * abs(x)

    def f(v):
        c = design.plain_config(cfg)
        c = design.set_value(c, path, v)
        if path == "imager.scn_tmp_K" and "delta_t_K" in c["target"]:
            # the validation fills the target's SCN_TMP in from the imager's
            c["target"] = {k: w for k, w in c["target"].items()
                           if k != "scene_contrast_temperature_K"}
        return design.reference_objective(scenarios.validate_config(c), objective)

    fp, fm = f(x + h), f(x - h)
    return (fp - fm) / (2.0 * h), 0.5 * (fp + fm)


def check_front_end(name, paths, objective, cfg=None):
    """Exact gradient (design.gradient, all ``paths`` at once) against reference central
    differences, one path at a time, at the registry point (or ``cfg``); returns
    {path: relative error}."""
    fe = FRONT_ENDS[name]
    cfg = point(fe) if cfg is None else cfg
    res = design.gradient(cfg, objective, list(paths), grid=FINE)
    errors = {}
    for p in paths:
        chk = fe.checks[p]
        fd, value = reference_fd(cfg, p, objective, chk.step)
        g = res["gradient"][p]
        if chk.zero:
            assert g == 0.0 and fd == 0.0, (name, p, g, fd)
            errors[p] = 0.0
            continue
        assert math.isfinite(g) and fd != 0.0, (name, p, g, fd)
        errors[p] = abs(g - fd) / abs(fd)
        print(f"{name} {objective} {p}: jax {g:.10e} ref {fd:.10e} rel {errors[p]:.1e}; "
              f"value jax {res['value']:.10f} ref {value:.10f}")
        if objective.startswith("probability"):
            assert 0.1 < value < 0.9, f"{name}: P = {value} is not mid-range"
    bad = {p: e for p, e in errors.items() if not e < fe.checks[p].rtol}
    assert not bad, f"{name} {objective}: gradient errors above tolerance {bad}"
    return errors


QUAD = pytest.mark.filterwarnings("ignore:reference quad:scipy.integrate.IntegrationWarning")


def test_registry_covers_every_freeable_key():
    """Every freeable key of every front end's scenario has a check or a reasoned
    exclusion, and nothing else is listed."""
    for name, fe in FRONT_ENDS.items():
        keys = set(freeable(fe.config()))
        listed = set(fe.checks) | set(fe.excluded)
        assert not set(fe.checks) & set(fe.excluded), name
        assert keys - listed == set(), f"{name}: freeable keys without a registry entry"
        assert listed - keys == set(), f"{name}: registry entries that are not freeable"
        assert all(isinstance(r, str) and r for r in fe.excluded.values()), name
        assert set(fe.r50) <= set(fe.checks), name
        assert set(fe.moved) <= keys, name


@QUAD
def test_default_subset(tight_reference):
    """The generic front end's display luminance (it moves the eye's CTF and the noise
    term), at the scenario's own design and P(2 km): the model that
    tests/design/test_sensitivity.py's test_gradient_api_and_elasticity differentiates, so
    the default run compiles it once. Every other registry row runs with make test-slow."""
    check_front_end("generic", ["imager.display.luminance_fL"], "probability@2.0",
                    cfg=FRONT_ENDS["generic"].config())


@pytest.mark.slow
@QUAD
@pytest.mark.parametrize("name", sorted(FRONT_ENDS))
def test_every_registry_check_probability(name, tight_reference):
    fe = FRONT_ENDS[name]
    check_front_end(name, sorted(fe.checks), f"probability@{fe.range_km}")


@pytest.mark.slow
@QUAD
@pytest.mark.parametrize("name", sorted(n for n in FRONT_ENDS if FRONT_ENDS[n].r50))
def test_every_registry_check_r50(name, tight_reference):
    check_front_end(name, list(FRONT_ENDS[name].r50), "range@0.5")
