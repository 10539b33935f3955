"""Numpy/scipy reference of the thermal and laser range-gated front ends (no jax import).

Rebuilds the system spec dict of docs/architecture.md from the plain ``spec()`` of
:class:`ttpjax.imagers.thermal.ThermalImager` and
:class:`ttpjax.imagers.speckle.LaserGatedImager`, independently of the JAX code:

* delta (Eq 9.9) is an adaptive ``scipy.integrate.quad`` of the Planck derivative times the
  piecewise-linear relative response, interval by interval (the JAX path uses fixed
  Gauss-Legendre nodes);
* the speckle PSD normalisation int_0^inf MTF_optics (Eq D.14) is a ``quad`` of the
  annular-pupil autocorrelation of :mod:`ttpjax.reference.mtf` (the JAX path uses
  Gauss-Legendre on Eq D.8).

Physics (TR-230 Part 9 and Appendix D, docs/model.md section 7):

    SN_det = 1e-3 delta Fo eta D* pi tau / (4 sqrt(2) F#^2),  Gamma_det = 1/SN_det^2
    eta_stare = sqrt(t_int T_CCD Hdet Vdet / (Hpit Vpit))                     (Eq 9.17)
    eta_eff = sqrt(eta_scan N_det Hdet Vdet / (FOV_H FOV_V Fo^2))             (Eq 9.18)
    noise density = Gamma_det / SCN_TMP^2                                    (Eqs 9.11-9.12)
    NETD = sqrt(A_d Delta f) / D* / (pi tau A_d delta / (4 F#^2)),  Delta f = 1/(2 t)
        (datasheet NETD: t = t_int, or the parallel scan's integration time per sample)

LRG: SMAG = M = 0.01028 R (R in m), speckle noise density C_s^2 / N with the filters
[sqrt(S_n/L), prox, det, display] (Eqs D.11-D.14). The extra component kind
``speckle_psd`` (keys ``wavelength_um``, ``aperture_mm``, ``obscuration``) is provided by
:func:`mtf_factory`, which falls back to :func:`ttpjax.reference.mtf.from_spec`; pass it to
``ReferenceSystem(spec, mtf_factory=mtf_factory)``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad

from ._motion import jitter_spec, motion_specs
from .mtf import from_spec as _base_from_spec

PLANCK_C1 = 1.191042972e4  # 2 h c^2 in W um^4 cm^-2 sr^-1
PLANCK_C2 = 1.438776877e4  # h c / k in um K
BACKGROUND_K = 300.0

#: Eq A-1 read as a 2x interpolator with a unit centre tap (see ttpjax.mtf.Reconstruction.eq_a1)
EQ_A1_TAPS_UNIT_CENTRE = [0.011, 0.0, -0.089, 0.0, 0.58, 1.0, 0.58, 0.0, -0.089, 0.0, 0.011]


def planck_derivative(lambda_um, temperature_K=BACKGROUND_K):
    """dL/dT of Planck's law, W cm^-2 sr^-1 um^-1 K^-1 (lambda in um, T in K)."""
    lam = np.asarray(lambda_um, dtype=float)
    x = PLANCK_C2 / (lam * temperature_K)
    return PLANCK_C1 * PLANCK_C2 * np.exp(x) / (lam**6 * temperature_K**2 * np.expm1(x) ** 2)


def _response(wavelength_um, response):
    lam = np.asarray(wavelength_um, dtype=float)
    s = np.asarray(response, dtype=float)
    return lam, s


def delta_planck(wavelength_um, response, temperature_K=BACKGROUND_K):
    """delta = int dL/dT S(lambda) d lambda (Eq 9.9) by adaptive quadrature, W cm^-2 sr^-1 K^-1."""
    lam, s = _response(wavelength_um, response)
    total = 0.0
    for i in range(lam.size - 1):
        a, b = lam[i], lam[i + 1]

        def f(x, a=a, b=b, i=i):
            sv = s[i] + (s[i + 1] - s[i]) * (x - a) / (b - a)
            return float(planck_derivative(x, temperature_K)) * sv

        total += quad(f, a, b, epsabs=0.0, epsrel=1e-12)[0]
    return total


def response_centroid(wavelength_um, response):
    """int lambda S / int S (um), adaptive quadrature of the piecewise-linear response."""
    lam, s = _response(wavelength_um, response)
    num = den = 0.0
    for i in range(lam.size - 1):
        a, b = lam[i], lam[i + 1]

        def sv(x, a=a, b=b, i=i):
            return s[i] + (s[i + 1] - s[i]) * (x - a) / (b - a)

        num += quad(lambda x: x * sv(x), a, b, epsrel=1e-12)[0]
        den += quad(sv, a, b, epsrel=1e-12)[0]
    return num / den


