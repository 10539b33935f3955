"""Numpy/scipy reference of the reflected-light and image-intensifier front ends (no jax).

Rebuilds, from the plain ``spec()`` dict of :class:`ttpjax.imagers.reflective.ReflectiveCamera`,
:class:`~ttpjax.imagers.intensifier.DirectViewI2`, :class:`~ttpjax.imagers.intensifier.I2CCDCamera`
or :class:`~ttpjax.imagers.intensifier.EBCCDCamera`, the system spec dict of
docs/architecture.md (component specs in the kinds/keys of ``ttpjax/mtf.py``), following
TR-230 Sections 8.1-8.4 as documented in those modules:

* spectral integrals (Eqs 8.1, 8.17, the mean wavelength and the 2856 K responsivity): the
  spectra are read as linear between the grid nodes, so on each interval the integrand is
  a product of linear polynomials; :func:`spectral_integral` multiplies their monomial
  coefficients (vectorised over the intervals) and integrates the product polynomial
  analytically, exact to rounding (~1e-14). The JAX path integrates the same product
  exactly by a different method (Gauss-Legendre points per interval), so the two agree to
  rounding, not to a quadrature error;
* the lumen integral of 2856 K light uses ``scipy.integrate.quad`` of the analytic
  Planck x V(lambda) over 0.25-1.0 um (truncation < 1e-15; the JAX path: composite
  Gauss-Legendre over 0.2-1.2 um).

Only numpy and scipy are imported.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad

from ._motion import jitter_spec, motion_specs

E = 1.602176634e-19
CM2_PER_FT2 = 929.0304
LM_PER_W = 683.0
H = 6.62607015e-34
C = 2.99792458e8
KB = 1.380649e-23
T_2856 = 2856.0

__all__ = [
    "reflective_system_spec",
    "i2_direct_system_spec",
    "i2_ccd_system_spec",
    "ebccd_system_spec",
    "system_spec",
    "spectral_integral",
    "reflective_electrons",
    "cathode_electrons",
]


# ------------------------------------------------------------------------ spectra
def spectral_integral(lam, *arrays):
    """int prod_k y_k(l) dl (um x prod [y_k]), each y_k linear between the nodes of ``lam``.

    On the interval [l_i, l_i + h_i], with t = (l - l_i)/h_i, factor k is the polynomial
    y_k[i] + (y_k[i+1] - y_k[i]) t. The coefficients of the product (in powers of t, one row
    per interval) are built one factor at a time, c <- c (a + b t), and the integral is
    sum_i h_i sum_j c[i, j] / (j + 1): exact for the piecewise-linear spectra.
    """
    lam = np.asarray(lam, float)
    coef = np.ones((lam.size - 1, 1))
    for y in arrays:
        y = np.broadcast_to(np.asarray(y, float), lam.shape)
        a, b = y[:-1, None], np.diff(y)[:, None]
        nxt = np.zeros((coef.shape[0], coef.shape[1] + 1))
        nxt[:, :-1] += coef * a
        nxt[:, 1:] += coef * b
        coef = nxt
    moments = 1.0 / np.arange(1, coef.shape[1] + 1)
    return float(np.sum(np.diff(lam) * (coef @ moments)))


def _photopic(lam):
    return 1.019 * math.exp(-285.4 * (lam - 0.559) ** 2)


def _planck(lam_um, temp):
    lm = lam_um * 1e-6
    return 2.0 * math.pi * H * C**2 / lm**5 / math.expm1(H * C / (lm * KB * temp)) * 1e-10


def _planck_array(lam_um, temp):
    lm = np.asarray(lam_um, float) * 1e-6
    return 2.0 * np.pi * H * C**2 / lm**5 / np.expm1(H * C / (lm * KB * temp)) * 1e-10


_LUMENS_2856 = None


def lumens_2856():
    """683 int P_2856(l) V(l) dl, lm/cm^2 per (W cm^-2 um^-1 Planck exitance), by quad."""
    global _LUMENS_2856
    if _LUMENS_2856 is None:
        val, _ = quad(lambda x: _planck(x, T_2856) * _photopic(x), 0.25, 1.0, limit=200,
                      epsrel=1e-13)
        _LUMENS_2856 = LM_PER_W * val
    return _LUMENS_2856


def _spectra(s):
    lam = np.asarray(s["wavelength_um"], float)
    base = (np.asarray(s["illumination"], float) * s["illumination_scale"],
            np.asarray(s["atmosphere_transmission"], float),
            np.asarray(s["optics_transmission"], float))
    return lam, base


def _mean_wavelength(lam, base, resp, rt, rb):
    refl = np.asarray(rt, float) + np.asarray(rb, float)
    num = spectral_integral(lam, lam, *base, refl, resp)
    den = spectral_integral(lam, *base, refl, resp)
    return num / den


# ------------------------------------------------------------------ components
def _diffraction(s, lam_mean):
    lam = s["optics_wavelength_um"] if s.get("optics_wavelength_um") is not None else lam_mean
    return [{"kind": "diffraction", "wavelength_um": float(lam),
             "aperture_mm": 10.0 * s["focal_length_cm"] / s["f_number"]},
            {"kind": "gaussian", "sigma_mrad": float(s["optics_blur_mrad"])}]


def _ccd(pitch_h, pitch_v, s, pseudo=False):
    det_h = [{"kind": "detector", "width_mrad": s["fill_h"] * pitch_h}]
    det_v = [{"kind": "detector", "width_mrad": s["fill_v"] * pitch_v}]
    elec_h = [
        {"kind": "charge_transfer", "transfers": s["transfers_h"], "efficiency": s["cte"],
         "pitch_mrad": pitch_h},
        {"kind": "sample_hold", "pitch_mrad": pitch_h},
        {"kind": "electronic_filter", "cutoff_cy_mrad": s["filter_cutoff"] / (2.0 * pitch_h),
         "poles": s["filter_poles"]},
    ]
    elec_v = [{"kind": "charge_transfer", "transfers": s["transfers_v"],
               "efficiency": s["cte"], "pitch_mrad": pitch_v}]
    if pseudo:
        elec_v.append({"kind": "pseudo_interlace", "spacing_mrad": pitch_v})
    return det_h, det_v, elec_h, elec_v


def _display(d, fov_v, pitch):
    out = [{"kind": "gaussian", "sigma_mrad": d["spot_sigma_cm"] * fov_v / d["height_cm"]}]
    if d["reconstruction"] != "none":
        out.append({"kind": "reconstruction", "method": d["reconstruction"],
                    "pitch_mrad": pitch})
    return out


def _smag(d, fov_v):
    if d["magnification"] > 0.0:
        return float(d["magnification"])
    return 1000.0 * d["height_cm"] / d["viewing_distance_cm"] / fov_v


def _system(h_pre, h_post, v_pre, v_post, noise, lum, glare, smag, observer, ph=None, pv=None):
    return {"h_pre": h_pre, "h_post": h_post, "v_pre": v_pre, "v_post": v_post,
            "noise": noise, "luminance_fL": float(lum), "glare_fL": float(glare),
            "magnification": float(smag), "contrast_gain": 1.0,
            "sample_pitch_h_mrad": None if ph is None else float(ph),
            "sample_pitch_v_mrad": None if pv is None else float(pv),
            "observer": dict(observer)}


def _glare(lum, modulation):
    return lum * (1.0 - modulation) / (1.0 + modulation)


def _t_eye(lum_fL):
    return 0.0192 + 0.0625 * (lum_fL / 1.076) ** -0.17


# ------------------------------------------------------------------ reflective camera
def reflective_electrons(s) -> dict:
    """Eqs 8.1, 8.2, 8.13-8.16 for a ReflectiveCamera spec (electrons per s per mrad^2)."""
    lam, base = _spectra(s)
    resp = np.asarray(s["response_A_W"], float)
    hdet = s["fill_h"] * s["pitch_h_um"] * 1e-4
    vdet = s["fill_v"] * s["pitch_v_um"] * 1e-4
    k = hdet * vdet / (4.0 * s["f_number"] ** 2)
    rt = k * spectral_integral(lam, *base, s["target_reflectance"], resp)
    rb = k * spectral_integral(lam, *base, s["background_reflectance"], resp)
    hpit, vpit = s["pitch_h_um"] * 1e-4, s["pitch_v_um"] * 1e-4
    fo2 = s["focal_length_cm"] ** 2
    eav = 0.5e-6 * (rt + rb) * fo2 / (vpit * hpit * E)
    i_sig, i_amp = {"none": (1, 1), "electronic": (2, 2), "pseudo": (1, 2)}[s["interlace"]]
    nf2 = s["gain"] ** (2.0 * s["noise_exponent"])
    tccd = s["frame_rate_hz"]
    px = fo2 * 1e-6 / (hpit * vpit)
    enoise = ((eav + tccd * s["dark_electrons"] * px) * nf2 / i_sig
              + tccd * s["read_noise_electrons"] ** 2 * px / (s["gain"] ** 2 * i_amp))
    lum = s["display"]["luminance_fL"]
    if s["temporal"] == "framing":
        fac = 1.0
    elif s["temporal"] == "snapshot":
        frame = (1.0 if s["interlace"] == "none" else 2.0) / tccd
        tact = frame / 2.0 if s["interlace"] == "electronic" else frame
        fac = _t_eye(lum) / (s["frames_integrated"] * tact)
    else:
        fac = tccd * _t_eye(lum) / (s["frames_integrated"] + _t_eye(lum) * tccd)
    eav_disp = eav / i_sig
    return {"rt": rt, "rb": rb, "eav": eav, "eav_displayed": eav_disp, "enoise": enoise,
            "temporal": fac, "density": fac * enoise / eav_disp**2,
            "contrast": abs(rt - rb) / (rt + rb),
            "mean_wavelength_um": _mean_wavelength(lam, base, resp, s["target_reflectance"],
                                                   s["background_reflectance"])}


def reflective_system_spec(s) -> dict:
    """System spec of a ReflectiveCamera spec (Section 8.1, App E 3, E 6)."""
    e = reflective_electrons(s)
    fo = s["focal_length_cm"]
    ph, pv = 0.1 * s["pitch_h_um"] / fo, 0.1 * s["pitch_v_um"] / fo
    fov_v = s["rows"] * pv
    det_h, det_v, elec_h, elec_v = _ccd(ph, pv, s, s["interlace"] == "pseudo")
    d = s["display"]
    h_post = elec_h + _display(d, fov_v, ph)
    v_post = elec_v + _display(d, fov_v, pv)
    optics = _diffraction(s, e["mean_wavelength_um"])
    # motion over the field time 1/T_CCD (ttpjax.imagers.reflective.smear_time_s)
    motion_h, motion_v = motion_specs(s, 1.0 / s["frame_rate_hz"])
    noise = [{"density": e["density"], "h_filters": h_post, "v_filters": v_post}]
    return _system(optics + motion_h + det_h, h_post, optics + motion_v + det_v, v_post, noise,
                   d["luminance_fL"], d["glare_fL"], _smag(d, fov_v), s["observer"], ph, pv)


# ------------------------------------------------------------------ intensifiers
def _resp_uA_lm(s, lam):
    if s.get("responsivity_uA_lm") is not None:
        return s["responsivity_uA_lm"]
    amps = spectral_integral(lam, _planck_array(lam, T_2856), s["cathode_response_A_W"])
    return 1e6 * amps / lumens_2856()


def cathode_electrons(s, bio=1.0) -> dict:
    """Eqs 8.17-8.20 (8.20 as derived in ttpjax.imagers.intensifier)."""
    lam, base = _spectra(s)
    resp = np.asarray(s["cathode_response_A_W"], float)
    k = 1.0 / (4.0 * s["f_number"] ** 2)
    rt = k * spectral_integral(lam, *base, s["target_reflectance"], resp)
    rb = k * spectral_integral(lam, *base, s["background_reflectance"], resp)
    fo2 = s["focal_length_cm"] ** 2
    eav = 0.5 * (rt + rb) * fo2 * 1e-6 * bio / E
    r_uA = _resp_uA_lm(s, lam)
    dc = s["ebi_fc"] * r_uA * 1e-6 / CM2_PER_FT2
    dark = dc * fo2 * 1e-6 * bio / E
    return {"rt": rt, "rb": rb, "eav": eav, "dc": dc, "dark": dark, "enoise": eav + dark,
            "resp": r_uA, "modulation": eav / (eav + dark),
            "contrast": abs(rt - rb) / (rt + rb),
            "mean_wavelength_um": _mean_wavelength(lam, base, resp, s["target_reflectance"],
                                                   s["background_reflectance"])}


def _limit(raw, lim):
    return min(raw, lim) if lim > 0 else raw


def _tube(s):
    return {"kind": "proximity_focus",
            "beta_cy_mrad": s["tube_mtf_beta_cy_mm"] * 10.0 * s["focal_length_cm"] / 1000.0,
            "gamma": s["tube_mtf_gamma"]}


def i2_direct_system_spec(s) -> dict:
    """System spec of a DirectViewI2 spec (Eqs 8.17-8.26)."""
    bio = 2.0 if s["viewing"] == "binocular" else 1.0
    e = cathode_electrons(s, bio)
    gelec = s["tube_gain_fL_fc"] * CM2_PER_FT2 / e["resp"]
    bout = (0.5 * (e["rt"] + e["rb"]) * 1e6 * gelec + s["ebi_fc"] * s["tube_gain_fL_fc"]) \
        * s["eyepiece_transmission"]
    bout = _limit(bout, s["brightness_limit_fL"])
    post = [_tube(s), {"kind": "gaussian",
                       "sigma_mrad": s["eyepiece_sigma_mrad"] / s["magnification"]}]
    optics = _diffraction(s, e["mean_wavelength_um"]) + [jitter_spec(s)]
    density = s["noise_factor"] ** 2 * e["enoise"] / e["eav"] ** 2
    noise = [{"density": density, "h_filters": post, "v_filters": post}]
    return _system(optics, post, optics, post, noise, bout, _glare(bout, e["modulation"]),
                   s["magnification"], s["observer"])


def _ccd_system(s, e, eccd, up, kh, kv):
    fo = s["focal_length_cm"]
    ph, pv = 0.1 * s["pitch_h_um"] * kh / fo, 0.1 * s["pitch_v_um"] * kv / fo
    fov_v = s["rows"] * pv
    det_h, det_v, elec_h, elec_v = _ccd(ph, pv, s)
    d = s["display"]
    h_post = elec_h + _display(d, fov_v, ph)
    v_post = elec_v + _display(d, fov_v, pv)
    optics = _diffraction(s, e["mean_wavelength_um"])
    motion_h, motion_v = motion_specs(s, 1.0 / s["frame_rate_hz"])  # over the CCD field time
    lum, lg = d["luminance_fL"], d["glare_fL"]
    m = e["modulation"] * (lum - lg) / (lum + lg)
    noise = [
        {"density": s["noise_factor"] ** 2 * e["enoise"] / e["eav"] ** 2,
         "h_filters": up + det_h + h_post, "v_filters": up + det_v + v_post},
        {"density": eccd / e["eav"] ** 2, "h_filters": h_post, "v_filters": v_post},
    ]
    return _system(optics + motion_h + up + det_h, h_post, optics + motion_v + up + det_v,
                   v_post, noise, lum, _glare(lum, m), _smag(d, fov_v), s["observer"], ph, pv)


def _rccd(s):
    if s.get("rccd_fc_s") is not None:
        return s["rccd_fc_s"]
    lam = s["phosphor_wavelength_um"]
    watts_cm2 = (1.0 / CM2_PER_FT2) / (LM_PER_W * _photopic(lam))
    photons = watts_cm2 / (H * C / (lam * 1e-6))
    area = s["fill_h"] * s["fill_v"] * s["pitch_h_um"] * s["pitch_v_um"] * 1e-8
    return 1.0 / (photons * s["ccd_quantum_efficiency"] * area)


def i2_ccd_eccd(s, e) -> float:
    """Eq 8.27 in its printed constant form: kappa_cst (E_amp^2 T + E_DC T + E_ccd/R_CCD)
    R_CCD^2 Apix Kh Kv Fo^2 Resp^2 / (tau_c G_eff)^2, kappa_cst = 1e-18/(929.03 e)^2."""
    kcst = 1e-18 / (CM2_PER_FT2 * E) ** 2
    g = s["tube_gain_fL_fc"]
    raw = 0.5 * (e["rt"] + e["rb"]) * 1e6 * g * CM2_PER_FT2 / e["resp"] + s["ebi_fc"] * g
    bphos = _limit(raw, s["brightness_limit_fL"])
    g_eff = g * bphos / raw
    tau = s["coupling_transmission"]
    e_ccd = tau * bphos
    rccd = _rccd(s)
    tccd = s["frame_rate_hz"]
    apix = s["pitch_h_um"] * s["pitch_v_um"] * 1e-8
    kv = s["reduction_v"]
    return (kcst * ((s["read_noise_electrons"] ** 2 + s["dark_electrons"]) * tccd + e_ccd / rccd)
            * rccd**2 * apix * s["reduction_h"] * kv * s["focal_length_cm"] ** 2
            * e["resp"] ** 2 / (tau * g_eff) ** 2)


def i2_ccd_system_spec(s) -> dict:
    """System spec of an I2CCDCamera spec (Eqs 8.27-8.39)."""
    e = cathode_electrons(s, 1.0)
    if s["coupling"] == "fiber-taper":
        coupling = [{"kind": "fiber_taper",
                     "limit_cy_mrad": 6.0 * s["focal_length_cm"] / s["taper_fiber_pitch_um"]}]
    else:
        coupling = [{"kind": "gaussian",
                     "sigma_mrad": 0.1 * s["relay_sigma_um"] / s["focal_length_cm"]}]
    return _ccd_system(s, e, i2_ccd_eccd(s, e), [_tube(s)] + coupling, s["reduction_h"],
                       s["reduction_v"])


def ebccd_eccd(s, e) -> float:
    """Eq 8.40 as derived: 1e-6 (E_amp^2 + E_DC + n) T Fo^2 / (Hpit Vpit G^2)."""
    g = s["electron_gain"]
    tccd = s["frame_rate_hz"]
    hdet = s["fill_h"] * s["pitch_h_um"] * 1e-4
    vdet = s["fill_v"] * s["pitch_v_um"] * 1e-4
    n = (0.5 * (e["rt"] + e["rb"]) + e["dc"]) * hdet * vdet * g / (E * tccd)
    return (1e-6 * (s["read_noise_electrons"] ** 2 + s["dark_electrons"] + n) * tccd
            * s["focal_length_cm"] ** 2 / (s["pitch_h_um"] * s["pitch_v_um"] * 1e-8 * g**2))


def ebccd_system_spec(s) -> dict:
    """System spec of an EBCCDCamera spec (Section 8.4)."""
    e = cathode_electrons(s, 1.0)
    return _ccd_system(s, e, ebccd_eccd(s, e), [_tube(s)], 1.0, 1.0)


_BY_TYPE = {
    "reflective": reflective_system_spec,
    "i2-direct": i2_direct_system_spec,
    "i2-ccd": i2_ccd_system_spec,
    "ebccd": ebccd_system_spec,
}


def system_spec(s) -> dict:
    """Dispatch on ``s["type"]``."""
    return _BY_TYPE[s["type"]](s)