def thermal_efficiency(spec):
    """eta_stare (Eq 9.17) or eta_eff (Eq 9.18) from a ThermalImager spec."""
    det_area = spec["detector_h_um"] * spec["detector_v_um"]
    if spec["scan"] == "staring":
        t_int = spec["integration_time_s"]
        t_int = 1.0 / spec["frame_rate_hz"] if t_int is None else t_int
        return math.sqrt(t_int * spec["frame_rate_hz"] * det_area
                         / (spec["pitch_h_um"] * spec["pitch_v_um"]))
    fov_rad2 = spec["fov_h_mrad"] * spec["fov_v_mrad"] * 1e-6
    return math.sqrt(spec["scan_efficiency"] * spec["n_detectors"] * det_area * 1e-8
                     / (fov_rad2 * spec["focal_length_cm"] ** 2))


def _sn_det_unit_dstar(spec):
    """SN_det of D* = 1 cm sqrt(Hz)/W (Eq 9.10), K^-1 s^-1/2 mrad^-1."""
    delta = delta_planck(spec["wavelength_um"], spec["spectral_response"])
    return (1e-3 * delta * spec["focal_length_cm"] * thermal_efficiency(spec)
            * math.pi * spec["optics_transmission"]
            / (4.0 * math.sqrt(2.0) * spec["f_number"] ** 2))


def _netd_integration_time_s(spec):
    """The time t (s) a sample cell is integrated per frame: t_int (staring, default
    1/T_CCD) or, for a parallel scan, eta_scan N_det (Hpit/Fo)(Vpit/Fo) / (FOV_H FOV_V T_CCD)
    (one output sample's time times the TDI detectors that cross the cell)."""
    if spec["scan"] == "staring":
        t_int = spec["integration_time_s"]
        return 1.0 / spec["frame_rate_hz"] if t_int is None else t_int
    fo = spec["focal_length_cm"]
    cell = (0.1 * spec["pitch_h_um"] / fo) * (0.1 * spec["pitch_v_um"] / fo)  # mrad^2
    return (spec["scan_efficiency"] * spec["n_detectors"] * cell
            / (spec["fov_h_mrad"] * spec["fov_v_mrad"] * spec["frame_rate_hz"]))


def _netd_times_dstar(spec):
    """Datasheet NETD x D* (K cm sqrt(Hz)/W): NEP/(dP/dT) with NEP = sqrt(A_d Delta f)/D*,
    Delta f = 1/(2 t) (an integrating detector), dP/dT = pi tau A_d delta / (4 F#^2)."""
    area_cm2 = spec["detector_h_um"] * spec["detector_v_um"] * 1e-8
    bandwidth_hz = 1.0 / (2.0 * _netd_integration_time_s(spec))
    delta = delta_planck(spec["wavelength_um"], spec["spectral_response"])
    d_power_d_t = math.pi * spec["optics_transmission"] * area_cm2 * delta / (
        4.0 * spec["f_number"] ** 2)
    return math.sqrt(area_cm2 * bandwidth_hz) / d_power_d_t


def thermal_dstar(spec):
    """D*_peak (cm sqrt(Hz)/W): given, or the one whose datasheet NETD
    (:func:`thermal_netd_K`) is netd_mK."""
    if spec.get("dstar_cm_sqrtHz_per_W") is not None:
        return spec["dstar_cm_sqrtHz_per_W"]
    return _netd_times_dstar(spec) / (1e-3 * spec["netd_mK"])


def thermal_sn_det(spec):
    """SN_det (Eq 9.10 as docs/model.md section 7 reads it), K^-1 s^-1/2 mrad^-1."""
    return _sn_det_unit_dstar(spec) * thermal_dstar(spec)


def thermal_netd_K(spec):
    """Per-pixel per-frame NETD (K), datasheet definition: NEP/(dP/dT) with the noise
    bandwidth 1/(2 t) of a detector integrating for t (:func:`_netd_integration_time_s`)."""
    return _netd_times_dstar(spec) / thermal_dstar(spec)


def thermal_smear_time_s(spec):
    """Integration time of the smear MTF (s): t_int (staring, default 1/T_CCD) or, for a
    parallel scan, the dwell time eta_scan N_det Hdet Vpit / (FOV_H FOV_V Fo^2 T_CCD)."""
    if spec["scan"] == "staring":
        t_int = spec["integration_time_s"]
        return 1.0 / spec["frame_rate_hz"] if t_int is None else t_int
    fo = spec["focal_length_cm"]
    return (spec["scan_efficiency"] * spec["n_detectors"] * (0.1 * spec["detector_h_um"] / fo)
            * (0.1 * spec["pitch_v_um"] / fo)
            / (spec["fov_h_mrad"] * spec["fov_v_mrad"] * spec["frame_rate_hz"]))


def _ezoom_specs(pitch, stages, interpolation):
    out = []
    q = pitch
    for k in range(stages):
        method = interpolation if k < stages - 1 else "replicate"
        if method == "replicate":
            out.append({"kind": "reconstruction", "method": "fir", "pitch_mrad": q / 2,
                        "taps": [1.0, 1.0]})
        elif method == "bilinear":
            out.append({"kind": "reconstruction", "method": "fir", "pitch_mrad": q / 2,
                        "taps": [0.5, 1.0, 0.5]})
        else:
            out.append({"kind": "reconstruction", "method": "fir", "pitch_mrad": q / 2,
                        "taps": list(EQ_A1_TAPS_UNIT_CENTRE)})
        q = q / 2
    if stages > 0:
        out.append({"kind": "reconstruction", "method": "replicate", "pitch_mrad": q})
    return out


def thermal_system_spec(spec: dict) -> dict:
    """System spec dict (docs/architecture.md) of a ThermalImager spec (Eqs 9.9-9.18)."""
    fo = spec["focal_length_cm"]
    ph, pv = 0.1 * spec["pitch_h_um"] / fo, 0.1 * spec["pitch_v_um"] / fo
    lam_c = spec["diffraction_wavelength_um"]
    if lam_c is None:
        lam_c = response_centroid(spec["wavelength_um"], spec["spectral_response"])
    optics = {"kind": "diffraction", "wavelength_um": lam_c,
              "aperture_mm": 10.0 * fo / spec["f_number"]}
    pre = {"h": [optics, {"kind": "detector", "width_mrad": 0.1 * spec["detector_h_um"] / fo}],
           "v": [optics, {"kind": "detector", "width_mrad": 0.1 * spec["detector_v_um"] / fo}]}
    if spec["scan"] == "parallel":
        pre["h"].append({"kind": "detector", "width_mrad": 0.1 * spec["scan_blur_um"] / fo})
    motion = dict(zip(("h", "v"), motion_specs(spec, thermal_smear_time_s(spec))))
    for a in ("h", "v"):
        pre[a].extend(motion[a])
        if spec["sensor_mtf_coef"] is not None:
            b = spec["sensor_mtf_exponent"]
            pre[a].append({"kind": "proximity_focus",
                           "beta_cy_mrad": spec["sensor_mtf_coef"] ** (-1.0 / b), "gamma": b})
    post = {"h": [{"kind": "boost", "gain": spec["boost_gain"], "pitch_mrad": ph}],
            "v": [{"kind": "boost", "gain": spec["boost_gain"], "pitch_mrad": pv}]}
    if spec["electronics_cutoff_fraction"] is not None:
        post["h"].append({"kind": "electronic_filter",
                          "cutoff_cy_mrad": spec["electronics_cutoff_fraction"] / (2.0 * ph),
                          "poles": spec["electronics_poles"]})
    d = spec["display"]
    fov_v = spec["fov_v_mrad"]
    if d["magnification"] > 0:
        smag = d["magnification"]
    else:
        smag = 1000.0 * d["height_cm"] / d["viewing_distance_cm"] / fov_v
    for a, p in (("h", ph), ("v", pv)):
        post[a].append({"kind": "gaussian",
                        "sigma_mrad": d["spot_sigma_cm"] * fov_v / d["height_cm"]})
        if d["reconstruction"] != "none":
            post[a].append({"kind": "reconstruction", "method": d["reconstruction"],
                            "pitch_mrad": p})
        post[a].extend(_ezoom_specs(p, spec["ezoom_stages"], spec["ezoom_interpolation"]))
    if spec["display_mtf_freq_eye_cy_mrad"] is not None:
        f_obj = [smag * f for f in spec["display_mtf_freq_eye_cy_mrad"]]
        for a in ("h", "v"):
            post[a].append({"kind": "tabulated", "freq_cy_mrad": f_obj,
                            "mtf": list(spec[f"display_mtf_{a}"]), "unity_at_zero": True})
    gamma_det = 1.0 / thermal_sn_det(spec) ** 2
    return {
        "h_pre": pre["h"], "h_post": post["h"], "v_pre": pre["v"], "v_post": post["v"],
        "noise": [{"density": gamma_det / spec["scn_tmp_K"] ** 2,
                   "h_filters": post["h"], "v_filters": post["v"]}],
        "luminance_fL": d["luminance_fL"], "glare_fL": d["glare_fL"],
        "magnification": smag, "contrast_gain": 1.0,
        "sample_pitch_h_mrad": ph, "sample_pitch_v_mrad": pv,
        "observer": dict(spec["observer"]),
    }


# ------------------------------------------------------------------ laser range-gated
def _obscured_integral(wavelength_um, aperture_mm, obscuration):
    """int_0^inf MTF_optics (cy/mrad), by quad over the annular-pupil autocorrelation."""
    m = _base_from_spec({"kind": "obscured_diffraction", "wavelength_um": wavelength_um,
                         "aperture_mm": aperture_mm, "obscuration": obscuration})
    f0 = aperture_mm / wavelength_um
    eps = obscuration
    pts = sorted({eps * f0, 0.5 * (1 - eps) * f0, 0.5 * (1 + eps) * f0} - {0.0})
    return quad(lambda f: float(m(np.asarray(f))), 0.0, f0, points=pts, epsabs=0.0,
                epsrel=1e-11, limit=200)[0]


def _speckle_psd(s):
    lam, d, eps = float(s["wavelength_um"]), float(s["aperture_mm"]), float(s["obscuration"])
    m = _base_from_spec({"kind": "obscured_diffraction", "wavelength_um": lam,
                         "aperture_mm": d, "obscuration": eps})
    norm = _obscured_integral(lam, d, eps)
    return lambda f: np.sqrt(np.maximum(m(f), 0.0) / norm)


def mtf_factory(spec: dict):
    """Reference component factory: ``speckle_psd`` here, everything else from reference.mtf."""
    if spec.get("kind") == "speckle_psd":
        return _speckle_psd(spec)
    return _base_from_spec(spec)


def laser_gated_system_spec(spec: dict, range_km: float) -> dict:
    """System spec dict of a LaserGatedImager spec at one range (km), Appendix D."""
    m = spec["magnification_per_m"] * 1000.0 * float(range_km)
    optics = {"kind": "obscured_diffraction", "wavelength_um": spec["wavelength_um"],
              "aperture_mm": spec["aperture_mm"], "obscuration": spec["obscuration"]}
    prox = {"kind": "proximity_focus", "beta_cy_mrad": spec["proximity_beta_cy_mrad"],
            "gamma": spec["proximity_gamma"]}
    det = {"kind": "detector", "width_mrad": spec["detector_um"] / spec["focal_length_mm"]}

    def disp(width_mm):
        rho_eye_mrad = 100.0 * width_mm / spec["viewing_distance_cm"]  # mm / cm * 100 = mrad
        # exp(-pi rho^2 f^2) = exp(-2 pi^2 sigma^2 f^2): sigma = rho / sqrt(2 pi)
        return {"kind": "gaussian", "sigma_mrad": rho_eye_mrad / m / math.sqrt(2.0 * math.pi)}

    post_h = [prox, det, disp(spec["display_spot_h_mm"])]
    post_v = [prox, det, disp(spec["display_spot_v_mm"])]
    psd = {"kind": "speckle_psd", "wavelength_um": spec["wavelength_um"],
           "aperture_mm": spec["aperture_mm"], "obscuration": spec["obscuration"]}
    pre = [optics, jitter_spec(spec)]
    return {
        "h_pre": pre, "h_post": post_h, "v_pre": pre, "v_post": post_v,
        "noise": [{"density": spec["speckle_contrast"] ** 2 / spec["shots"],
                   "h_filters": [psd] + post_h, "v_filters": [psd] + post_v}],
        "luminance_fL": spec["luminance_fL"], "glare_fL": spec["glare_fL"],
        "magnification": m, "contrast_gain": 1.0,
        "sample_pitch_h_mrad": None, "sample_pitch_v_mrad": None,
        "observer": dict(spec["observer"]),
    }


def laser_gated_target_size_m(spec: dict) -> float:
    """Target size (m): target_eye_mrad / (1000 magnification_per_m) (Eq D.23 with D.5)."""
    return spec["target_eye_mrad"] / (1000.0 * spec["magnification_per_m"])
